# The natural adaptive law as the whole-arm controller with joint terms
# (issue 23 item 2, issue 20 item 3): noise-free Baxter with viscous and
# Coulomb friction and armature in the plant (the settings of
# real_signals_friction.yaml) and adapted by the controller as positive
# scalars (the 1-D exponential-map step; docs/natural.md). The Lyapunov check:
#   python benchmarks/natural_controller.py diagrams/natural_friction_baxter.yaml
#   drakeft run diagrams/natural_friction_baxter.yaml --out results/natural_friction_baxter
robot:
  name: baxter
controller: !NaturalAdaptive {}
estimator: none
duration: 10.0
time_step: 0.0005
friction:
  viscous: [1.0, 1.0, 0.5, 0.5, 0.2, 0.2, 0.05]
  coulomb: [0.5, 0.5, 0.3, 0.3, 0.1, 0.1, 0.05]
  coulomb_velocity: 0.05
armature: [0.05, 0.05, 0.02, 0.02, 0.005, 0.005, 0.005]
