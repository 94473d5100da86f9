"""Unit tests of the kinematic-estimation LeafSystems, without simulating them."""

import math

import numpy as np
import pytest
from pydrake.common import RandomGenerator
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from drakeft import laws, models
from drakeft.kinematics import BAXTER_DH, DHChain
from drakeft.systems.kinematic import (
    FiniteTimeKinematicEstimator,
    GradientKinematicEstimator,
    KinematicFilter,
    KinematicRegressor,
)
from drakeft.systems.sensors import (
    NOISE_POWER_1DBW_VARIANCE,
    EndEffectorPositionSensor,
    add_position_noise,
)
from drakeft.systems.trajectories import (
    PAPER_INTERVAL_EXCITATION,
    IntervalExcitationSource,
    interval_excitation_trajectory,
)

H = 1e-3
L1 = 0.01
NUM = 6


def _generic_chain():
    """A 4-joint chain with known lengths and a tool offset, so x0 != 0."""
    return DHChain(
        alpha=np.array([0.0, -np.pi / 2, np.pi / 2, -np.pi / 2]),
        a=np.array([0.0, 0.07, 0.02, 0.05]),
        d=np.array([0.3, 0.0, 0.36, 0.1]),
        theta_offset=np.array([0.0, np.pi / 2, 0.0, 0.3]),
        unknown=(1, 3, 4 + 2),
        tool=np.array([0.01, -0.02, 0.15]),
    )


# ------------------------------------------------------------------ regressor
@pytest.mark.parametrize(
    "chain", [BAXTER_DH, _generic_chain()], ids=["baxter", "generic"]
)
def test_regressor_matches_dhchain(chain):
    dut = KinematicRegressor(chain)
    context = dut.CreateDefaultContext()
    rng = np.random.default_rng(0)
    n, h = chain.num_joints, chain.num_parameters
    for _ in range(50):
        q, qdot = rng.uniform(-2, 2, n), rng.uniform(-1, 1, n)
        dut.get_input_port_estimated_state().FixValue(
            context, np.concatenate([q, qdot])
        )
        W, x0 = chain.position_regressor(q)
        Wa = dut.get_output_port_position_regressor().Eval(context).reshape(3, h + 1)
        np.testing.assert_allclose(Wa[:, :h], W, atol=1e-15)
        np.testing.assert_allclose(Wa[:, h], x0, atol=1e-15)
        R = dut.get_output_port_velocity_regressor().Eval(context).reshape(3, h)
        np.testing.assert_allclose(R, chain.velocity_regressor(q, qdot), atol=1e-15)
    assert dut.HasDirectFeedthrough(0, 0)


def test_regressor_rejects_non_chain():
    with pytest.raises(ValueError, match="DHChain"):
        KinematicRegressor("baxter")


# --------------------------------------------------------------------- filter
def _filter_with_inputs(dut, Wa, x):
    context = dut.CreateDefaultContext()
    dut.get_input_port_position_regressor().FixValue(context, Wa)
    dut.get_input_port_measured_position().FixValue(context, x)
    return context


def _step(dut, context):
    values = dut.EvalUniquePeriodicDiscreteUpdate(context)
    context.SetDiscreteState(values)


def test_filter_matches_exact_discrete_solution():
    """u_f,k = a^k u_0 + sum_j a^(k-1-j) (1 - a) u_j for held samples u_j."""
    rng = np.random.default_rng(1)
    dut = KinematicFilter(NUM, L1, H)
    nw = 3 * (NUM + 1)
    samples = [rng.normal(size=nw + 3) for _ in range(40)]
    context = _filter_with_inputs(dut, samples[0][:nw], samples[0][nw:])
    dut.ExecuteInitializationEvents(context)
    a = math.exp(-H / L1)
    for k in range(len(samples)):
        if k > 0:
            dut.get_input_port_position_regressor().FixValue(context, samples[k][:nw])
            dut.get_input_port_measured_position().FixValue(context, samples[k][nw:])
            _step(dut, context)
        u_f = a**k * samples[0] + sum(
            a ** (k - 1 - j) * (1 - a) * samples[j] for j in range(k)
        )
        u = samples[k]
        W = u[:nw].reshape(3, NUM + 1)
        Wf = u_f[:nw].reshape(3, NUM + 1)
        Rf = dut.get_output_port_filtered_regressor().Eval(context).reshape(3, NUM)
        np.testing.assert_allclose(Rf, (W[:, :NUM] - Wf[:, :NUM]) / L1, atol=1e-10)
        xdot_f = dut.get_output_port_filtered_velocity().Eval(context)
        expected = ((u[nw:] - u_f[nw:]) - (W[:, NUM] - Wf[:, NUM])) / L1
        np.testing.assert_allclose(xdot_f, expected, atol=1e-10)
    # The exact solution is the continuous filter at t_k for a held input.
    np.testing.assert_allclose(a, np.exp(-H / L1))


def test_filter_is_consistent_with_position_model():
    """x = W theta + x0 sample by sample => R_f theta = xdot_f to rounding."""
    rng = np.random.default_rng(2)
    theta = rng.normal(size=NUM)
    dut = KinematicFilter(NUM, L1, H)
    context = dut.CreateDefaultContext()
    worst = 0.0
    for k in range(300):
        W = rng.normal(size=(3, NUM)) * (1 + 0.01 * k)
        x0 = rng.normal(size=3)
        Wa = np.column_stack([W, x0]).ravel()
        dut.get_input_port_position_regressor().FixValue(context, Wa)
        dut.get_input_port_measured_position().FixValue(context, W @ theta + x0)
        if k == 0:
            dut.ExecuteInitializationEvents(context)
            np.testing.assert_array_equal(
                dut.get_output_port_filtered_regressor().Eval(context), 0.0
            )
        else:
            _step(dut, context)
        Rf = dut.get_output_port_filtered_regressor().Eval(context).reshape(3, NUM)
        xdot_f = dut.get_output_port_filtered_velocity().Eval(context)
        worst = max(worst, np.abs(Rf @ theta - xdot_f).max())
    assert worst < 1e-11


def test_filter_at_rest_gives_exactly_zero_regressor():
    """A held sample must give R_f = 0 exactly, not rounding noise (the
    normalized law would follow noise at full speed)."""
    rng = np.random.default_rng(9)
    nw = 3 * (NUM + 1)
    dut = KinematicFilter(NUM, L1, H)
    context = _filter_with_inputs(dut, rng.normal(size=nw), rng.normal(size=3))
    dut.ExecuteInitializationEvents(context)
    for _ in range(50):
        _step(dut, context)
        np.testing.assert_array_equal(
            dut.get_output_port_filtered_regressor().Eval(context), 0.0
        )
        np.testing.assert_array_equal(
            dut.get_output_port_filtered_velocity().Eval(context), 0.0
        )


def test_filter_zero_initial_position_breaks_consistency():
    W = np.ones((3, NUM)) * 0.1
    x0 = np.zeros(3)
    theta = np.arange(1.0, NUM + 1)
    dut = KinematicFilter(NUM, L1, H, zero_initial_position=True)
    context = _filter_with_inputs(dut, np.column_stack([W, x0]).ravel(), W @ theta)
    dut.ExecuteInitializationEvents(context)
    # x_f(0) = 0 => xdot_f(0) = x(0)/l1 while R_f(0) = 0.
    np.testing.assert_allclose(
        dut.get_output_port_filtered_velocity().Eval(context), W @ theta / L1
    )


def test_filter_outputs_depend_on_state_only():
    dut = KinematicFilter(NUM, L1, H)
    assert not dut.HasAnyDirectFeedthrough()


def test_filter_rejects_non_finite_sample_and_holds():
    rng = np.random.default_rng(3)
    nw = 3 * (NUM + 1)
    dut = KinematicFilter(NUM, L1, H)
    context = _filter_with_inputs(dut, rng.normal(size=nw), rng.normal(size=3))
    dut.ExecuteInitializationEvents(context)
    _step(dut, context)
    before = context.get_discrete_state().get_vector(3).CopyToVector()
    dut.get_input_port_measured_position().FixValue(context, [np.nan, 0, 0])
    _step(dut, context)
    np.testing.assert_array_equal(
        context.get_discrete_state().get_vector(3).value(), before
    )
    assert dut.get_output_port_rejected_count().Eval(context)[0] == 1
    dut.get_input_port_measured_position().FixValue(context, [0, np.inf, 0])
    _step(dut, context)
    assert dut.get_output_port_rejected_count().Eval(context)[0] == 2
    assert np.all(np.isfinite(dut.get_output_port_filtered_velocity().Eval(context)))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(num_parameters=0, time_constant=L1), "num_parameters"),
        (dict(num_parameters=2.5, time_constant=L1), "2.5"),
        (dict(num_parameters=NUM, time_constant=0.0), "time_constant.*0.0"),
        (dict(num_parameters=NUM, time_constant=-1.0), "-1.0"),
        (dict(num_parameters=NUM, time_constant=L1, time_step=0.0), "time_step"),
        (dict(num_parameters=NUM, time_constant=np.nan), "nan"),
    ],
)
def test_filter_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        KinematicFilter(**kwargs)


# ----------------------------------------------------------------- estimators
def _estimator_context(dut, theta, D, T, Rf, y):
    context = dut.CreateDefaultContext()
    ds = context.get_mutable_discrete_state()
    ds.get_mutable_vector(0).SetFromVector(theta)
    ds.get_mutable_vector(4).SetFromVector(np.concatenate([D.ravel(), T]))
    dut.get_input_port_filtered_regressor().FixValue(context, Rf.ravel())
    dut.get_input_port_filtered_velocity().FixValue(context, y)
    return context


def _random_problem(rng):
    theta_true = rng.normal(size=NUM) * 0.2
    B = rng.normal(size=(NUM, NUM)) * 0.02
    D = B @ B.T
    T = D @ theta_true
    Rf = rng.normal(size=(3, NUM))
    y = Rf @ theta_true
    theta = rng.normal(size=NUM) * 0.2
    return theta_true, theta, D, T, Rf, y


@pytest.mark.parametrize("discretization", ["implicit", "explicit"])
def test_ft_estimator_update_matches_hand_computation(discretization):
    rng = np.random.default_rng(4)
    gain, forgetting = 0.025, 0.015
    dut = FiniteTimeKinematicEstimator(
        NUM, gain, forgetting, np.zeros(NUM), H, discretization
    )
    decay = math.exp(-forgetting * H)
    weight = (1 - decay) / forgetting
    for _ in range(30):
        theta_true, theta, D, T, Rf, y = _random_problem(rng)
        context = _estimator_context(dut, theta, D, T, Rf, y)
        values = dut.EvalUniquePeriodicDiscreteUpdate(context)
        D2 = decay * D + weight * Rf.T @ Rf
        T2 = decay * T + weight * Rf.T @ y
        if discretization == "implicit":
            theta2 = laws.kinematic_step_implicit(theta, D2, T2, gain, H)
        else:
            P = T2 - D2 @ theta
            theta2 = theta + H * gain * P / np.linalg.norm(P)
        np.testing.assert_allclose(values.get_vector(0).value(), theta2, atol=1e-12)
        info = values.get_vector(4).value()
        np.testing.assert_allclose(info[: NUM * NUM].reshape(NUM, NUM), D2, atol=1e-15)
        np.testing.assert_allclose(info[NUM * NUM :], T2, atol=1e-15)
        np.testing.assert_allclose(
            values.get_vector(1).value()[0], np.linalg.eigvalsh(D2)[0], atol=1e-14
        )
        np.testing.assert_allclose(
            values.get_vector(2).value()[0],
            np.linalg.norm(T2 - D2 @ theta2),
            atol=1e-14,
        )
        # The converging sign: ||theta_tilde|| does not grow.
        assert np.linalg.norm(theta2 - theta_true) <= np.linalg.norm(theta - theta_true)


def test_gradient_estimator_update_matches_hand_computation():
    rng = np.random.default_rng(5)
    gain = 300.0
    dut = GradientKinematicEstimator(NUM, gain, 0.015, np.zeros(NUM), H)
    for _ in range(30):
        _, theta, D, T, Rf, y = _random_problem(rng)
        context = _estimator_context(dut, theta, D, T, Rf, y)
        values = dut.EvalUniquePeriodicDiscreteUpdate(context)
        c = gain * H
        expected = np.linalg.solve(np.eye(NUM) + c * Rf.T @ Rf, theta + c * Rf.T @ y)
        np.testing.assert_allclose(values.get_vector(0).value(), expected, atol=1e-12)


@pytest.mark.parametrize(
    "cls", [FiniteTimeKinematicEstimator, GradientKinematicEstimator]
)
def test_estimators_share_ports_and_have_no_feedthrough(cls):
    dut = cls(NUM, 1.0, 0.015, np.zeros(NUM))
    inputs = [dut.get_input_port(i).get_name() for i in range(dut.num_input_ports())]
    outputs = [dut.get_output_port(i).get_name() for i in range(dut.num_output_ports())]
    assert inputs == ["filtered_regressor", "filtered_velocity"]
    assert outputs == [
        "estimated_parameters",
        "excitation",
        "residual_norm",
        "rejected_count",
        "information",
    ]
    assert not dut.HasAnyDirectFeedthrough()
    context = dut.CreateDefaultContext()
    np.testing.assert_array_equal(
        dut.get_output_port_estimated_parameters().Eval(context), np.zeros(NUM)
    )


@pytest.mark.parametrize(
    "cls", [FiniteTimeKinematicEstimator, GradientKinematicEstimator]
)
def test_estimator_holds_on_non_finite_input(cls):
    rng = np.random.default_rng(6)
    _, theta, D, T, Rf, y = _random_problem(rng)
    dut = cls(NUM, 0.025, 0.015, np.zeros(NUM))
    context = _estimator_context(dut, theta, D, T, Rf, np.array([np.nan, 0, 0]))
    values = dut.EvalUniquePeriodicDiscreteUpdate(context)
    np.testing.assert_array_equal(values.get_vector(0).value(), theta)
    np.testing.assert_array_equal(
        values.get_vector(4).value(), np.concatenate([D.ravel(), T])
    )
    assert values.get_vector(3).value()[0] == 1


@pytest.mark.parametrize(
    "args, kwargs, match",
    [
        ((NUM, 0.0, 0.015, np.zeros(NUM)), {}, "gain.*0.0"),
        ((NUM, -2.0, 0.015, np.zeros(NUM)), {}, "-2.0"),
        ((NUM, 1.0, 0.0, np.zeros(NUM)), {}, "forgetting.*0.0"),
        ((NUM, 1.0, 0.015, np.zeros(NUM)), dict(time_step=-1e-3), "time_step.*-0.001"),
        ((NUM, 1.0, 0.015, np.zeros(4)), {}, r"\(6,\).*\(4,\)"),
        ((NUM, 1.0, 0.015, [0, 0, 0, 0, 0, np.nan]), {}, "non-finite"),
        ((0, 1.0, 0.015, np.zeros(0)), {}, "num_parameters"),
    ],
)
@pytest.mark.parametrize(
    "cls", [FiniteTimeKinematicEstimator, GradientKinematicEstimator]
)
def test_estimator_bad_arguments(cls, args, kwargs, match):
    with pytest.raises(ValueError, match=match):
        cls(*args, **kwargs)


def test_ft_estimator_bad_discretization():
    with pytest.raises(ValueError, match="'midpoint'"):
        FiniteTimeKinematicEstimator(NUM, 1.0, 0.015, np.zeros(NUM), H, "midpoint")


# ------------------------------------------------------------------ reference
def test_interval_excitation_source_formula_and_holds():
    dut = IntervalExcitationSource(**PAPER_INTERVAL_EXCITATION)
    context = dut.CreateDefaultContext()
    a = np.array(PAPER_INTERVAL_EXCITATION["amplitude"])
    b = np.array(PAPER_INTERVAL_EXCITATION["phase"]) * np.pi
    c = np.array(PAPER_INTERVAL_EXCITATION["offset"])
    for t, s, moving in [
        (0.0, 0.0, 1),
        (5.0, 5.0, 1),
        (12.0, 12.0, 0),
        (15.0, 12.0, 0),
        (20.0, 14.0, 1),
        (24.0, 18.0, 0),
        (35.0, 18.0, 0),
    ]:
        context.SetTime(t)
        q = dut.get_output_port_desired_position().Eval(context)
        qd = dut.get_output_port_desired_velocity().Eval(context)
        qdd = dut.get_output_port_desired_acceleration().Eval(context)
        np.testing.assert_allclose(q, a * np.cos(0.3 * s + b) + c, atol=1e-15)
        np.testing.assert_allclose(
            qd, -moving * 0.3 * a * np.sin(0.3 * s + b), atol=1e-15
        )
        np.testing.assert_allclose(
            qdd, -moving * 0.09 * a * np.cos(0.3 * s + b), atol=1e-15
        )
        np.testing.assert_allclose(
            dut.get_output_port_desired_state().Eval(context), np.concatenate([q, qd])
        )
    assert not dut.HasAnyDirectFeedthrough()


def test_interval_excitation_spline_matches_source():
    source = IntervalExcitationSource(**PAPER_INTERVAL_EXCITATION)
    dut = interval_excitation_trajectory(source, 30.0, 0.01)
    d1 = dut.derivative(1)
    for t in np.random.default_rng(7).uniform(0, 30, 500).tolist() + [12.0, 18.0, 24.0]:
        q, qd, _ = source.evaluate(t)
        np.testing.assert_allclose(dut.value(t).ravel(), q, atol=1e-12)
        np.testing.assert_allclose(d1.value(t).ravel(), qd, atol=1e-9)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(amplitude=[1, 2], phase=[0], offset=[0, 0]), "equal lengths"),
        (dict(amplitude=[1], phase=[0], offset=[0], frequency=0.0), "frequency.*0.0"),
        (
            dict(amplitude=[1], phase=[0], offset=[0], moving_intervals=[(5, 2)]),
            r"5\.0",
        ),
        (dict(amplitude=[np.nan], phase=[0], offset=[0]), "amplitude"),
    ],
)
def test_interval_excitation_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        IntervalExcitationSource(**kwargs)


# --------------------------------------------------------------------- sensor
@pytest.fixture(scope="module")
def plant():
    return models.make_baxter_plant()


def test_sensor_matches_dh_model(plant):
    dut = EndEffectorPositionSensor(plant, models.DH_FRAME_0, models.END_EFFECTOR)
    context = dut.CreateDefaultContext()
    rng = np.random.default_rng(8)
    for _ in range(30):
        q = rng.uniform(-1.5, 1.5, 7)
        dut.get_input_port_state().FixValue(context, np.concatenate([q, np.zeros(7)]))
        np.testing.assert_allclose(
            dut.get_output_port_position().Eval(context),
            BAXTER_DH.position(q),
            atol=1e-9,
        )


def test_sensor_bad_frame(plant):
    with pytest.raises(ValueError, match="'nope'"):
        EndEffectorPositionSensor(plant, "nope", models.END_EFFECTOR)


def _noise_samples(sigma, period, seed, duration=2.0):
    builder = DiagramBuilder()
    clean = builder.AddSystem(ConstantVectorSource(np.array([1.0, 2.0, 3.0])))
    noisy, disturbance = add_position_noise(
        builder, clean.get_output_port(), sigma, period
    )
    log_noisy = LogVectorOutput(noisy, builder, period)
    log_d = LogVectorOutput(disturbance, builder, period)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    diagram.SetRandomContext(simulator.get_mutable_context(), RandomGenerator(seed))
    simulator.AdvanceTo(duration)
    context = simulator.get_context()
    return log_noisy.FindLog(context).data(), log_d.FindLog(context).data()


def test_noise_statistics_and_seed():
    noisy, d = _noise_samples(0.01, 1e-3, seed=3)
    np.testing.assert_allclose(
        noisy - d, np.tile([[1.0], [2.0], [3.0]], d.shape[1]), atol=1e-15
    )
    std = d.std()
    expected = 0.01 * math.sqrt(NOISE_POWER_1DBW_VARIANCE)
    assert abs(std - expected) < 0.05 * expected
    assert abs(d.mean()) < 5 * expected / math.sqrt(d.size)
    # Same seed, same noise; another seed, other noise.
    np.testing.assert_array_equal(_noise_samples(0.01, 1e-3, seed=3)[1], d)
    assert not np.allclose(_noise_samples(0.01, 1e-3, seed=4)[1], d)


def test_noise_bad_arguments():
    builder = DiagramBuilder()
    clean = builder.AddSystem(ConstantVectorSource(np.zeros(3)))
    with pytest.raises(ValueError, match="sigma.*-0.1"):
        add_position_noise(builder, clean.get_output_port(), -0.1, 1e-3)
    with pytest.raises(ValueError, match="sample_period.*0"):
        add_position_noise(builder, clean.get_output_port(), 0.1, 0.0)
