# Issue 22 acceptance: the Panda driven over LCM (drakeft drive against
# drakeft sim-driver), FT controller and estimator, with friction in the
# simulated arm and realistic sensors on its status: 20-bit encoders
# (2 pi / 2^20 rad) and white torque noise of 0.05 N m; the velocity is the
# driver's dq (libfranka's, lag-free). A lagging velocity biases the estimate:
# with `velocity: difference, velocity_time_constant: 0.002` (a 2-ms low-pass)
# drakeft run of this file ends at 1.3-1.4 % instead of 0.06 % (docs/drive.md).
# The estimator is acceleration-free (regressor: filtered), the only form a
# robot can feed.
# The same file runs in process for the comparison:
#   drakeft sim-driver --robot panda --lcm URL diagrams/drive_panda.yaml &
#   drakeft drive diagrams/drive_panda.yaml --lcm URL --out results/drive
#   drakeft run diagrams/drive_panda.yaml --out results/drive_inprocess
robot:
  name: panda
controller: !AdaptiveFiniteTime {}
estimator: !DynamicFiniteTime
  regressor: filtered
  filter_time_constant: 0.02
duration: 30.0
time_step: 0.001
friction:
  viscous: [0.6, 0.6, 0.5, 0.5, 0.2, 0.2, 0.05]
  coulomb: [0.3, 0.3, 0.2, 0.2, 0.1, 0.1, 0.05]
  coulomb_velocity: 0.05
sensors:
  encoder_resolution: 5.992112452678286e-06
  torque_noise_sigma: 0.05
