# Issue 11 acceptance: noise-free Baxter, paper gains, acceleration-free, with
# viscous and Coulomb friction and armature in the plant (joint damping, the
# CoulombFriction block on the actuation path, JointActuator rotor inertia)
# and in the model (viscous, Coulomb and armature columns: 62 base parameters;
# the controller reads the 43 inertial ones, drakeft.experiments.dynamic
# joint_terms(...).selection).
#   drakeft run diagrams/real_signals_friction.yaml --out results/rs_friction
robot:
  name: baxter
controller: !AdaptiveFiniteTime {}
estimator: !DynamicFiniteTime
  forgetting: 2.0
  initial_information: 1.0
  time_step: 0.004
  regressor: filtered
  filter_time_constant: 0.02
duration: 30.0
time_step: 0.0005
friction:
  viscous: [1.0, 1.0, 0.5, 0.5, 0.2, 0.2, 0.05]
  coulomb: [0.5, 0.5, 0.3, 0.3, 0.1, 0.1, 0.05]
  coulomb_velocity: 0.05
armature: [0.05, 0.05, 0.02, 0.02, 0.005, 0.005, 0.005]
