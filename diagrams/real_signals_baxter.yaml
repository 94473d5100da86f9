# Issue 11 acceptance: realistic sensors on Baxter, paper gains, friction on.
# 17-bit encoders (2 pi / 2^17 rad), white torque noise of 0.05 N m on the
# measured torque; viscous and Coulomb friction in the plant and in the model.
# The estimator is acceleration-free (regressor: filtered) and reads a lag-free
# velocity: the slope of the least-squares line through the 11 encoder samples
# of a 5-ms window (savitzky_golay, degree 1), with the position and the
# torque delayed to the window's centre (2.5 ms + one control period late;
# DelayedVelocityEstimator). The controller reads the plant's state
# (controller_sensors: false). The estimator forgets slowly: delta = 0.1 1/s
# with eta = 1e-3 (the paper's delta = 2 keeps a memory of ~0.5 s and is
# several times noisier than batch least squares on the same run), and the
# momentum filter is slow, l = 0.3 s (velocity errors enter S_f as M dv / l).
# See README "Real signals".
#   drakeft run diagrams/real_signals_baxter.yaml --seeds 10 --out results/rs_baxter
robot:
  name: baxter
controller: !AdaptiveFiniteTime {}
estimator: !DynamicFiniteTime
  forgetting: 0.1
  initial_information: 0.001
  time_step: 0.004
  regressor: filtered
  filter_time_constant: 0.3
duration: 30.0
time_step: 0.0005
friction:
  viscous: [1.0, 1.0, 0.5, 0.5, 0.2, 0.2, 0.05]
  coulomb: [0.5, 0.5, 0.3, 0.3, 0.1, 0.1, 0.05]
  coulomb_velocity: 0.05
sensors:
  encoder_resolution: 4.7936899621426287e-05
  velocity: savitzky_golay
  velocity_window: 0.005
  velocity_degree: 1
  velocity_time_constant: 0.005
  torque_noise_sigma: 0.05
  torque_bias: 0.0
  seed: 0
