# Issue 11 acceptance: the position-level FT kinematic estimator (law (12) on
# D and T built from W(q) and x - x0(q): no filter, no 1/l1) on the paper's
# 40-s trajectory with the paper's gains and noise sigma = 0.02 (1 dBW, 1 ms).
#   drakeft run diagrams/real_signals_kinematic_sigma_0.02.yaml --seeds 10 --out DIR
robot:
  name: baxter
estimator: position
duration: 40.0
time_step: 0.001
gain: 0.025
forgetting: 0.015
filter_time_constant: 0.01
initial_estimate: []
discretization: implicit
gradient_gain: 300000.0
noise_sigma: 0.02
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
#   encoder_resolution: 4.793689962142283e-05   # 2 pi / 2^17 rad
sensors:
  encoder_resolution: 0.0
  velocity: true
  velocity_time_constant: 0.0
  delay_steps: 0
  jitter_steps: 0
  seed: 0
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
