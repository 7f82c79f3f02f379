defaults: [plant_schema]
name: resnet10
