defaults: [plant_schema]
name: five_state
