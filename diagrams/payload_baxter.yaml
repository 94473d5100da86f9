# Issue 23: payload identification on Baxter with realistic sensors.
# At 0.5 s the arm picks up a 2-kg box (10 cm cube) whose centre is 5 cm off
# the flange, at 3 s swaps it for a 1-kg payload, at 5.5 s releases it. The
# estimator identifies the payload's 10 parameters from the end link's
# acceleration-free (momentum-filter) regressor columns, the known arm on the
# measured side; the controller adds the estimate to the known arm.
# Sensors: 17-bit encoders (2 pi / 2^17 rad), white torque noise of 0.05 N m;
# the estimator reads a lag-free velocity, the slope of the least-squares line
# through the 21 encoder samples of a 20-ms window (savitzky_golay, degree 1),
# with q and the torque delayed to the window's centre (10 ms late); the
# controller reads the differences of the counts, low-passed at 2 ms. The
# momentum filter is l = 100 ms: velocity errors enter S_f as M dv / l (with
# first differences of 17-bit counts, 0.02 rad/s of noise, the centre of mass
# was 40 cm off; see docs/payload.md). Viscous and Coulomb joint friction in
# the plant, known to the controller and the estimator.
#   drakeft run diagrams/payload_baxter.yaml --out results/payload_baxter
experiment: payload
robot: baxter
duration: 7.0
time_step: 0.001
payloads:
  - {time: 0.5, mass: 2.0, com: [0.0, 0.0, 0.05],
     inertia: [0.0033333333333333335, 0.0033333333333333335, 0.0033333333333333335, 0.0, 0.0, 0.0]}
  - {time: 3.0, mass: 1.0, com: [0.03, -0.02, 0.08],
     inertia: [0.002, 0.003, 0.004, 0.0, 0.0, 0.0]}
  - {time: 5.5, mass: 0.0, com: [0.0, 0.0, 0.0], inertia: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]}
estimator: !PayloadFiniteTime
  law: finite_time
  forgetting: 6.0
  time_constant: 0.1
  consistent: true
  prior_radius: 0.1
  change_threshold: 4.0
sensors:
  encoder_resolution: 4.79e-05
  velocity: savitzky_golay
  velocity_window: 0.02
  velocity_degree: 1
  velocity_time_constant: 0.002
  torque_noise_sigma: 0.05
  seed: 0
friction:
  viscous: [0.5, 0.5, 0.3, 0.3, 0.1, 0.1, 0.05]
  coulomb: [0.3, 0.3, 0.2, 0.2, 0.1, 0.1, 0.05]
  coulomb_velocity: 0.05
