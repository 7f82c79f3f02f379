defaults: [plant_schema]
name: paper
