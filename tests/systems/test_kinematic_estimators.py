"""PositionKinematicEstimator and KinematicRLSEstimator, without simulating them
(fixed inputs against hand computations), plus noise-free convergence in the
kinematic experiment's diagram."""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from drakeft import laws
from drakeft.kinematics import BAXTER_DH
from drakeft.systems.kinematic import (
    FiniteTimeKinematicEstimator,
    KinematicRLSEstimator,
    PositionKinematicEstimator,
)

H = 1e-3
NUM = 6
OUTPUTS = [
    "estimated_parameters",
    "excitation",
    "residual_norm",
    "rejected_count",
    "information",
]


def _fix(dut, context, S, x):
    """Fixes the two inputs; for the position form S is W (3 x h) and x0 is
    chosen random so that the block must subtract it."""
    dut.get_input_port_regressor().FixValue(context, S)
    dut.get_input_port_measurement().FixValue(context, x)


def _position_sample(rng, theta_true, noise=0.0):
    W = rng.normal(size=(3, NUM))
    x0 = rng.normal(size=3)
    x = W @ theta_true + x0 + noise * rng.normal(size=3)
    return np.column_stack([W, x0]).ravel(), x, W, x - x0


def _step(dut, context):
    context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(context))
    return context


@pytest.mark.parametrize("discretization", ["implicit", "explicit"])
def test_position_estimator_matches_hand_computation(discretization):
    """Several steps of eq. (10) on W, x - x0 and the law (12)."""
    rng = np.random.default_rng(1)
    gain, forgetting = 0.025, 0.015
    theta_true = rng.normal(size=NUM) * 0.2
    theta0 = rng.normal(size=NUM) * 0.2
    dut = PositionKinematicEstimator(
        NUM, gain, forgetting, theta0, H, discretization=discretization
    )
    context = dut.CreateDefaultContext()
    decay = math.exp(-forgetting * H)
    weight = (1 - decay) / forgetting
    D, T, theta = np.zeros((NUM, NUM)), np.zeros(NUM), theta0.copy()
    for _ in range(20):
        Wa, x, W, y = _position_sample(rng, theta_true, noise=0.01)
        _fix(dut, context, Wa, x)
        _step(dut, context)
        D = decay * D + weight * W.T @ W
        T = decay * T + weight * W.T @ y
        if discretization == "implicit":
            theta = laws.kinematic_step_implicit(theta, D, T, gain, H)
        else:
            theta = laws.kinematic_step_explicit(theta, D, T, gain, H)
        np.testing.assert_allclose(
            dut.get_output_port_estimated_parameters().Eval(context),
            theta,
            rtol=0,
            atol=1e-13,
        )
        info = dut.get_output_port_information().Eval(context)
        np.testing.assert_allclose(info[: NUM * NUM], D.ravel(), rtol=0, atol=1e-15)
        np.testing.assert_allclose(info[NUM * NUM :], T, rtol=0, atol=1e-14)
        np.testing.assert_allclose(
            dut.get_output_port_residual_norm().Eval(context)[0],
            np.linalg.norm(T - D @ theta),
            rtol=1e-9,
            atol=1e-15,
        )
        np.testing.assert_allclose(
            dut.get_output_port_excitation().Eval(context)[0],
            np.linalg.eigvalsh(D)[0],
            rtol=0,
            atol=1e-14,
        )


def _open_loop(dut, rng, theta_true, steps, noise=0.0):
    context = dut.CreateDefaultContext()
    errors = []
    for _ in range(steps):
        Wa, x, _, _ = _position_sample(rng, theta_true, noise)
        _fix(dut, context, Wa, x)
        _step(dut, context)
        theta = dut.get_output_port_estimated_parameters().Eval(context)
        errors.append(np.linalg.norm(theta - theta_true))
    return np.array(errors), context


def test_position_estimator_converges_in_finite_time_and_sign_matters():
    rng = np.random.default_rng(2)
    theta_true = np.array([0.069, 0.069, 0.01, 0.36442, 0.37429, 0.229525])
    theta0 = np.array([0.05, 0.05, 0.05, 0.2, 0.19, 0.1])
    dut = PositionKinematicEstimator(NUM, 0.5, 0.015, theta0, H)
    errors, _ = _open_loop(dut, rng, theta_true, 1500)
    # Implicit law with exact data: ||theta_tilde|| never grows; it moves h Gamma
    # per step until z = 0 is reachable, then lands on the solution.
    assert np.all(np.diff(errors) <= 1e-15)
    # The first step has norm h Gamma (a moving step), so the error drops by less.
    start = np.linalg.norm(theta0 - theta_true)
    assert start - H * 0.5 - 1e-15 <= errors[0] < start
    # 0.28 m at 0.5 m/s: at least 0.56 s; landed well before 1.5 s.
    assert np.all(errors[:550] > 1e-3)
    assert errors[-1] < 1e-12
    flipped = PositionKinematicEstimator(NUM, 0.5, 0.015, theta0, H)
    flipped._sign = -1.0
    errors, _ = _open_loop(flipped, np.random.default_rng(2), theta_true, 200)
    assert errors[-1] > errors[0] + 0.05


def _covariance_rls(theta0, p0, forgetting, samples):
    """Textbook covariance-form RLS with exponential forgetting (no bounding)."""
    rho = math.exp(-forgetting * H)
    w = (1 - rho) / forgetting
    P = p0 * np.eye(theta0.size)
    theta = theta0.copy()
    out = []
    for S, y in samples:
        Pm = P / rho
        G = Pm @ S.T @ np.linalg.inv(S @ Pm @ S.T + np.eye(S.shape[0]) / w)
        theta = theta + G @ (y - S @ theta)
        P = Pm - G @ S @ Pm
        out.append(theta.copy())
    return out


@pytest.mark.parametrize("form", ["position", "filtered"])
def test_rls_matches_covariance_form(form):
    rng = np.random.default_rng(3)
    forgetting, p0 = 2.0, 10.0
    theta_true = rng.normal(size=NUM)
    theta0 = np.zeros(NUM)
    samples, inputs = [], []
    for _ in range(40):
        Wa, x, W, y = _position_sample(rng, theta_true, noise=0.1)
        samples.append((W, y))
        inputs.append((Wa, x) if form == "position" else (W.ravel(), y))
    expected = _covariance_rls(theta0, p0, forgetting, samples)
    # Bound far away: plain exponential forgetting from the first step.
    dut = KinematicRLSEstimator(
        NUM, forgetting, theta0, H, p0, covariance_bound=1e9 * p0, form=form
    )
    context = dut.CreateDefaultContext()
    for (S, x), theta in zip(inputs, expected, strict=True):
        _fix(dut, context, S, x)
        _step(dut, context)
        np.testing.assert_allclose(
            dut.get_output_port_estimated_parameters().Eval(context),
            theta,
            rtol=1e-10,
            atol=1e-12,
        )
    # A broken forgetting (none) gives another estimate: the test can fail.
    no_forgetting = _covariance_rls(theta0, p0, 1e-12, samples)
    assert np.abs(no_forgetting[-1] - expected[-1]).max() > 1e-3


def test_rls_covariance_bound_holds_while_the_arm_rests():
    """With S = 0 (no data), forgetting alone would drive D to 0 (P to infinity);
    the bound keeps lambda_min(D + d I) >= 1 / p_max."""
    rng = np.random.default_rng(4)
    p_max = 100.0
    dut = KinematicRLSEstimator(NUM, 5.0, np.zeros(NUM), H, 1e12, p_max)
    theta_true = rng.normal(size=NUM)
    _, context = _open_loop(dut, rng, theta_true, 500)
    assert dut.get_output_port_excitation().Eval(context)[0] > 1 / p_max
    theta = dut.get_output_port_estimated_parameters().Eval(context).copy()
    np.testing.assert_allclose(theta, theta_true, atol=1e-9)
    dut.get_input_port_regressor().FixValue(
        context, np.column_stack([np.zeros((3, NUM)), np.ones(3)]).ravel()
    )
    dut.get_input_port_measurement().FixValue(context, np.ones(3))
    for _ in range(2000):  # 2 s at vartheta = 5: e^-10 without the bound
        _step(dut, context)
    lam = dut.get_output_port_excitation().Eval(context)[0]
    assert lam == pytest.approx(1 / p_max, rel=1e-6)
    np.testing.assert_allclose(
        dut.get_output_port_estimated_parameters().Eval(context), theta, atol=1e-12
    )
    unbounded = KinematicRLSEstimator(NUM, 5.0, np.zeros(NUM), H, 1e12, 1e12)
    _, context = _open_loop(unbounded, np.random.default_rng(4), theta_true, 500)
    lam0 = unbounded.get_output_port_excitation().Eval(context)[0]
    unbounded.get_input_port_regressor().FixValue(
        context, np.column_stack([np.zeros((3, NUM)), np.ones(3)]).ravel()
    )
    for _ in range(2000):
        _step(unbounded, context)
    lam = unbounded.get_output_port_excitation().Eval(context)[0]
    assert lam == pytest.approx(lam0 * math.exp(-5.0 * 2000 * H), rel=1e-6)


@pytest.mark.parametrize(
    "make, inputs",
    [
        (
            lambda: PositionKinematicEstimator(NUM, 0.025, 0.015, np.zeros(NUM)),
            ["position_regressor", "measured_position"],
        ),
        (
            lambda: KinematicRLSEstimator(NUM, 0.015, np.zeros(NUM)),
            ["position_regressor", "measured_position"],
        ),
        (
            lambda: KinematicRLSEstimator(NUM, 0.015, np.zeros(NUM), form="filtered"),
            ["filtered_regressor", "filtered_velocity"],
        ),
    ],
)
def test_ports_and_no_feedthrough(make, inputs):
    dut = make()
    names = [dut.get_input_port(i).get_name() for i in range(dut.num_input_ports())]
    outputs = [dut.get_output_port(i).get_name() for i in range(dut.num_output_ports())]
    assert names == inputs
    assert outputs == OUTPUTS
    assert not dut.HasAnyDirectFeedthrough()
    # Same outputs as the paper's estimator.
    ft = FiniteTimeKinematicEstimator(NUM, 0.025, 0.015, np.zeros(NUM))
    assert outputs == [ft.get_output_port(i).get_name() for i in range(5)]
    with pytest.raises(RuntimeError, match="has no"):
        if dut.form == "position":
            dut.get_input_port_filtered_regressor()
        else:
            dut.get_input_port_position_regressor()


@pytest.mark.parametrize(
    "make",
    [
        lambda: PositionKinematicEstimator(NUM, 0.025, 0.015, np.zeros(NUM)),
        lambda: KinematicRLSEstimator(NUM, 0.015, np.zeros(NUM)),
    ],
)
def test_non_finite_sample_is_held_and_counted(make):
    rng = np.random.default_rng(5)
    dut = make()
    _, context = _open_loop(dut, rng, rng.normal(size=NUM), 5)
    before = context.get_discrete_state().Clone()
    Wa, x, _, _ = _position_sample(rng, np.zeros(NUM))
    x[1] = np.nan
    _fix(dut, context, Wa, x)
    values = dut.EvalUniquePeriodicDiscreteUpdate(context)
    for group in (0, 4):
        np.testing.assert_array_equal(
            values.get_vector(group).value(), before.get_vector(group).value()
        )
    assert values.get_vector(3).value()[0] == 1


def test_bad_arguments():
    with pytest.raises(ValueError, match="form must be one of"):
        KinematicRLSEstimator(NUM, 0.015, np.zeros(NUM), form="velocity")
    with pytest.raises(ValueError, match="covariance_bound must be finite"):
        KinematicRLSEstimator(NUM, 0.015, np.zeros(NUM), H, 10.0, -1.0)
    with pytest.raises(ValueError, match="initial_covariance must be finite"):
        KinematicRLSEstimator(NUM, 0.015, np.zeros(NUM), H, 0.0)
    with pytest.raises(ValueError, match="gain must be finite"):
        PositionKinematicEstimator(NUM, 0.0, 0.015, np.zeros(NUM))
    with pytest.raises(ValueError, match="'midpoint'"):
        PositionKinematicEstimator(NUM, 1.0, 0.015, np.zeros(NUM), H, "midpoint")


# ------------------------------------------------ in the experiment's diagram
def _script():
    path = Path(__file__).parents[2] / "benchmarks" / "kinematic_position_noise.py"
    spec = importlib.util.spec_from_file_location("kinematic_position_noise", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_script_diagram_is_the_experiment_diagram():
    """The script's rebuilt wiring with the paper's FT estimator reproduces
    run_kinematic_experiment bitwise (noisy, 1 s), so the position-form figures
    are measured on the experiment's own diagram."""
    from drakeft.experiments.kinematic import (
        KinematicExperimentConfig,
        run_kinematic_experiment,
    )

    config = KinematicExperimentConfig(duration=1.0, noise_sigma=0.01, noise_seed=3)
    reference = run_kinematic_experiment(config)
    dut = _script().run(config, "ft")
    np.testing.assert_array_equal(dut["theta_hat"], reference["logs"]["theta_hat"][-1])


def test_rls_in_the_diagram_converges_noise_free():
    from drakeft.experiments.kinematic import KinematicExperimentConfig

    config = KinematicExperimentConfig(duration=3.0)
    dut = _script().run(config, "rls")
    assert dut["final_max_abs_error"] < 1e-9
    assert dut["batch_ls_max_abs_error"] < 1e-9
    assert dut["rejected_count"] == 0
    assert BAXTER_DH.num_parameters == len(dut["theta_hat"])


def _urdf_arm_run(name, estimator, duration):
    """Drives a kinematic plant of arm ``name`` along a multi-sine inside its
    joint limits (no dynamics needed for kinematic estimation) and estimates its
    identifiable joint-origin combinations from the measured position."""
    from arm_plants import make_arm_plant
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    from drakeft.kinematics import JointFrameChain
    from drakeft.systems.kinematic import KinematicRegressor
    from drakeft.systems.sensors import EndEffectorPositionSensor

    plant, base, end_effector = make_arm_plant(name)
    chain = JointFrameChain(plant, base, end_effector)
    n = plant.num_positions()
    lo = np.maximum(plant.GetPositionLowerLimits(), -np.pi)
    hi = np.minimum(plant.GetPositionUpperLimits(), np.pi)
    rng = np.random.default_rng(0)
    t = np.arange(0.0, duration + 0.02, 0.01)
    freq = rng.uniform(0.2, 0.8, (n, 2))
    phase = rng.uniform(0, 2 * np.pi, (n, 2))
    s = (
        0.5
        * (
            np.sin(freq[:, :1] * 2 * np.pi * t + phase[:, :1])
            + np.sin(freq[:, 1:] * 2 * np.pi * t + phase[:, 1:])
        )
        * 0.5
    )
    q = ((lo + hi) / 2)[:, None] + 0.8 * ((hi - lo) / 2)[:, None] * s
    spline = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        t, np.vstack([q, np.zeros_like(q)])
    )
    builder = DiagramBuilder()
    source = builder.AddSystem(TrajectorySource(spline))
    sensor = builder.AddSystem(EndEffectorPositionSensor(plant, base, end_effector))
    regressor = builder.AddSystem(KinematicRegressor(chain))
    builder.Connect(source.get_output_port(), sensor.get_input_port_state())
    builder.Connect(
        source.get_output_port(), regressor.get_input_port_estimated_state()
    )
    theta0 = chain.theta + rng.uniform(-0.05, 0.05, chain.num_parameters)
    h = chain.num_parameters
    if estimator == "position":
        dut = PositionKinematicEstimator(h, 0.05, 0.015, theta0, H)
    else:
        dut = KinematicRLSEstimator(h, 0.015, theta0, H)
    builder.AddSystem(dut)
    builder.Connect(
        regressor.get_output_port_position_regressor(),
        dut.get_input_port_position_regressor(),
    )
    builder.Connect(
        sensor.get_output_port_position(), dut.get_input_port_measured_position()
    )
    log = LogVectorOutput(dut.get_output_port_estimated_parameters(), builder, 0.1)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(duration)
    theta_hat = log.FindLog(simulator.get_context()).data().T
    return chain, theta0, theta_hat


@pytest.mark.parametrize("name", ["panda", "ur5"])
@pytest.mark.parametrize("estimator", ["position", "rls"])
def test_urdf_arm_combinations_converge_noise_free(name, estimator):
    chain, theta0, theta_hat = _urdf_arm_run(name, estimator, 8.0)
    error = np.abs(theta_hat - chain.theta).max(axis=1)
    print(f"{name} {estimator}: h = {chain.num_parameters}, final {error[-1]:.2e} m")
    assert error[0] > 1e-3 or estimator == "rls"
    assert error[-1] < 1e-9


def test_script_batch_floor_uses_the_estimators_own_samples():
    """The logged samples are exactly what the estimator read: its D and T are
    the weighted sums over them (so batch_ls_final_abs_error is on the same
    data)."""
    from drakeft.experiments.kinematic import KinematicExperimentConfig

    config = KinematicExperimentConfig(duration=1.0, noise_sigma=0.01, noise_seed=2)
    dut = _script().run(config, "position", keep_samples=True)
    Wa, x = dut["samples"]
    assert len(x) == 1000
    decay = math.exp(-config.forgetting * H)
    weight = (1 - decay) / config.forgetting
    D, T = np.zeros((NUM, NUM)), np.zeros(NUM)
    for k in range(len(x)):
        W = Wa[k, :, :NUM]
        D = decay * D + weight * W.T @ W
        T = decay * T + weight * W.T @ (x[k] - Wa[k, :, NUM])
    info = dut["information"]
    np.testing.assert_allclose(info[: NUM * NUM], D.ravel(), rtol=0, atol=1e-14)
    np.testing.assert_allclose(info[NUM * NUM :], T, rtol=0, atol=1e-12)
    # Pairing each regressor with the next measurement does not match.
    T_shifted = np.zeros(NUM)
    for k in range(len(x) - 1):
        W = Wa[k, :, :NUM]
        T_shifted = decay * T_shifted + weight * W.T @ (x[k + 1] - Wa[k, :, NUM])
    assert np.abs(T_shifted - info[NUM * NUM :]).max() > 1e-6
