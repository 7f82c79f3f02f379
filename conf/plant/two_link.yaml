defaults: [plant_schema]
name: two_link
