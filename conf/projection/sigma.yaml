# sigma-modification (Ioannou and Kokotovic 1983): theta_dot = Gamma (Phi'^T e - sigma theta_hat), no ball;
# sigma 1 as the ResNet code's Sigma_Mod.m sets sigma_theta.
defaults: [projection_schema]
kind: sigma
theta_bar: null
margin: null
sigma: 1.0
