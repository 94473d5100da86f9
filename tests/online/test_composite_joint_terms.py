"""The composite controller on the estimator model's parameters [Phi_r; theta_f]
(issue 20, item 3): without joint terms the extended law is the inertial one
bitwise; with them its tracking regressor is the model's own regressor at
qdot = qdot_r (oracle: drakeft.dynamics.DynamicRegressor's acceleration form,
whose joint-term columns are a separate implementation), and its torque is
-K1 e_s + [S_r, Y_f] Phi_hat_e, i.e. (27) + (27f)."""

import numpy as np
import pytest

from drakeft.dynamics import BaseParameters, DynamicRegressor, JointModel
from drakeft.online.controllers import CompositeAdaptiveController, Na2015Controller

K1 = np.array([320.0, 185.0, 40.0, 42.0, 5.0, 10.0, 0.38])
H = 5e-4
LAMBDA = 5.0


@pytest.fixture(scope="module")
def friction_model(baxter_model):
    jm = JointModel(viscous=True, coulomb=True, armature=True, coulomb_velocity=0.05)
    model = DynamicRegressor(baxter_model.regressor, jm)
    return model, BaseParameters.from_regressor(model)


def _inputs(rng, n, p):
    x = rng.uniform(-1, 1, 2 * n)
    xd = rng.uniform(-1, 1, 2 * n)
    return x, xd, rng.uniform(-1, 1, n), rng.normal(size=(n, p)), rng.normal(size=n)


def test_no_joint_terms_is_the_inertial_law_bitwise(baxter_model):
    regressor, base = baxter_model.regressor, baxter_model.base
    old = CompositeAdaptiveController(
        regressor, base, K1=K1, lambda_=LAMBDA, time_step=H
    )
    new = CompositeAdaptiveController(
        regressor,
        base,
        K1=K1,
        lambda_=LAMBDA,
        time_step=H,
        model=DynamicRegressor(regressor),
        model_base=base,
    )
    assert new.joint_terms is not None and not new.joint_terms.parameter_names
    n, p = 7, base.num_base
    assert new.num_parameters == p
    rng = np.random.default_rng(3)
    runs = []
    for law in (old, new):
        phi, state, tau = np.zeros(p), law.initial_state(), np.empty(n)
        rng = np.random.default_rng(3)
        out = []
        for _ in range(40):
            law.step(*_inputs(rng, n, p), phi, state, tau)
            out.append(np.r_[phi, state, tau])
        runs.append(np.array(out))
    assert np.array_equal(runs[0], runs[1])


def test_tracking_regressor_is_the_models_and_the_torque_uses_it(
    baxter_model, friction_model
):
    model, model_base = friction_model
    regressor, base = baxter_model.regressor, baxter_model.base
    law = CompositeAdaptiveController(
        regressor,
        base,
        K1=K1,
        lambda_=LAMBDA,
        time_step=H,
        model=model,
        model_base=model_base,
        initial_parameters=baxter_model.phi_r,
    )
    n, p = 7, model_base.num_base
    assert law.num_parameters == p > base.num_base
    names = law.joint_terms.parameter_names
    assert sum(s.startswith("fv(") for s in names) == 7
    assert sum(s.startswith("fc(") for s in names) == 7
    # Phi_hat_e(0): the prior in the inertial entries, theta_hat_f(0) = 0
    phi0 = law.initial_parameters
    np.testing.assert_array_equal(phi0[law.inertial_positions], baxter_model.phi_r)
    assert np.count_nonzero(phi0) == np.count_nonzero(baxter_model.phi_r)
    cols = np.asarray(model_base.column_indices)
    rng = np.random.default_rng(0)
    for _ in range(10):
        q, v, vdot = (rng.uniform(-1, 1, n) for _ in range(3))
        S = law.slotine_li_regressor(q, v, v, vdot)  # at qdot = qdot_r
        Y = model.regressor(q, v, vdot)[:, cols]
        np.testing.assert_allclose(S, Y, rtol=1e-10, atol=1e-10)
    # one step: tau = -K1 e_s + S_e(q, qdot, qdot_r, qddot_r) Phi_hat_e,k+1
    x, xd, qdd_d, S_f, y = _inputs(rng, n, p)
    phi, state, tau = phi0.copy(), law.initial_state(), np.empty(n)
    law.step(x, xd, qdd_d, S_f, y, phi, state, tau)
    _, v_r, vdot_r, e_s = law.errors(x[:n], x[n:], xd[:n], xd[n:], qdd_d)
    S_e = law.slotine_li_regressor(x[:n], x[n:], v_r, vdot_r)
    np.testing.assert_allclose(tau, -K1 * e_s + S_e @ phi, rtol=1e-12, atol=1e-10)
    assert np.any(phi[~np.isin(np.arange(p), law.inertial_positions)] != 0)


def test_model_without_the_inertial_base_columns_raises(baxter_model):
    regressor, base = baxter_model.regressor, baxter_model.base
    jm = JointModel(viscous=True)
    model = DynamicRegressor(regressor, jm)
    with pytest.raises(ValueError, match="model must be a DynamicRegressor"):
        CompositeAdaptiveController(
            regressor, base, K1=K1, lambda_=LAMBDA, model=regressor
        )
    with pytest.raises(ValueError, match="base_parameters reduce"):
        CompositeAdaptiveController(
            regressor, base, K1=K1, lambda_=LAMBDA, model=model, model_base=base
        )


def test_na2015_without_joint_terms_is_the_inertial_law_bitwise(baxter_model):
    regressor, base = baxter_model.regressor, baxter_model.base
    kw = dict(
        K1=K1, lambda_=LAMBDA, time_step=H, adaptation_gain=20.0, error_gain=100.0
    )
    old = Na2015Controller(regressor, base, **kw)
    new = Na2015Controller(
        regressor, base, model=DynamicRegressor(regressor), model_base=base, **kw
    )
    assert new.joint_terms is not None
    n, p = 7, base.num_base
    outs = []
    for law in (old, new):
        rng = np.random.default_rng(5)
        phi, out = np.zeros(p), []
        for _ in range(20):
            x, xd, qdd = (
                rng.uniform(-1, 1, 2 * n),
                rng.uniform(-1, 1, 2 * n),
                rng.uniform(-1, 1, n),
            )
            A = rng.normal(size=(p, p))
            info = np.r_[(A @ A.T).ravel(), rng.normal(size=p)]
            tau, phi = law.step(x[:n], x[n:], xd[:n], xd[n:], qdd, phi, info)
            out.append(np.r_[tau, phi])
        outs.append(np.array(out))
    assert np.array_equal(outs[0], outs[1])


def test_na2015_tracking_regressor_is_the_models(baxter_model, friction_model):
    model, model_base = friction_model
    law = Na2015Controller(
        baxter_model.regressor,
        baxter_model.base,
        K1=K1,
        lambda_=LAMBDA,
        adaptation_gain=20.0,
        error_gain=100.0,
        model=model,
        model_base=model_base,
    )
    p = model_base.num_base
    assert law.num_parameters == p and law.information_size == p * (p + 1)
    cols = np.asarray(model_base.column_indices)
    rng = np.random.default_rng(2)
    q, v, vdot = (rng.uniform(-1, 1, 7) for _ in range(3))
    np.testing.assert_allclose(
        law.slotine_li_regressor(q, v, v, vdot),
        model.regressor(q, v, vdot)[:, cols],
        rtol=1e-10,
        atol=1e-10,
    )
