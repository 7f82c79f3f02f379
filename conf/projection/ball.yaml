# ||theta_hat|| <= theta_bar; theta_bar null means margin * ||theta_hat(0)||.
defaults: [projection_schema]
kind: ball
theta_bar: null
margin: 2.0
