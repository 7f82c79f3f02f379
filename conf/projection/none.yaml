defaults: [projection_schema]
kind: none
theta_bar: null
margin: null
