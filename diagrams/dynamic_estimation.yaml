# The dynamic estimation and control experiment of the paper (Section V-B):
# drakeft.experiments.dynamic.DynamicExperimentConfig. The paper's values are
# K1, K2, adaptation_gain (Gamma_d), forgetting (delta), Phi_hat_r(0) = 0,
# q(0) = qdot(0) = 0 and the 30 s duration; every other value is documented on
# its field (control rate 2 kHz: the paper's 1 kHz is unstable with its gains).
# tests/test_dynamic_diagram.py checks that this file equals the defaults.
controller: ft
duration: 30.0
time_step: 0.0005
estimator_time_step: 0.004
K1: [320.0, 185.0, 40.0, 42.0, 5.0, 10.0, 0.38]
K2: [26.0, 19.0, 3.0, 5.0, 0.4, 0.75, 0.03]
adaptation_gain: 20.0
forgetting: 2.0
initial_information: 1.0
lambda_: 5.0
robust_term: boundary_layer
boundary_layer: 0.5
leakage: implicit
slotine_li_gain: 10.0
na2015_gain: 20.0
na2015_error_gain: 100.0
pid_kp: [64000.0, 37000.0, 8000.0, 8400.0, 1000.0, 2000.0, 76.0]
pid_ki: [960000.0, 555000.0, 120000.0, 126000.0, 15000.0, 30000.0, 1140.0]
pid_kd: [320.0, 185.0, 40.0, 42.0, 5.0, 10.0, 0.38]
saturate: true
excitation_file: diagrams/dynamic_excitation.yaml
integration_scheme: runge_kutta2
log_period: 0.01
base_samples: 100
base_seed: 0

