"""Tests of drakeft.systems.controllers: one discrete update against the plant.

The oracle for the model term is the plant itself: M(q) and g(q) from
CalcMassMatrix / CalcGravityGeneralizedForces, and C(q, v) qdot_r from the
Christoffel symbols of M obtained by differentiating CalcMassMatrix with
AutoDiffXd, independent of the Newton-Euler regressor.
"""

import numpy as np
import pytest
from pydrake.autodiffutils import InitializeAutoDiff

from drakeft import laws
from drakeft.kernels.controllers import leakage_step_kernel
from drakeft.systems.controllers import (
    LEAKAGE_SIGN,
    AdaptiveFiniteTimeController,
    Na2015Controller,
    PidBaseline,
    SlotineLiController,
    robust_term,
)

K1 = np.array([320.0, 185.0, 40.0, 42.0, 5.0, 10.0, 0.38])
K2 = np.array([26.0, 19.0, 3.0, 5.0, 0.4, 0.75, 0.03])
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
    C = gamma @ v
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    g = -plant.CalcGravityGeneralizedForces(context)
    return M @ vdot_r + C @ v_r + g


def one_update(dut, x, xd, qdd_d, estimator):
    context = dut.CreateDefaultContext()
    dut.get_input_port_estimated_state().FixValue(context, x)
    dut.get_input_port_desired_state().FixValue(context, xd)
    dut.get_input_port_desired_acceleration().FixValue(context, qdd_d)
    if dut.get_input_port_estimator().size():
        dut.get_input_port_estimator().FixValue(context, estimator)
    values = dut.EvalUniquePeriodicDiscreteUpdate(context)
    tau = values.get_vector(0).CopyToVector()
    phi = values.get_vector(1).CopyToVector()
    return tau, phi


def random_inputs(rng, e_scale):
    q_d = rng.uniform(-1.0, 1.0, 7)
    v_d = rng.uniform(-1.0, 1.0, 7)
    qdd_d = rng.uniform(-2.0, 2.0, 7)
    q = q_d + e_scale * rng.standard_normal(7)
    v = v_d + e_scale * rng.standard_normal(7)
    return q, v, q_d, v_d, qdd_d


def reference_signals(q, v, q_d, v_d, qdd_d):
    e_q = q - q_d
    v_r = v_d - LAMBDA * e_q
    vdot_r = qdd_d - LAMBDA * (v - v_d)
    return v_r, vdot_r, v - v_r


@pytest.mark.parametrize("robust", ["boundary_layer", "sign", "none"])
def test_ft_torque_with_true_parameters_matches_the_plant(model, robust):
    plant, regressor, base, phi_r = model
    dut = AdaptiveFiniteTimeController(
        regressor,
        base,
        K1=K1,
        K2=K2,
        adaptation_gain=20.0,
        lambda_=LAMBDA,
        time_step=H,
        robust=robust,
        boundary_layer=0.5,
        initial_parameters=phi_r,
    )
    rng = np.random.default_rng(0)
    for _ in range(5):
        # Small errors: ||S_r^T e_s|| <= 1, so the implicit leakage step keeps
        # Phi_hat = Q B_c = Phi_r exactly and tau uses the true parameters.
        q, v, q_d, v_d, qdd_d = random_inputs(rng, 1e-4)
        v_r, vdot_r, e_s = reference_signals(q, v, q_d, v_d, qdd_d)
        S_r = base.reduce(regressor.slotine_li(q, v, v_r, vdot_r))
        assert np.linalg.norm(S_r.T @ e_s) < 1.0
        tau, phi = one_update(
            dut, np.concatenate([q, v]), np.concatenate([q_d, v_d]), qdd_d, phi_r
        )
        np.testing.assert_array_equal(phi, phi_r)
        expected = (
            model_term(plant, q, v, v_r, vdot_r)
            - K1 * e_s
            + robust_term(e_s, K2, robust, 0.5)
        )
        np.testing.assert_allclose(tau, expected, rtol=1e-9, atol=1e-9)
    # the robust terms themselves
    e = np.array([1e-3, -2e-3, 0, 0, 0, 0, 5e-4])
    np.testing.assert_allclose(robust_term(e, K2, "sign"), -K2 * e / np.linalg.norm(e))
    np.testing.assert_allclose(robust_term(e, K2, "boundary_layer", 0.5), -K2 * e / 0.5)
    big = 10 * np.ones(7)
    np.testing.assert_allclose(
        robust_term(big, K2, "boundary_layer", 0.5), robust_term(big, K2, "sign")
    )
    assert not robust_term(np.zeros(7), K2, "sign").any()


def test_ft_law_update_is_the_implicit_leakage_step(model):
    plant, regressor, base, phi_r = model
    rng = np.random.default_rng(1)
    phi0 = phi_r + 0.1 * rng.standard_normal(phi_r.shape)
    qb = phi_r + 0.01 * rng.standard_normal(phi_r.shape)
    for leakage, law in (
        ("implicit", laws.leakage_step_implicit),
        ("explicit", laws.leakage_step_explicit),
    ):
        dut = AdaptiveFiniteTimeController(
            regressor,
            base,
            K1=K1,
            K2=K2,
            adaptation_gain=20.0,
            lambda_=LAMBDA,
            time_step=H,
            leakage=leakage,
            boundary_layer=1.0,
            initial_parameters=phi0,
        )
        q, v, q_d, v_d, qdd_d = random_inputs(rng, 1e-2)
        v_r, vdot_r, e_s = reference_signals(q, v, q_d, v_d, qdd_d)
        S_r = base.reduce(regressor.slotine_li(q, v, v_r, vdot_r))
        tau, phi = one_update(
            dut, np.concatenate([q, v]), np.concatenate([q_d, v_d]), qdd_d, qb
        )
        expected_phi = law(phi0, S_r.T @ e_s, qb, 20.0, H)
        np.testing.assert_allclose(phi, expected_phi, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(
            tau,
            -K1 * e_s
            + S_r @ expected_phi
            + robust_term(e_s, K2, "boundary_layer", 1.0),
            rtol=1e-10,
            atol=1e-10,
        )


def _leakage(phi, S, e_s, qb, c, implicit):
    out = np.empty(phi.shape[0])
    cols = np.arange(S.shape[1], dtype=np.intp)
    leakage_step_kernel(phi, S, cols, e_s, qb, c, implicit, LEAKAGE_SIGN, out)
    return out


def test_leakage_kernels_equal_drakeft_laws():
    rng = np.random.default_rng(2)
    for _ in range(50):
        p = 43
        S = rng.standard_normal((7, p))
        e = rng.standard_normal(7) * 10.0 ** rng.uniform(-6, 0)
        phi = rng.standard_normal(p)
        qb = phi + rng.standard_normal(p) * 10.0 ** rng.uniform(-6, 0)
        c = 1e-2
        np.testing.assert_allclose(
            _leakage(phi, S, e, qb, c, True),
            laws.leakage_step_implicit(phi, S.T @ e, qb, 1.0, c),
            rtol=0,
            atol=1e-13,
        )
        np.testing.assert_allclose(
            _leakage(phi, S, e, qb, c, False),
            laws.leakage_step_explicit(phi, S.T @ e, qb, 1.0, c),
            rtol=0,
            atol=1e-13,
        )


def test_slotine_li_na2015_and_pid_updates(model):
    plant, regressor, base, phi_r = model
    rng = np.random.default_rng(3)
    p = base.num_base
    phi0 = phi_r * 0.5
    q, v, q_d, v_d, qdd_d = random_inputs(rng, 1e-2)
    x, xd = np.concatenate([q, v]), np.concatenate([q_d, v_d])
    v_r, vdot_r, e_s = reference_signals(q, v, q_d, v_d, qdd_d)
    S_r = base.reduce(regressor.slotine_li(q, v, v_r, vdot_r))

    dut = SlotineLiController(
        regressor,
        base,
        K1=K1,
        adaptation_gain=20.0,
        lambda_=LAMBDA,
        time_step=H,
        initial_parameters=phi0,
    )
    tau, phi = one_update(dut, x, xd, qdd_d, np.zeros(p))
    expected = phi0 - H * 20.0 * S_r.T @ e_s
    np.testing.assert_allclose(phi, expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(tau, -K1 * e_s + S_r @ expected, rtol=1e-10, atol=1e-10)

    U = rng.standard_normal((p, p))
    U = U @ U.T
    B = U @ phi_r
    dut = Na2015Controller(
        regressor,
        base,
        K1=K1,
        adaptation_gain=20.0,
        error_gain=3.0,
        lambda_=LAMBDA,
        time_step=H,
        initial_parameters=phi0,
    )
    tau, phi = one_update(dut, x, xd, qdd_d, np.concatenate([U.ravel(), B]))
    c = H * 20.0
    # backward Euler: phi_next = phi0 - c (S^T e_s + kappa (U phi_next - B))
    residual = phi - phi0 + c * (S_r.T @ e_s + 3.0 * (U @ phi - B))
    assert np.abs(residual).max() < 1e-10 * max(1.0, np.abs(phi).max())

    kp, ki, kd = 5 * K1, 7 * K1, K1
    dut = PidBaseline(kp=kp, ki=ki, kd=kd, time_step=H)
    context = dut.CreateDefaultContext()
    dut.get_input_port_estimated_state().FixValue(context, x)
    dut.get_input_port_desired_state().FixValue(context, xd)
    dut.get_input_port_desired_acceleration().FixValue(context, qdd_d)
    integral0 = rng.standard_normal(7)
    context.SetDiscreteState(2, integral0)
    values = dut.EvalUniquePeriodicDiscreteUpdate(context)
    np.testing.assert_allclose(
        values.get_vector(0).CopyToVector(),
        -kp * (q - q_d) - ki * integral0 - kd * (v - v_d),
        rtol=1e-12,
    )
    np.testing.assert_allclose(
        values.get_vector(2).CopyToVector(), integral0 + H * (q - q_d), rtol=1e-12
    )
    assert dut.get_output_port_estimated_parameters().size() == 0


def test_no_direct_feedthrough(model):
    plant, regressor, base, phi_r = model
    duts = [
        AdaptiveFiniteTimeController(
            regressor, base, K1=K1, K2=K2, adaptation_gain=20.0, lambda_=LAMBDA
        ),
        AdaptiveFiniteTimeController(
            regressor, None, K1=K1, K2=K2, adaptation_gain=20.0, lambda_=LAMBDA
        ),
        SlotineLiController(
            regressor, base, K1=K1, adaptation_gain=20.0, lambda_=LAMBDA
        ),
        Na2015Controller(
            regressor, base, K1=K1, adaptation_gain=20.0, error_gain=1.0, lambda_=LAMBDA
        ),
        PidBaseline(kp=K1, ki=K1, kd=K1),
    ]
    for dut in duts:
        assert not dut.HasAnyDirectFeedthrough()
        assert dut.get_output_port_actuation().size() == 7
    assert duts[1].num_parameters == 70


def test_bad_gains_raise(model):
    plant, regressor, base, _ = model
    good = dict(K1=K1, K2=K2, adaptation_gain=20.0, lambda_=LAMBDA)
    for bad, text in (
        (dict(K1=K1[:6]), "K1"),
        (dict(K1=-K1), "-320"),
        (dict(K2=-K2), "K2"),
        (dict(adaptation_gain=0.0), "Gamma_d"),
        (dict(lambda_=-1.0), "lambda"),
        (dict(time_step=0.0), "time_step"),
        (dict(robust="tanh"), "tanh"),
        (dict(leakage="rk4"), "rk4"),
        (dict(robust="boundary_layer", boundary_layer=0.0), "boundary_layer"),
        (dict(initial_parameters=np.zeros(3)), "initial_parameters"),
    ):
        with pytest.raises(ValueError, match=text):
            AdaptiveFiniteTimeController(regressor, base, **{**good, **bad})
    with pytest.raises(ValueError, match="kappa"):
        Na2015Controller(
            regressor, base, K1=K1, adaptation_gain=1.0, error_gain=-1.0, lambda_=1.0
        )
    with pytest.raises(ValueError, match="kd"):
        PidBaseline(kp=K1, ki=K1, kd=np.zeros(7))
    with pytest.raises(ValueError, match="ki"):
        PidBaseline(kp=K1, ki=-K1, kd=K1)
