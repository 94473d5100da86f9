# The natural adaptive law as the whole-arm controller with realistic signals
# on the Panda (issue 23 item 2): the signals of
# diagrams/natural_real_signals_baxter.yaml (17-bit encoders, white torque
# noise of 0.05 N m, viscous and Coulomb friction in the plant, adapted by the
# controller as positive scalars beside the 70 inertial parameters), the same
# friction values. The FT estimator runs beside the controller and is logged
# (estimator_final_rel_error), not read; the controller reads the plant's
# state (controller_sensors: false). See docs/natural.md.
#   drakeft run diagrams/natural_real_signals_panda.yaml --out results/natural_rs_panda
robot:
  name: panda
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
