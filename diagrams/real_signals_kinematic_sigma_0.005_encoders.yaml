# Issue 11, realistic joint sensors on the kinematic side: the acceptance run
# of real_signals_kinematic_sigma_0.005.yaml (position-level FT, paper
# trajectory, 40 s, vartheta = 0.001 1/s, 1-dBW noise sigma = 0.005 on x every
# 1 ms) with 17-bit joint encoders (2 pi / 2^17 rad per count) on the q that
# W(q) and x0(q) read. Noise-free the encoders alone leave 6.3e-5 m
# (tests/systems/test_kinematic_sensors.py).
#   drakeft run diagrams/real_signals_kinematic_sigma_0.005_encoders.yaml --seeds 10 --out DIR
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
noise_sigma: 0.005
noise_seed: 0
noise_sample_period: 0.001
kp: []
kd: []
ki: []
plant_time_step: 0.001
enforce_joint_limits: false
reference_knot_spacing: 0.01
log_period: 0.01
sensors:
  encoder_resolution: 4.7936899621426287e-05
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
