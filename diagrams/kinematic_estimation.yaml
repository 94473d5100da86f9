# The paper's kinematic-estimation setup (Section V-A, Figs. 4-13): the one
# place that holds its gains. Load with
#   pydrake.common.yaml.yaml_load_typed(schema=KinematicExperimentConfig, ...)
# (drakeft.experiments.kinematic.load_kinematic_config). Every field equals the
# dataclass default (tests/experiments/test_kinematic_diagram.py checks it).
#   gain = Gamma (m/s), forgetting = vartheta (1/s), filter_time_constant = l1 (s),
#   initial_estimate = theta_hat(0) = [a1, a3, a5, d3, d5, d7] (m).
#   gradient_gain: best of the sweep in `kinematic_estimation.py --gradient-sweep`.
#   noise_*: sigma of d = sigma w (w of power 1 dBW), RandomSource seed and
#   sample period (s); the paper gives no rate, 1 ms is the control rate.
#   enforce_joint_limits: false follows the paper's reference, which goes
#   below e1's -0.05 rad limit (see the dataclass).
#   kp, kd, ki: InverseDynamicsController gains (the "internal position
#   controller"; not given by the paper); empty: 100, 20, 0 on every joint.
#   Arm-dependent fields left empty take the robot's values; for Baxter the
#   paper's: initial_estimate = [0.05, 0.05, 0.05, 0.2, 0.19, 0.1] and the
#   trajectory amplitude [0.1, 0.1, 0.3, 0.3, 0.5, 0.5, 0.5], phase [0.0, 0.4,
#   0.1, 0.3, 0.6, 0.8, 0.5], offset [0.2, 0.15, -0.1, -0.1, 0.0, 0.0, 0.0]
#   (drakeft.systems.trajectories.PAPER_INTERVAL_EXCITATION).
robot:
  name: baxter
estimator: ft
duration: 40.0
time_step: 0.001
gain: 0.025
forgetting: 0.015
filter_time_constant: 0.01
initial_estimate: []
discretization: implicit
gradient_gain: 300000.0
noise_sigma: 0.0
noise_seed: 0
noise_sample_period: 0.001
kp: []
kd: []
ki: []
plant_time_step: 0.001
enforce_joint_limits: false
reference_knot_spacing: 0.01
log_period: 0.01
trajectory:
  amplitude: []
  phase: []
  offset: []
  frequency: 0.3
  moving_intervals:
  - [0.0, 12.0]
  - [18.0, 24.0]
integrator:
  integration_scheme: explicit_euler
  max_step_size: 0.001
  accuracy: 1.0e-06
  use_error_control: false
