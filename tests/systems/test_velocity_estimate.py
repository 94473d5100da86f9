"""The lag-free, delayed velocity estimate for identification
(derivative_stencil, DelayedVelocityEstimator, sensors.velocity: central |
savitzky_golay): closed forms without simulating, the measured truncation
order on an exact trajectory, the sample alignment with the zero-order-held
torque in the dynamic experiment's diagram, and the old "difference" path."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drakeft.configs import load_config
from drakeft.experiments.dynamic import make_dynamic_diagram, run_dynamic_experiment
from drakeft.experiments.dynamic.config import validate
from drakeft.systems.sensors import (
    DelayedVelocityEstimator,
    SensorsConfig,
    derivative_stencil,
)
from drakeft.validation import FieldError

ROOT = Path(__file__).resolve().parents[2]
H = 5e-4


# ------------------------------------------------------------------- stencils
@pytest.mark.parametrize("m", [1, 2, 5, 12])
def test_stencils_closed_forms(m):
    j = np.arange(-m, m + 1)
    dut = derivative_stencil("central", m)
    expected = np.zeros(2 * m + 1)
    expected[0], expected[-1] = -1 / (2 * m), 1 / (2 * m)
    np.testing.assert_array_equal(dut, expected)
    # Savitzky-Golay degree 1 (and 2): w_j = 3 j / (m (m + 1) (2m + 1)).
    sg1 = 3.0 * j / (m * (m + 1) * (2 * m + 1))
    np.testing.assert_allclose(derivative_stencil("savitzky_golay", m, 1), sg1, 1e-12)
    np.testing.assert_allclose(derivative_stencil("savitzky_golay", m, 2), sg1, 1e-12)
    for degree in range(1, min(2 * m, 7) + 1):
        w = derivative_stencil("savitzky_golay", m, degree)
        np.testing.assert_array_equal(w, -w[::-1])
        # Exact slope at 0 of every polynomial up to its degree rounded up to
        # even (the even power's slope at 0 is 0 on a symmetric window).
        top = degree if degree % 2 == 0 else degree + 1
        for p in range(top + 1):
            scale = np.abs(w) @ np.abs(j.astype(float)) ** p
            assert abs(w @ j.astype(float) ** p - (p == 1)) < 1e-12 * scale, p


def test_stencil_bad_input():
    with pytest.raises(ValueError, match="scheme must be one of"):
        derivative_stencil("kalman", 3)
    with pytest.raises(ValueError, match="half_window must be >= 1"):
        derivative_stencil("central", 0)
    with pytest.raises(ValueError, match="degree must be in 1..4"):
        derivative_stencil("savitzky_golay", 2, 5)


# ----------------------------------------------------------- the block alone
def _step(dut, context, q, u):
    dut.get_input_port_position().FixValue(context, q)
    dut.get_input_port_torque().FixValue(context, u)
    context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(context))


@pytest.mark.parametrize(
    "scheme, m, degree",
    [("central", 3, 1), ("savitzky_golay", 4, 1), ("savitzky_golay", 4, 3)],
)
def test_delayed_velocity_estimator_closed_form(scheme, m, degree):
    """After the update at t_j: q_out = q_j-m, v_out = sum_i w_i q_j-m+i / h,
    u_out = u_j-m; before t = 0 the arm is at rest at (q_0, u_0)."""
    n = 3
    w = derivative_stencil(scheme, m, degree)
    dut = DelayedVelocityEstimator(n, H, w)
    assert not dut.HasAnyDirectFeedthrough()
    assert dut.half_window == m and dut.delay == pytest.approx((m + 1) * H)
    context = dut.CreateDefaultContext()
    rng = np.random.default_rng(4)
    Q = np.cumsum(rng.normal(size=(40, n)) * 1e-3, axis=0)
    U = rng.normal(size=(40, n))
    dut.get_input_port_position().FixValue(context, Q[0])
    dut.get_input_port_torque().FixValue(context, U[0])
    dut.ExecuteInitializationEvents(context)
    Qp = np.vstack([np.tile(Q[0], (2 * m, 1)), Q])  # q_-2m .. q_39
    Up = np.vstack([np.tile(U[0], (m, 1)), U])
    for k in range(len(Q)):
        _step(dut, context, Q[k], U[k])
        x = dut.get_output_port_estimated_state().Eval(context)
        window = Qp[k : k + 2 * m + 1]  # q_k-2m .. q_k
        np.testing.assert_array_equal(x[:n], Q[max(k - m, 0)])
        np.testing.assert_allclose(x[n:], w @ window / H, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(dut.get_output_port_torque().Eval(context), Up[k])
    assert dut.get_output_port_rejected_count().Eval(context)[0] == 0


def test_bad_samples_are_counted_and_spoil_only_their_windows():
    n, m = 2, 2
    w = derivative_stencil("central", m)
    dut = DelayedVelocityEstimator(n, H, w)
    context = dut.CreateDefaultContext()
    dut.get_input_port_position().FixValue(context, np.zeros(n))
    dut.get_input_port_torque().FixValue(context, np.zeros(n))
    dut.ExecuteInitializationEvents(context)
    c = np.array([0.3, -0.7])
    outputs = []
    for k in range(1, 16):
        q = c * k * H if k != 5 else np.array([np.nan, 0.0])
        u = np.full(n, float(k)) if k != 9 else np.array([0.0, np.inf])
        _step(dut, context, q, u)
        outputs.append(
            (
                dut.get_output_port_estimated_state().Eval(context).copy(),
                dut.get_output_port_torque().Eval(context).copy(),
            )
        )
    assert dut.get_output_port_rejected_count().Eval(context)[0] == 2
    for k, (x, u) in enumerate(outputs, start=1):
        # The position q_5 lies in the windows of the updates k = 5 .. 5 + 2m.
        assert np.all(np.isnan(x[n:])) == (5 <= k <= 5 + 2 * m), k
        if not 5 <= k <= 5 + 2 * m and k > 2 * m:
            np.testing.assert_allclose(x[n:], c, rtol=1e-9)  # exact on a ramp
        assert np.isnan(x[0]) == (k == 5 + m)
        # The torque u_9 comes out once, m updates later.
        assert np.all(np.isfinite(u)) == (k != 9 + m), k
    with pytest.raises(ValueError, match="antisymmetric derivative stencil"):
        DelayedVelocityEstimator(2, H, [-1.0, 0.0, 2.0])
    with pytest.raises(ValueError, match="2m \\+ 1 >= 3 entries"):
        DelayedVelocityEstimator(2, H, [-1.0, 1.0])


# -------------------------------------------------- order on an exact signal
def _signal(t):
    """A smooth test trajectory (2 joints) and its exact derivatives."""
    a, f = np.array([0.4, -0.25]), np.array([1.3, 2.1])
    q = a * np.sin(f * t[:, None] + 0.3)
    v = a * f * np.cos(f * t[:, None] + 0.3)
    return q, v


@pytest.mark.parametrize(
    "scheme, degree, order, constant",
    [
        ("central", 1, 2, 1.0 / 6.0),  # d^2/6 qdddot
        ("savitzky_golay", 1, 2, 0.1),  # ~ d^2/10 qdddot (large m)
        ("savitzky_golay", 3, 4, None),
    ],
)
def test_truncation_order_on_an_exact_trajectory(scheme, degree, order, constant):
    """The error of v at the window's centre against the true qdot(t - d)
    falls as d^order (measured over d = 4, 8, 16, 32 ms at h = 0.5 ms)."""
    t = np.arange(0.0, 2.0, H)
    q, v = _signal(t)
    errors, ds = [], []
    for m in (8, 16, 32, 64):
        w = derivative_stencil(scheme, m, degree)
        est = sum(w[i] * q[i : len(q) - 2 * m + i] for i in range(2 * m + 1)) / H
        truth = v[m : len(q) - m]  # qdot at the window's centre t_j - d
        errors.append(np.abs(est - truth).max())
        ds.append(m * H)
    slopes = np.diff(np.log(errors)) / np.diff(np.log(ds))
    assert np.all(np.abs(slopes - order) < 0.15), slopes
    if constant is not None:
        # error / (d^2 max|qdddot|) -> the leading constant
        qddd = np.max(np.abs(np.array([0.4, -0.25]) * np.array([1.3, 2.1]) ** 3))
        assert errors[-1] / (ds[-1] ** 2 * qddd) == pytest.approx(constant, rel=0.05)


# --------------------------------------------- alignment in the real diagram
def _lag_free_config(**sensors):
    _, config = load_config(ROOT / "diagrams/real_signals_noise_free.yaml")
    return dataclasses.replace(config, duration=0.05, sensors=SensorsConfig(**sensors))


@pytest.mark.parametrize(
    "scheme, delay_steps",
    [("central", 0), ("savitzky_golay", 0), ("savitzky_golay", 2)],
)
def test_estimator_reads_the_state_and_the_held_torque_of_one_instant(
    scheme, delay_steps
):
    """In the dynamic experiment's diagram (noise-free, unquantized), what the
    FilteredRegressor reads at its update t_j is exactly the undelayed pairing
    of t_k, k = j - m - 1: the plant's q(t_k), the stencil on the plant's q
    around t_k, and the applied torque held over [t_k-1, t_k) (bitwise); the
    velocity is centred on t_k (no lag). A SampleDelay of D periods before
    the sensors (``delay_steps``) shifts both alike, by D + 1."""
    m = 3
    config = _lag_free_config(
        velocity=scheme, velocity_window=2 * m * H, delay_steps=delay_steps
    )
    lag = m + 1 + (delay_steps + 1 if delay_steps else 0)
    diagram, parts = make_dynamic_diagram(config)
    block = diagram.GetSubsystemByName("sensors_delayed_velocity")
    regressor = diagram.GetSubsystemByName("dynamic_regressor")
    saturation = diagram.GetSubsystemByName("saturation")
    assert block.half_window == m
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant = parts.plant
    q0, v0, _ = parts.excitation.evaluate(0.0)
    plant.SetPositions(plant.GetMyMutableContextFromRoot(context), q0)
    plant.SetVelocities(plant.GetMyMutableContextFromRoot(context), v0)
    simulator.Initialize()
    reg_context = regressor.GetMyContextFromRoot(context)
    sat_context = saturation.GetMyContextFromRoot(context)
    plant_context = plant.GetMyContextFromRoot(context)
    rows = []
    for j in range(0, 100):
        # On return the updates at t_j are pending: the ports hold what the
        # regressor's update at t_j reads.
        simulator.AdvanceTo(j * H)
        rows.append(
            [
                plant.GetPositions(plant_context).copy(),
                plant.GetVelocities(plant_context).copy(),
                saturation.get_output_port().Eval(sat_context).copy(),
                regressor.get_input_port_actuation().Eval(reg_context).copy(),
                regressor.get_input_port_estimated_state().Eval(reg_context).copy(),
            ]
        )
    q, v, applied, u, x = (np.array(c) for c in zip(*rows, strict=True))
    assert np.abs(np.diff(applied, axis=0)).max() > 0.1  # the torque does change
    w = derivative_stencil(scheme, m)
    n = q.shape[1]
    for j in range(3 * m + 2 + lag, len(rows)):
        k = j - lag
        np.testing.assert_array_equal(x[j, :n], q[k])
        np.testing.assert_array_equal(u[j], applied[k])
        np.testing.assert_allclose(
            x[j, n:], w @ q[k - m : k + m + 1] / H, rtol=1e-12, atol=1e-12
        )
    # No lag: the estimate is centred on t_k (a one-sample lag would be
    # several times further from the plant's qdot).
    ks = np.arange(3 * m + 2 + lag, len(rows)) - lag
    centred = np.abs(x[ks + lag, n:] - v[ks]).mean()
    lagged = np.abs(x[ks + lag, n:] - v[ks - 1]).mean()
    assert centred < 0.25 * lagged, (centred, lagged)
    # Before the window fills, the arm is taken at rest: (q_0, 0, the first
    # torque reading).
    np.testing.assert_array_equal(x[1, :n], q[0])
    np.testing.assert_allclose(x[1, n:], np.zeros(n), rtol=0, atol=1e-20)


def test_lag_free_config_validation():
    bad = [
        (dict(velocity="central", velocity_window=0.0025), "must be an even number"),
        (dict(velocity="central", velocity_window=0.0), "velocity_window must be"),
        (
            dict(velocity="savitzky_golay", velocity_window=0.001, velocity_degree=3),
            "velocity_degree = 3 needs more than the 3 samples",
        ),
        (dict(velocity="savitzky_golay", velocity_degree=0), "velocity_degree must"),
        (dict(velocity="kalman"), "'central' or 'savitzky_golay'"),
    ]
    for fields, match in bad:
        with pytest.raises(FieldError, match=match) as e:
            validate(_lag_free_config(**fields))
        assert "\n" not in str(e.value)
    validate(_lag_free_config(velocity="savitzky_golay", velocity_window=0.005))


# ------------------------------------------------------------ the old paths
def test_difference_path_is_unchanged():
    """velocity: difference still feeds the estimator (and a sensing
    controller) the VelocityEstimator's filtered difference, undelayed, with
    the torque straight from the noise adder; no delayed block is added."""
    config = _lag_free_config(velocity="difference", velocity_time_constant=0.005)
    config = dataclasses.replace(config, controller_sensors=True)
    diagram, _ = make_dynamic_diagram(config)
    names = {s.get_name() for s in diagram.GetSystems()}
    assert "sensors_velocity" in names and "sensors_delayed_velocity" not in names
    regressor = diagram.GetSubsystemByName("dynamic_regressor")
    controller = diagram.GetSubsystemByName("controller")
    mux = diagram.GetSubsystemByName("sensors_mux")
    sources = {
        (sys_in.get_name(), i): sys_out.get_name()
        for (sys_in, i), (sys_out, _) in diagram.connection_map().items()
    }
    state_index = regressor.get_input_port_estimated_state().get_index()
    assert sources[(regressor.get_name(), state_index)] == mux.get_name()
    ctrl_index = controller.get_input_port_estimated_state().get_index()
    assert sources[(controller.get_name(), ctrl_index)] == mux.get_name()


def test_noise_free_run_with_the_lag_free_velocity_meets_the_acceptance():
    """The noise-free acceptance (paper gains, acceleration-free, 30 s) with
    the estimator on the delayed Savitzky-Golay velocity of real_signals_baxter
    (5-ms window) instead of the plant's: relative error <= 1e-4, every base
    parameter within max(1 %, 1e-4). Measured: 1.86e-5."""
    _, config = load_config(ROOT / "diagrams/real_signals_noise_free.yaml")
    config = dataclasses.replace(
        config,
        sensors=SensorsConfig(velocity="savitzky_golay", velocity_window=0.005),
    )
    m = run_dynamic_experiment(config).metrics
    assert m["reads_acceleration"] is False
    assert m["estimator_final_rel_error"] <= 1e-4
    assert m["num_outside_tolerance"] == 0
    assert m.get("diverged") is None


@pytest.mark.parametrize(
    "velocity, expected",
    [
        # VelocityEstimator holds on the bad reading; the regressor gets the
        # NaN position through the mux and skips that one sample.
        ("difference", {"sensors_velocity": 1, "dynamic_regressor": 1}),
        # The delayed block stores it; its 2m + 1 = 11 windows are NaN and the
        # regressor skips exactly those.
        ("savitzky_golay", {"sensors_delayed_velocity": 1, "dynamic_regressor": 11}),
    ],
)
def test_a_nan_measurement_is_counted_in_rejected_samples(
    monkeypatch, velocity, expected
):
    """One NaN encoder reading (at t = 0.2 s) in the real-signals run: the
    blocks that see it count it in metrics ``rejected_samples``, and the
    estimate stays finite and next to the clean run's."""
    from drakeft.systems.sensors import EncoderQuantizer

    _, config = load_config(ROOT / "diagrams/real_signals_baxter.yaml", duration=0.5)
    sensors = dataclasses.replace(config.sensors, velocity=velocity)
    config = dataclasses.replace(config, sensors=sensors)
    clean = run_dynamic_experiment(config)
    calc = EncoderQuantizer._calc
    bad_time = 0.2

    def spoiled(self, context, output):
        calc(self, context, output)
        if abs(context.get_time() - bad_time) < 1e-9:
            output.SetAtIndex(3, np.nan)

    monkeypatch.setattr(EncoderQuantizer, "_calc", spoiled)
    dut = run_dynamic_experiment(config)
    rejected = dut.metrics["rejected_samples"]
    assert rejected.pop("estimator") == 0
    assert {k: v for k, v in rejected.items() if v} == expected
    assert clean.metrics["rejected_samples"]["dynamic_regressor"] == 0
    a = dut.metrics["estimator_final_rel_error"]
    b = clean.metrics["estimator_final_rel_error"]
    assert np.isfinite(a) and abs(a - b) < 0.01 * b


def test_add_sensors_lag_free_ports():
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from drakeft import models
    from drakeft.systems.sensors import add_sensors

    def build(measure_state, torque=True):
        builder = DiagramBuilder()
        plant = builder.AddNamedSystem("plant", MultibodyPlant(0.0))
        models.add_baxter(plant)
        plant.Finalize()
        source = builder.AddSystem(ConstantVectorSource(np.zeros(7)))
        config = SensorsConfig(velocity="central", velocity_window=0.002)
        return add_sensors(
            builder,
            plant,
            config,
            H,
            source.get_output_port() if torque else None,
            measure_state=measure_state,
        )

    dut = build(True)
    assert dut.state is not None and "velocity" in dut.systems
    assert dut.estimator_state.get_system().get_name() == "sensors_delayed_velocity"
    assert dut.estimator_torque.get_system() is dut.estimator_state.get_system()
    assert dut.estimator_delay == pytest.approx(3 * H)
    dut = build(False)
    assert dut.state is None and dut.velocity is None and "velocity" not in dut.systems
    with pytest.raises(ValueError, match="pass torque_port"):
        build(False, torque=False)
