"""The kinematic experiment's ``sensors:`` block (issue 11) and the position
estimator's floor: config errors, the samples the batch floor is computed on,
17-bit encoders against a derived bound, and the noise-free 40-s run."""

import dataclasses
import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
from pydrake.common import RandomGenerator
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from drakeft.cli import main
from drakeft.configs import ConfigError, load_config
from drakeft.experiments.kinematic import (
    KinematicExperimentConfig,
    chain_frames,
    make_kinematic_diagram,
    run_kinematic_experiment,
)
from drakeft.kinematics import BAXTER_DH, batch_least_squares, position_measurements
from drakeft.systems.sensors import SensorsConfig
from drakeft.validation import FieldError

ROOT = Path(__file__).resolve().parents[2]
H = BAXTER_DH.num_parameters
#: A 17-bit encoder: 2 pi / 2^17 rad per count.
RESOLUTION_17_BIT = 2 * math.pi / 2**17


def _write(tmp_path, text: str) -> Path:
    path = tmp_path / "kinematic.yaml"
    path.write_text("estimator: position\n" + text + "\n")
    return path


@pytest.mark.parametrize(
    "text, message",
    [
        (
            "sensors: {torque_noise_sigma: 0.05}",
            "sensors.torque_noise_sigma: expected 0 (the kinematic experiment "
            "measures no joint torque), got 0.05",
        ),
        (
            "sensors: {torque_bias: [0.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0]}",
            "sensors.torque_bias: expected 0",
        ),
        (
            "sensors: {encoder_resolution: 4.0}",
            "sensors.encoder_resolution: expected at most the range of joint "
            "'left_s0' (3.4), got 4.0",
        ),
        (
            "sensors: {encoder_resolution: [0.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0]}",
            "sensors.encoder_resolution[3]: expected at most the range of joint "
            "'left_e1' (2.67), got 3.0",
        ),
        (
            "sensors: {encoder_resolution: [0.001, 0.001]}",
            "sensors.encoder_resolution: expected a list of 7 finite numbers >= 0",
        ),
        ("sensors: {encoder_resolution: -1.0}", "sensors.encoder_resolution"),
        ("sensors: {velocity: false}", "sensors.velocity: expected true or"),
        ("sensors: {velocity: diff}", "sensors.velocity: expected true or"),
        (
            "sensors: {velocity_time_constant: -0.01}",
            "sensors.velocity_time_constant: expected a finite number >= 0",
        ),
        ("sensors: {delay_steps: -1}", "sensors.delay_steps"),
        ("sensors: {seed: -1}", "sensors.seed"),
    ],
)
def test_sensors_config_errors_are_one_line(tmp_path, text, message):
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as e:
        load_config(path)
    assert str(e.value).startswith(f"{path}: {message}")
    assert "\n" not in str(e.value)


def test_sensors_config_error_at_the_cli(tmp_path, capsys):
    path = _write(tmp_path, "sensors: {encoder_resolution: 4.0}")
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "sensors.encoder_resolution" in err and "left_s0" in err
    assert not (tmp_path / "out").exists()


def test_sensors_config_from_python_and_defaults():
    # A mapping is converted, and validate() checks it like the loader.
    config = KinematicExperimentConfig(sensors={"encoder_resolution": 1e-4})
    assert config.sensors == SensorsConfig(encoder_resolution=1e-4)
    config.validate()
    with pytest.raises(FieldError, match="sensors.torque_noise_sigma"):
        KinematicExperimentConfig(sensors={"torque_noise_sigma": 0.1}).validate()
    # The shipped real-signals configs hold ideal sensors (the paper's).
    for sigma in ("0.005", "0.01", "0.02"):
        _, loaded = load_config(
            ROOT / f"diagrams/real_signals_kinematic_sigma_{sigma}.yaml"
        )
        assert loaded.sensors == SensorsConfig() and loaded.sensors.is_ideal()
    # Ideal sensors add no block: the diagram is today's.
    _, handles = make_kinematic_diagram(KinematicExperimentConfig(duration=1.0))
    assert handles["sensors"] is None


def _simulate(config):
    """Runs the experiment's diagram as run_kinematic_experiment does; returns
    (handles, the final estimate, the final information [vec(D); T], the
    joint positions q_m (K, N) and measured positions x (K, 3) that the
    estimator's K updates read)."""
    diagram, handles = make_kinematic_diagram(config)
    simulator = Simulator(diagram)
    ApplySimulatorConfig(config.integrator.to_simulator_config(), simulator)
    context = simulator.get_mutable_context()
    diagram.SetRandomContext(context, RandomGenerator(int(config.noise_seed)))
    plant = handles["plant"]
    q0, qdot0, _ = handles["source"].evaluate(0.0)
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, q0)
    plant.SetVelocities(plant_context, qdot0)
    simulator.AdvanceTo(config.duration)

    def data(name):
        return handles[name].FindLog(context).data().T

    n = BAXTER_DH.num_joints
    # Row k + 1 of the ZeroOrderHold logs is what the update at t_k read.
    q = data("log_sampled_state")[1:, :n]
    x = data("log_sampled_position")[1:]
    return handles, data("log_estimate")[-1], data("log_information")[-1], q, x


def _weighted_sums(config, q, x):
    """D and T of eq. (10) over the samples: the estimator's own recursion."""
    W, y = position_measurements(BAXTER_DH, q, x)
    decay = math.exp(-config.forgetting * config.time_step)
    weight = (1 - decay) / config.forgetting
    w = weight * decay ** np.arange(len(q) - 1, -1, -1)
    D = np.einsum("k,kri,krj->ij", w, W, W)
    T = np.einsum("k,kri,kr->i", w, W, y)
    return W, w, D, T


def test_batch_floor_is_least_squares_on_the_estimators_own_samples():
    """The experiment's logged (q, x) samples are exactly what the position
    estimator read: one per update (1 ms), and its D and T are their weighted
    sums; so batch_ls_final_abs_error is least squares on the same data."""
    config = KinematicExperimentConfig(
        estimator="position", duration=2.0, noise_sigma=0.01, noise_seed=4
    )
    _, _, info, q, x = _simulate(config)
    assert len(q) == round(config.duration / config.time_step)
    _, _, D, T = _weighted_sums(config, q, x)
    np.testing.assert_allclose(info[: H * H], D.ravel(), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(info[H * H :], T, rtol=1e-11, atol=1e-13)
    # The noise is drawn anew at every sample (not held over several), with
    # the variance of 1 dBW: 10^0.1 sigma^2.
    W, y = position_measurements(BAXTER_DH, q, x)
    noise = y - W @ BAXTER_DH.theta
    assert len(np.unique(noise[:, 0])) == len(q)
    assert noise.std() / config.noise_sigma == pytest.approx(10**0.05, rel=0.05)
    floor = run_kinematic_experiment(config)["batch_ls_final_abs_error"]
    np.testing.assert_allclose(
        floor, np.abs(batch_least_squares(W, y) - BAXTER_DH.theta), rtol=1e-9
    )


def _encoder_error_bound(handles, config, q, delta):
    """Per-parameter bound on |theta_hat - theta| from encoders of resolution
    delta, noise-free.

    The regression reads y_k = x(q_k) - x0(q_m,k) = W(q_m,k) theta + r_k with
    r_k = x(q_k) - x(q_m,k), |q_k,i - q_m,k,i| <= delta / 2. By the mean value
    theorem |r_k,c| <= b_k,c = (delta / 2) sum_i |J_c,i| (J = dx/dq, from the
    plant's Jacobian at q_m,k; 1 % margin for J between q_m and q). The
    estimate's fixed point is D^-1 T = theta + sum_k L_k r_k with
    L_k = D^-1 w_k W_k^T, so for any rounding
        |theta_hat_j - theta_j| <= sum_k sum_c |L_k,jc| b_k,c,
    the exact worst case over |r_k,c| <= b_k,c.
    """
    W, w, D, _ = _weighted_sums(config, q, np.zeros((len(q), 3)))
    plant = handles["plant"]
    context = plant.CreateDefaultContext()
    names = chain_frames(handles["chain"], handles["robot"])
    frame_0, frame_E = (plant.GetFrameByName(name) for name in names)
    b = np.empty((len(q), 3))
    for k, qk in enumerate(q):
        plant.SetPositions(context, qk)
        J = plant.CalcJacobianTranslationalVelocity(
            context, JacobianWrtVariable.kQDot, frame_E, [0, 0, 0], frame_0, frame_0
        )
        b[k] = 1.01 * 0.5 * delta * np.abs(J).sum(axis=1)
    L = np.einsum("ij,krj->kri", np.linalg.inv(D), W) * w[:, None, None]
    return np.einsum("kri,kr->i", np.abs(L), b)


def test_17_bit_encoders_on_the_position_estimator_stay_within_the_bound():
    """Paper trajectory, 40 s, noise-free, 17-bit encoders on q: the estimator
    reads the quantized q, and the final error is within the worst-case
    rounding bound (measured: 6.1e-5 m max, bound 1.7e-3 m; a1 and d3 are
    correlated at -0.993 on this trajectory, hence the bound's size); with
    ideal sensors the same run ends at 1.2e-10 m."""
    config = KinematicExperimentConfig(
        estimator="position",
        sensors=SensorsConfig(encoder_resolution=RESOLUTION_17_BIT),
    )
    handles, theta_hat, info, q, x = _simulate(config)
    assert "encoder" in handles["sensors"].systems
    counts = q / RESOLUTION_17_BIT
    np.testing.assert_allclose(counts, np.round(counts), rtol=0, atol=1e-6)
    error = np.abs(theta_hat - BAXTER_DH.theta)
    bound = _encoder_error_bound(handles, config, q, RESOLUTION_17_BIT)
    print(f"17-bit: error {error} m, bound {bound} m")
    assert np.all(error <= bound + 1e-9)
    assert error.max() > 1e-6  # the rounding is there (ideal: 1.2e-10 m)
    # The online estimate is at its fixed point, the weighted LS on q_m.
    D, T = info[: H * H].reshape(H, H), info[H * H :]
    np.testing.assert_allclose(theta_hat, np.linalg.solve(D, T), rtol=0, atol=1e-9)


def test_velocity_difference_feeds_the_regressor_but_changes_no_estimate():
    """velocity: difference replaces the qdot the KinematicRegressor reads (its
    velocity_regressor R); no kinematic estimator reads R (the filtered form
    takes R_f from differences of W), so the estimate is bitwise today's."""
    ideal = KinematicExperimentConfig(duration=1.0)
    sensors = SensorsConfig(velocity="difference", velocity_time_constant=0.005)
    noisy = dataclasses.replace(ideal, sensors=sensors)
    handles, theta_hat, _, _, _ = _simulate(noisy)
    assert "velocity" in handles["sensors"].systems
    _, theta_ideal, _, _, _ = _simulate(ideal)
    np.testing.assert_array_equal(theta_hat, theta_ideal)


def test_noise_free_position_estimator_40_s():
    """Acceptance (issue 11): noise-free, the position form of the shipped
    real-signals config ends within 1e-9 m on the paper's 40-s trajectory
    (measured 9.3e-11 m; 1.2e-10 m with the paper's forgetting 0.015)."""
    _, config = load_config(ROOT / "diagrams/real_signals_kinematic_sigma_0.01.yaml")
    config = dataclasses.replace(config, noise_sigma=0.0)
    assert config.estimator == "position" and config.duration == 40.0
    dut = run_kinematic_experiment(config)
    assert np.max(dut["final_abs_error"]) < 1e-9
    assert np.max(dut["batch_ls_final_abs_error"]) < 1e-9


def test_floor_analysis_explains_the_notes_figure():
    """NOTES.md's 0.24 mm (sigma = 0.005) is one lucky draw: numpy's
    default_rng(0) with unit variance on the paper's reference. The 1-dBW noise
    model's expected final max |error| of plain least squares, the floor of
    any unbiased estimator on these samples, is 0.905 mm, above the issue's
    0.5 mm target."""
    spec = importlib.util.spec_from_file_location(
        "kinematic_position_noise", ROOT / "benchmarks/kinematic_position_noise.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    dut = module.floor_analysis(
        sigmas=(0.005,), draws=40_000, seeds=10, forgettings=(0.015,), ratio_draws=50
    )
    assert dut["samples"] == 40_000
    assert dut["cond"] == pytest.approx(1.0e4, rel=0.01)
    row = dut["rows"][0]
    assert row["notes_seed0_unit_variance"] == pytest.approx(2.44e-4, rel=0.01)
    # E[max |e|] = 0.1613 sqrt(10^0.1) sigma (Monte Carlo, 1e6 draws: 0.905 mm).
    assert row["expected_max_abs_error"] == pytest.approx(9.05e-4, rel=0.03)
    assert row["expected_max_abs_error"] > 0.5e-3
    # The paper's forgetting costs 0.8 % in expectation (1e6 draws: 1.0082).
    assert 1.0 < dut["forgetting"][0]["expected_ratio"] < 1.02


def test_delay_reads_the_joint_positions_of_earlier_periods():
    """delay_steps = d delays q (not x): the estimator's sample k pairs x_k with
    q_k-1-d (SampleDelay's own sampling adds one period to d; without a delay
    no sampler is added). The controller reads the exact state, so the motion
    is the same; the mispairing shows in the batch floor on those samples."""
    ideal = KinematicExperimentConfig(estimator="position", duration=3.0)
    delayed = dataclasses.replace(ideal, sensors=SensorsConfig(delay_steps=1))
    _, _, _, q, x = _simulate(ideal)
    handles, _, _, q_delayed, x_delayed = _simulate(delayed)
    assert "state_delay" in handles["sensors"].systems
    np.testing.assert_array_equal(x_delayed, x)
    np.testing.assert_array_equal(q_delayed[2:], q[:-2])
    exact = batch_least_squares(*position_measurements(BAXTER_DH, q, x))
    mispaired = batch_least_squares(*position_measurements(BAXTER_DH, q_delayed, x))
    assert np.abs(exact - BAXTER_DH.theta).max() < 1e-9
    assert np.abs(mispaired - BAXTER_DH.theta).max() > 1e-6


def test_controller_sensors_changes_the_motion_not_the_consistency():
    """controller_sensors: the InverseDynamicsController reads the differenced
    velocity too, so the arm moves differently; the estimation (exact q) stays
    consistent: the batch floor on its samples is rounding."""
    sensors = SensorsConfig(velocity="difference", velocity_time_constant=0.005)
    ideal = KinematicExperimentConfig(estimator="position", duration=3.0)
    dut = run_kinematic_experiment(
        dataclasses.replace(ideal, sensors=sensors, controller_sensors=True)
    )
    reference = run_kinematic_experiment(dataclasses.replace(ideal, sensors=sensors))
    q_ideal = run_kinematic_experiment(ideal)["logs"]["q"]
    np.testing.assert_array_equal(reference["logs"]["q"], q_ideal)
    assert np.abs(dut["logs"]["q"] - q_ideal).max() > 1e-6
    assert np.max(dut["batch_ls_final_abs_error"]) < 1e-9
    with pytest.raises(FieldError, match="controller_sensors"):
        dataclasses.replace(ideal, controller_sensors="yes").validate()


def test_seeds_offset_the_kinematic_sensor_seed_too():
    from drakeft.configs import load_paper_config
    from drakeft.experiments.seeds import seed_config

    config = load_paper_config("kinematic")
    dut = seed_config("kinematic", config, 3)
    assert dut.noise_seed == config.noise_seed + 3
    assert dut.sensors.seed == config.sensors.seed + 3
    assert seed_config("kinematic", config, 0) is config
