# The natural adaptive law as the whole-arm controller (issue 23 item 2):
# Slotine-Li control tau = S_r Phi_hat - K1 s with all 70 standard parameters
# of Baxter's left arm adapted on the links' pseudo-inertias by the
# exponential-map step at the control period (every estimate physically
# consistent). Noise-free; no prior, so the initial guess is the documented
# default (every link a 1-kg solid sphere of radius 0.1 m at its origin).
# See docs/natural.md.
#   drakeft run diagrams/natural_baxter.yaml --out results/natural_baxter
robot:
  name: baxter
controller: !NaturalAdaptive
  adaptation_gain: 0.005
  step: exponential
estimator: none
duration: 10.0
time_step: 0.0005
