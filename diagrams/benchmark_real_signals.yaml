# The online-estimator campaign on real signals and several arms (issue 20,
# item 4): six estimators x Baxter, Panda, UR5 x two realistic sensor sets x
# 5 seeds (180 cells).
#
#   drakeft benchmark diagrams/benchmark_real_signals.yaml --out results/benchmark_real_signals --workers 2
#
# Each cell tracks the arm's shipped excitation (the paper's for Baxter,
# diagrams/excitations/NAME.yaml otherwise) under Drake's
# InverseDynamicsController on the exact model, plus the true friction torques
# at the reference (a pure identification run: the estimate never feeds back).
# The plant has the declared friction (viscous = joint damping, Coulomb = the
# CoulombFriction block); the estimator's model has its columns. The estimator
# reads the dynamic experiment's sensor blocks (drakeft.systems.sensors) and the
# acceleration-free filtered regressor: no plant acceleration.
#
# Every estimator runs with its documented defaults (drakeft.online.registry);
# the FT estimator's forgetting and initial information, and every estimator's
# filter time constant, are chosen by the dynamic experiment's rule
# (drakeft.experiments.dynamic.auto, docs/real_signals_defaults.md) from the
# declared signals: no per-arm tuning. `drakeft benchmark` prints them once per
# (arm, sensor set); results.csv has them in the `settings` column.
#
# Cost (docs/benchmark.md): duration and periods are chosen so that the 180
# cells fit 30 minutes on 2 workers of the 2-core machine.
robots: [baxter, panda, ur5]
estimators:
  ft: {kind: ft}
  gradient: {kind: gradient}
  rls: {kind: rls}
  drem: {kind: drem}
  composite: {kind: composite}
  concurrent: {kind: concurrent}
sensors:
  # 17-bit encoders, a lag-free Savitzky-Golay velocity over 4 ms, 0.05 N m of
  # white torque noise, friction.
  enc17_sg_0.05:
    encoder_resolution: 4.7936899621426287e-05  # 2 pi / 2^17 rad
    velocity: savitzky_golay
    velocity_window: 0.004
    torque_noise_sigma: 0.05
    friction: {viscous: 0.3, coulomb: 0.2, coulomb_velocity: 0.05}
    regressor: filtered
  # 14-bit encoders, a Savitzky-Golay velocity over 10 ms (over 4 ms the
  # quantization's velocity noise, ~0.035 rad/s, is of the order of the
  # Coulomb smoothing velocity: floor 6.6 % on Baxter), 0.15 N m of torque
  # noise, a 2-period delay of every measurement, friction. (A jitter of one
  # period -- jitter_steps: 1 -- puts the 1-ms samples of a 1 rad/s joint 1 mrad
  # off: the batch floor itself is then ~60 %, see docs/benchmark.md.)
  enc14_sg10_0.15_delay:
    encoder_resolution: 3.834951969714103e-04  # 2 pi / 2^14 rad
    velocity: savitzky_golay
    velocity_window: 0.01
    torque_noise_sigma: 0.15
    delay_steps: 2
    friction: {viscous: 0.3, coulomb: 0.2, coulomb_velocity: 0.05}
    regressor: filtered
seeds: 5
duration: 30.0
time_step: 0.004
sensor_time_step: 0.001
