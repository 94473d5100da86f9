# Issue 11 acceptance: noise-free Baxter, paper gains, acceleration-free.
# The estimator reads (S_f, tau_f) of the momentum form filtered by
# 1/(l s + 1) (FilteredRegressor): no block reads the plant's acceleration
# (metrics.json reads_acceleration: false). Everything else is the paper's
# setup (diagrams/dynamic_estimation.yaml).
#   drakeft run diagrams/real_signals_noise_free.yaml --out results/rs_clean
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
