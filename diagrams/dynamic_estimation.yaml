# The dynamic estimation and control experiment of the paper (Section V-B):
# drakeft.experiments.dynamic.DynamicExperimentConfig. The paper's values are
# K1 = diag[320, 185, 40, 42, 5, 10, 0.38], K2 = diag[26, 19, 3, 5, 0.4, 0.75,
# 0.03] and Gamma_d = 20 (left out here: the robot's defaults, which for
# Baxter are these, drakeft.experiments.dynamic.PAPER_K1, PAPER_K2,
# PAPER_ADAPTATION_GAIN; other arms: drakeft.stability.default_gains),
# forgetting (delta), Phi_hat_r(0) = 0, q(0) = qdot(0) = 0 (the excitation
# starts at rest at 0) and the 30 s duration; every other value is documented
# on its field (control rate 2 kHz: the paper's 1 kHz is unstable with its
# gains). excitation_file '' is the robot's (Baxter: the paper's,
# diagrams/dynamic_excitation.yaml). The controller and the estimator are
# tagged unions: e.g.
# `controller: !Pid {}` or the shorthand `controller: pid`.
# tests/experiments/test_dynamic_diagram.py checks that this file equals the defaults.
robot:
  name: baxter
controller: !AdaptiveFiniteTime
  K2: []
  robust_term: boundary_layer
  boundary_layer: 0.5
  leakage: implicit
  discretization: explicit
  inertia_floor: 0.5
estimator: !DynamicFiniteTime
  forgetting: 2.0
  initial_information: 1.0
  time_step: 0.004
model_reduction: true
duration: 30.0
time_step: 0.0005
K1: []
lambda_: 5.0
saturate: true
excitation_file: ''
integration_scheme: runge_kutta2
log_period: 0.01
base_samples: 100
base_seed: 0
