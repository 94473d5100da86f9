# The default online-estimator campaign (issue 13): six estimators x 3 torque-noise
# levels x 10 seeds on the Baxter left arm, 20-s identification runs (180 cells).
#
#   drakeft benchmark diagrams/benchmark_baxter.yaml --out results/benchmark_baxter
#
# Each cell tracks diagrams/dynamic_excitation.yaml under Drake's
# InverseDynamicsController; the estimator (period 1 ms) sees the plant's
# acceleration and the applied torque plus white Gaussian noise of std
# torque_noise_sigma (N m), drawn every 1 ms. The inverse-dynamics torques along
# this excitation peak at 60 N m (joint 2; RMS 41), 2.4 N m (joints 5-6) and
# 0.04 N m (joint 7).
robots: [baxter]
estimators:
  ft: {kind: ft, forgetting: 2.0, initial_information: 1.0}
  gradient: {kind: gradient, gain: 0.2}
  rls: {kind: rls, forgetting: 0.5, initial_covariance: 1000.0}
  drem: {kind: drem, forgetting: 1.0, gain: 100.0}
  composite: {kind: composite, forgetting: 0.5, initial_gain: 1000.0}
  concurrent: {kind: concurrent, gain: 10.0, stack_size: 20, record_interval: 0.05}
sensors:
  clean: {}
  low: {torque_noise_sigma: 0.1}
  high: {torque_noise_sigma: 1.0}
seeds: 10
duration: 20.0
