# sigma-modification (Ioannou and Kokotovic 1983): theta_dot = Gamma (Phi'^T e - sigma theta_hat), no ball;
# sigma 1 as the ResNet code's Sigma_Mod.m sets sigma_theta.
defaults: [projection_schema]
kind: sigma
margin: null
sigma: 1.0
# theta_bar: the schema's default (lbexp/config/schema.py), written there only
