"""Tests of drakeft.systems.controllers.CompositeAdaptiveController.

One discrete update against a hand computation of Slotine and Li's composite
law (the Slotine-Li regressor itself checked against the plant: M vdot_r +
C(q, v) v_r + g with C from AutoDiffXd derivatives of CalcMassMatrix), the
rejection of a bad sample, no direct feedthrough, bad arguments, and a short
Baxter closed loop (benchmarks/bench_composite_loop.py's diagram) that converges,
and stops converging when the tracking term's sign is flipped.
"""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
from pydrake.autodiffutils import InitializeAutoDiff

from drakeft.experiments.dynamic import load_dynamic_config
from drakeft.systems.controllers import CompositeAdaptiveController
from drakeft.systems.controllers import composite as composite_block

_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_composite_loop.py"
_spec = importlib.util.spec_from_file_location("bench_composite_loop", _PATH)
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)

K1 = np.array([320.0, 185.0, 40.0, 42.0, 5.0, 10.0, 0.38])
H = 5e-4
LAMBDA = 5.0


@pytest.fixture(scope="module")
def model(baxter_model):
    m = baxter_model
    return m.plant, m.regressor, m.base, m.phi_r


def model_term(plant, q, v, v_r, vdot_r):
    """M vdot_r + C(q, v) v_r + g with Christoffel C, from the plant."""
    plant_ad = plant.ToAutoDiffXd()
    context_ad = plant_ad.CreateDefaultContext()
    plant_ad.SetPositions(context_ad, InitializeAutoDiff(q).ravel())
    M_ad = plant_ad.CalcMassMatrix(context_ad)
    M = np.array([[x.value() for x in row] for row in M_ad])
    dM = np.array([[x.derivatives() for x in row] for row in M_ad])  # [i, j, k]
    gamma = 0.5 * (dM + dM.transpose(0, 2, 1) - dM.transpose(2, 0, 1))
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    return M @ vdot_r + (gamma @ v) @ v_r - plant.CalcGravityGeneralizedForces(context)


def fix_inputs(dut, context, x, xd, qdd_d, S, y):
    dut.get_input_port_estimated_state().FixValue(context, x)
    dut.get_input_port_desired_state().FixValue(context, xd)
    dut.get_input_port_desired_acceleration().FixValue(context, qdd_d)
    dut.get_input_port_regressor().FixValue(context, S.ravel())
    dut.get_input_port_torque().FixValue(context, y)


@pytest.mark.parametrize("weight", [1.0, 30.0])
def test_one_update_by_hand(model, weight):
    plant, regressor, base, phi_r = model
    p, n = base.num_base, 7
    lam0, p0, k0 = 0.8, 2.0, 200.0 * p
    dut = CompositeAdaptiveController(
        regressor,
        base,
        K1=K1,
        lambda_=LAMBDA,
        forgetting=lam0,
        initial_gain=p0,
        max_trace=k0,
        prediction_weight=weight,
        time_step=H,
    )
    rng = np.random.default_rng(7)
    for _ in range(3):
        q_d, v_d = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)
        qdd_d = rng.uniform(-2, 2, n)
        q, v = q_d + 0.1 * rng.standard_normal(n), v_d + 0.1 * rng.standard_normal(n)
        S, y = rng.standard_normal((n, p)), rng.standard_normal(n)
        phi0 = phi_r + 0.1 * rng.standard_normal(p)
        A = rng.standard_normal((p, p))
        G = 0.5 * np.eye(p) + 0.01 * A @ A.T  # a general SPD gain, trace < k0
        context = dut.CreateDefaultContext()
        fix_inputs(dut, context, np.r_[q, v], np.r_[q_d, v_d], qdd_d, S, y)
        context.SetDiscreteState(1, phi0)
        x = context.get_discrete_state(2).CopyToVector()
        x[:p] = phi0
        x[p + 2 :] = G.ravel()
        context.SetDiscreteState(2, x)
        values = dut.EvalUniquePeriodicDiscreteUpdate(context)
        tau = values.get_vector(0).CopyToVector()
        phi = values.get_vector(1).CopyToVector()
        extra = values.get_vector(2).CopyToVector()

        # By hand: eq. (25), Slotine-Li's composite law with R = weight I, (27).
        e_q = q - q_d
        v_r, vdot_r = v_d - LAMBDA * e_q, qdd_d - LAMBDA * (v - v_d)
        e_s = v - v_r
        S_r = base.reduce(regressor.slotine_li(q, v, v_r, vdot_r))
        np.testing.assert_allclose(
            S_r @ phi_r, model_term(plant, q, v, v_r, vdot_r), rtol=1e-9, atol=1e-9
        )
        lam_t = lam0 * (1.0 - np.trace(G) / k0)
        info = weight * S.T @ S
        Gn = np.linalg.inv(math.exp(-lam_t * H) * np.linalg.inv(G) + H * info)
        first = np.linalg.solve(
            np.eye(p) + H * Gn @ info, phi0 + H * weight * Gn @ S.T @ y
        )
        expected = first - H * Gn @ (S_r.T @ e_s)
        np.testing.assert_allclose(phi, expected, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(extra[:p], phi, rtol=0, atol=0)
        np.testing.assert_allclose(extra[p + 2 :].reshape(p, p), Gn, rtol=1e-9)
        assert extra[p] == 0.0 and extra[p + 1] == pytest.approx(lam_t, rel=1e-12)
        np.testing.assert_allclose(tau, -K1 * e_s + S_r @ expected, rtol=1e-9)


def test_bad_sample_is_held_and_counted(model):
    _, regressor, base, phi_r = model
    p, n = base.num_base, 7
    dut = CompositeAdaptiveController(
        regressor, base, K1=K1, lambda_=LAMBDA, time_step=H, initial_parameters=phi_r
    )
    context = dut.CreateDefaultContext()
    q, v = np.full(n, 0.2), np.full(n, 0.3)
    S = np.ones((n, p))
    S[2, 5] = np.nan
    fix_inputs(dut, context, np.r_[q, v], np.zeros(2 * n), np.zeros(n), S, np.ones(n))
    values = dut.EvalUniquePeriodicDiscreteUpdate(context)
    phi = values.get_vector(1).CopyToVector()
    extra = values.get_vector(2).CopyToVector()
    np.testing.assert_array_equal(phi, phi_r)
    np.testing.assert_array_equal(extra[p + 2 :], dut.law.initial_state()[p + 2 :])
    assert extra[p] == 1.0
    e_s = v + LAMBDA * q
    S_r = base.reduce(regressor.slotine_li(q, v, v - e_s, -LAMBDA * v))
    tau = values.get_vector(0).CopyToVector()
    np.testing.assert_allclose(tau, -K1 * e_s + S_r @ phi_r, rtol=1e-12)
    context.SetDiscreteState(2, extra)
    port = dut.get_output_port_rejected_count()
    assert port.Eval(context)[0] == 1.0


def test_ports_and_no_direct_feedthrough(model):
    _, regressor, base, _ = model
    dut = CompositeAdaptiveController(regressor, base, K1=K1, lambda_=LAMBDA)
    p = base.num_base
    sizes = {
        "estimated_state": 14,
        "desired_state": 14,
        "desired_acceleration": 7,
        "estimator": p,
        "regressor": 7 * p,
        "torque": 7,
    }
    for name, size in sizes.items():
        port = getattr(dut, f"get_input_port_{name}")()
        assert port.get_name() == name and port.size() == size
    for name, size in (("actuation", 7), ("estimated_parameters", p)):
        port = getattr(dut, f"get_output_port_{name}")()
        assert port.get_name() == name and port.size() == size
    assert dut.get_output_port_rejected_count().size() == 1
    assert not dut.HasAnyDirectFeedthrough()
    for i in range(dut.num_input_ports()):
        for j in range(dut.num_output_ports()):
            assert not dut.HasDirectFeedthrough(i, j)


@pytest.mark.parametrize(
    "kwargs, word",
    [
        (dict(forgetting=-1.0), "forgetting"),
        (dict(initial_gain=0.0), "initial_gain"),
        (dict(max_trace=1.0), "max_trace"),
        (dict(prediction_weight=0.0), "prediction_weight"),
        (dict(K1=[1.0, 2.0]), "K1"),
        (dict(lambda_=-5.0), "lambda"),
        (dict(time_step=0.0), "time_step"),
        (dict(initial_parameters=np.zeros(3)), "initial"),
    ],
)
def test_bad_arguments_raise(model, kwargs, word):
    _, regressor, base, _ = model
    args = dict(K1=K1, lambda_=LAMBDA, time_step=H)
    args.update(kwargs)
    with pytest.raises(ValueError, match=word):
        CompositeAdaptiveController(regressor, base, **args)


@pytest.fixture
def flipped_tracking_sign():
    composite_block.TRACKING_TERM_SIGN = -1.0
    yield
    composite_block.TRACKING_TERM_SIGN = 1.0


DURATION = 5.0


def loop_figures(m) -> dict:
    t, rel = m["t"], m["rel_error"]
    return dict(
        max_error_after_1s=float(m["tracking_error"][t >= 1.0].max()),
        rel_error_at_2s=float(rel[np.searchsorted(t, 2.0)]),
        rmse=m["tracking_rmse_overall"],  # over t >= 2.5 s
        final_rel_error=m["final_rel_error"],
    )


def test_closed_loop_converges():
    config = load_dynamic_config(duration=DURATION)
    m = bench.run_composite(config, regressor="filtered")
    assert m["rejected"] == 0
    assert m["saturation_clips"] == 0
    f = loop_figures(m)
    # measured (5 s, filtered regressor, the benchmark's gains): 7.3e-4 rad,
    # 5.9e-4, 9.7e-6 rad, 1.2e-6; with the tracking term's sign flipped:
    # 7.7e-3 rad, 3.5e-2, 2.0e-5 rad, 1.4e-6 (the prediction-error term still
    # identifies the parameters in the end, the transient shows the sign).
    assert f["max_error_after_1s"] < 2.5e-3, f
    assert f["rel_error_at_2s"] < 5e-3, f
    assert f["rmse"] < 2e-5, f
    assert f["final_rel_error"] < 1e-5, f


def test_closed_loop_with_flipped_tracking_sign_fails(flipped_tracking_sign):
    config = load_dynamic_config(duration=DURATION)
    f = loop_figures(bench.run_composite(config, regressor="filtered"))
    assert f["max_error_after_1s"] >= 2.5e-3, f
    assert f["rel_error_at_2s"] >= 5e-3, f
