defaults: [plant_schema]
name: second
