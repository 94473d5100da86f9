# The natural adaptive law as the whole-arm controller with realistic signals
# (issue 23 item 2), in the setting of diagrams/real_signals_baxter.yaml:
# 17-bit encoders, white torque noise of 0.05 N m, viscous and Coulomb
# friction in the plant, adapted by the controller as positive scalars beside
# the 70 inertial parameters (the 1-D exponential-map step). The FT
# estimator of real_signals_baxter.yaml runs beside the controller and is
# logged (estimator_final_rel_error), not read. The controller reads the
# plant's state (controller_sensors: false) as in real_signals_baxter.yaml:
# with the measured velocity every controller here diverges at Baxter's K1
# (see controller_sensors in drakeft.experiments.dynamic.config).
# See docs/natural.md.
#   drakeft run diagrams/natural_real_signals_baxter.yaml --out results/natural_rs_baxter
robot:
  name: baxter
controller: !NaturalAdaptive {}
estimator: !DynamicFiniteTime
  forgetting: 0.1
  initial_information: 0.001
  time_step: 0.004
  regressor: filtered
  filter_time_constant: 0.3
duration: 10.0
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
