# Issue 11 acceptance: the position-level FT kinematic estimator (law (12) on
# D and T built from W(q) and x - x0(q): no filter, no 1/l1) on the paper's
# 40-s trajectory and noise sigma = 0.01 (1 dBW: std 1.122 sigma per
# coordinate, drawn every 1 ms; noise_seed 0, + i for seed i of --seeds).
# Paper gains except the forgetting: vartheta = 0.001 1/s instead of 0.015
# (the weights e^-(vartheta (40 s - t)) then stay above 0.96, and the online
# estimate ends at 1.01x the batch least-squares floor over 10 seeds, against
# 1.13x with 0.015: README "Real signals").
#   drakeft run diagrams/real_signals_kinematic_sigma_0.01.yaml --seeds 10 --out DIR
robot:
  name: baxter
estimator: position
duration: 40.0
time_step: 0.001
gain: 0.025
forgetting: 0.001
filter_time_constant: 0.01
initial_estimate: []
discretization: implicit
gradient_gain: 300000.0
noise_sigma: 0.01
noise_seed: 0
noise_sample_period: 0.001
kp: []
kd: []
ki: []
plant_time_step: 0.001
enforce_joint_limits: false
reference_knot_spacing: 0.01
log_period: 0.01
# Ideal joint sensors (the paper's exact q, qdot). E.g. 17-bit encoders:
#   encoder_resolution: 4.7936899621426287e-05   # 2 pi / 2^17 rad
sensors:
  encoder_resolution: 0.0
  velocity: true
  velocity_time_constant: 0.0
  delay_steps: 0
  jitter_steps: 0
  seed: 0
# The controller reads the plant's exact state (true: the sensors' too).
controller_sensors: false
trajectory:
  amplitude: []
  phase: []
  offset: []
  frequency: 0.3
  moving_intervals:
  - [0.0, 12.0]
  - [18.0, 24.0]
integrator:
  integration_scheme: explicit_euler
  max_step_size: 0.001
  accuracy: 1.0e-06
  use_error_control: false
