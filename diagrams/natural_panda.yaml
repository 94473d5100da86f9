# The natural adaptive law as the whole-arm controller on the Panda (issue 23
# item 2): as diagrams/natural_baxter.yaml (noise-free, default initial
# guess, K1 the Panda's default-gain rule). See docs/natural.md.
#   drakeft run diagrams/natural_panda.yaml --out results/natural_panda
robot:
  name: panda
controller: !NaturalAdaptive
  adaptation_gain: 0.005
  step: exponential
estimator: none
duration: 10.0
time_step: 0.0005
