"""The natural adaptive law as a whole-arm controller block (issue 23 item 2):
drakeft.systems.controllers.natural.NaturalAdaptiveController.

Oracles: the step in closed form with numpy's eigendecomposition (P^1/2 and
expm) and the regressor's own slotine_li (checked against MultibodyPlant in
tests/dynamics). The closed loop and its Lyapunov function:
tests/experiments/test_natural_controller_experiment.py.
"""

from __future__ import annotations

import numpy as np
import pytest

from drakeft import robots
from drakeft.online import natural as nt
from drakeft.systems.controllers.natural import NaturalAdaptiveController


@pytest.fixture(scope="module")
def panda():
    return robots.load_robot("panda")


def _sym_fn(A, fn):
    w, V = np.linalg.eigh(A)
    return (V * fn(w)) @ V.T


def _closed_form_step(P, B, c):
    R = _sym_fn(P, np.sqrt)
    return R @ _sym_fn(R @ B @ R, lambda w: np.exp(-c * w)) @ R


def _block(model, phi0, gamma=0.01, h=1e-3, step="exponential", base=None):
    n = model.num_joints
    return NaturalAdaptiveController(
        model.regressor,
        base,
        K1=np.linspace(5.0, 1.0, n),
        lambda_=5.0,
        adaptation_gain=gamma,
        time_step=h,
        initial_parameters=phi0,
        step=step,
    )


def _context(ctl, x, xd, a):
    context = ctl.CreateDefaultContext()
    ctl.get_input_port_estimated_state().FixValue(context, x)
    ctl.get_input_port_desired_state().FixValue(context, xd)
    ctl.get_input_port_desired_acceleration().FixValue(context, a)
    ctl.get_input_port_estimator().FixValue(context, np.zeros(ctl.num_parameters))
    return context


def _advance(ctl, cc):
    cc.SetDiscreteState(ctl.EvalUniquePeriodicDiscreteUpdate(cc))


def test_one_update_is_the_closed_form_step_and_the_slotine_li_torque(panda):
    n = panda.num_joints
    rng = np.random.default_rng(3)
    phi0 = nt.sphere_guess(n, 2.0, 0.1)
    q, v = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)
    q_d, v_d, a_d = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)
    h, gamma = 1e-3, 0.01
    ctl = _block(panda, phi0, gamma, h)
    cc = _context(ctl, np.r_[q, v], np.r_[q_d, v_d], a_d)
    _advance(ctl, cc)
    # oracle
    lam = 5.0
    v_r = v_d - lam * (q - q_d)
    a_r = a_d - lam * (v - v_d)
    s = v - v_r
    S = panda.regressor.slotine_li(q, v, v_r, a_r)
    P0 = nt.pseudo_inertia(phi0.reshape(n, 10))
    B = nt.regressor_dual((S.T @ s).reshape(n, 10))
    P1 = np.array([_closed_form_step(P0[i], B[i], h / gamma) for i in range(n)])
    np.testing.assert_allclose(ctl.pseudo_inertias(cc), P1, rtol=1e-10, atol=1e-13)
    phi1 = nt.phi_from_pseudo_inertia(P1).reshape(-1)
    tau = ctl.get_output_port_actuation().Eval(cc)
    np.testing.assert_allclose(
        tau, S @ phi1 - np.linspace(5.0, 1.0, n) * s, rtol=1e-9, atol=1e-9
    )
    np.testing.assert_allclose(
        ctl.get_output_port_estimated_parameters().Eval(cc), phi1, rtol=1e-12
    )
    w = ctl.get_output_port_natural_status().Eval(cc)
    assert w[0] == pytest.approx(h * s @ (np.linspace(5.0, 1.0, n) * s))


@pytest.mark.parametrize("step", ["exponential", "mirror"])
def test_every_step_is_physically_consistent_even_for_huge_steps(panda, step):
    """One update with h/gamma = 1e3 (s per unit) from 20 random states: the
    Euclidean step of the same size, Phi - (h/gamma) S_r^T s, leaves the
    physical set; the natural step never does (every step of a closed loop:
    tests/experiments/test_natural_controller_experiment.py)."""
    n = panda.num_joints
    rng = np.random.default_rng(5)
    phi0 = nt.sphere_guess(n, 1.0, 0.1)
    euclidean_left = 0
    for _ in range(20):
        ctl = _block(panda, phi0, 1e-6, 1e-3, step)
        x, xd = rng.uniform(-1, 1, 2 * n), rng.uniform(-1, 1, 2 * n)
        cc = _context(ctl, x, xd, np.zeros(n))
        _advance(ctl, cc)
        phi = ctl.get_output_port_standard_parameters().Eval(cc)
        assert nt.is_physically_consistent(phi.reshape(n, 10)).all()
        np.linalg.cholesky(ctl.pseudo_inertias(cc))  # raises if not PD
        assert ctl.run_metrics(cc)["physically_consistent_every_step"] is True
        v_r, a_r, s = nt.sliding_error(x[:n], x[n:], xd[:n], xd[n:], np.zeros(n), 5.0)
        S = panda.regressor.slotine_li(x[:n], x[n:], v_r, a_r)
        euclid = nt.euclidean_step(phi0, S.T @ s, 1e3)
        euclidean_left += not nt.is_physically_consistent(euclid.reshape(n, 10)).all()
    assert euclidean_left == 20


def test_bad_arguments_are_one_line_value_errors(panda):
    n = panda.num_joints
    good = nt.sphere_guess(n, 1.0, 0.1)
    for gamma in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="adaptation_gain") as err:
            _block(panda, good, gamma)
        assert len(str(err.value).splitlines()) == 1
    bad = good.copy()
    bad[10 * 2 + 9] = 10.0  # link 2: Izz far above Ixx + Iyy
    with pytest.raises(ValueError, match="link 2 are not physically consistent"):
        _block(panda, bad)
    with pytest.raises(ValueError, match="step"):
        _block(panda, good, step="euler")
    with pytest.raises(ValueError, match="initial_mass"):
        nt.sphere_guess(n, 0.0, 0.1)


# ---- the joint terms (friction, armature) --------------------------------------

_TERMS = ("viscous", "coulomb", "armature")


def _joint_block(model, phi0, theta0, gamma_f, step="exponential", vs=0.05):
    from drakeft.online.natural_joint_terms import NaturalJointTerms

    n = model.num_joints
    jt = NaturalJointTerms(
        _TERMS,
        n,
        coulomb_velocity=vs,
        adaptation_gain=gamma_f,
        initial_estimate=theta0,
        step=step,
    )
    return NaturalAdaptiveController(
        model.regressor,
        None,
        K1=np.linspace(5.0, 1.0, n),
        lambda_=5.0,
        adaptation_gain=0.01,
        time_step=1e-3,
        initial_parameters=phi0,
        step=step,
        joint_terms=jt,
    )


def test_joint_terms_one_update_is_the_closed_form_step(panda):
    """theta+ = theta exp(-(h/gamma_f) y), y = Y_f(qdot_r, qddot_r)^T s
    with Y_f's columns (qdot_r, tanh(qdot_r / v_s), qddot_r) written out here;
    the torque adds Y_f theta+ to the inertial block's."""
    n = panda.num_joints
    rng = np.random.default_rng(8)
    phi0 = nt.sphere_guess(n, 2.0, 0.1)
    theta0 = rng.uniform(0.05, 1.0, 3 * n)
    gamma_f, h, vs, lam = 0.05, 1e-3, 0.05, 5.0
    q, v = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)
    q_d, v_d, a_d = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)
    ctl = _joint_block(panda, phi0, theta0, gamma_f)
    plain = _block(panda, phi0, 0.01, h)
    cc = _context(ctl, np.r_[q, v], np.r_[q_d, v_d], a_d)
    cp = _context(plain, np.r_[q, v], np.r_[q_d, v_d], a_d)
    _advance(ctl, cc)
    _advance(plain, cp)
    v_r = v_d - lam * (q - q_d)
    a_r = a_d - lam * (v - v_d)
    s = v - v_r
    cols = np.concatenate([v_r, np.tanh(v_r / vs), a_r])
    y = cols * np.tile(s, 3)
    theta1 = theta0 * np.exp(-(h / gamma_f) * y)
    got = ctl.get_output_port_joint_term_estimates().Eval(cc)
    np.testing.assert_allclose(got, theta1, rtol=1e-12)
    tau_f = (cols * theta1).reshape(3, n).sum(axis=0)
    np.testing.assert_allclose(
        ctl.get_output_port_actuation().Eval(cc),
        plain.get_output_port_actuation().Eval(cp) + tau_f,
        rtol=1e-10,
        atol=1e-10,
    )
    # the inertial part is the block's without joint terms
    np.testing.assert_array_equal(ctl.pseudo_inertias(cc), plain.pseudo_inertias(cp))
    m = ctl.run_metrics(cc)
    assert m["natural_min_joint_term"] == pytest.approx(min(theta0.min(), got.min()))
    assert len(m["natural_joint_terms"]) == 3 * n


@pytest.mark.parametrize("step", ["exponential", "mirror"])
def test_joint_terms_stay_positive_for_huge_steps(panda, step):
    """h/gamma_f = 1e6: the Euclidean step theta - (h/gamma_f) y goes negative
    on every entry with y > 0 (random states make s and qdot_r mostly
    opposite, so mainly the armature entries); the natural step keeps every
    entry > 0 and finite (20 random states, three updates each)."""
    n = panda.num_joints
    rng = np.random.default_rng(9)
    phi0 = nt.sphere_guess(n, 1.0, 0.1)
    theta0 = np.full(3 * n, 0.1)
    negative = 0
    for _ in range(20):
        ctl = _joint_block(panda, phi0, theta0, 1e-9, step)
        x, xd = rng.uniform(-1, 1, 2 * n), rng.uniform(-1, 1, 2 * n)
        a_d = rng.uniform(-1, 1, n)
        cc = _context(ctl, x, xd, a_d)
        for _ in range(3):
            _advance(ctl, cc)
            theta = ctl.get_output_port_joint_term_estimates().Eval(cc)
            assert np.all(theta > 0) and np.all(np.isfinite(theta))
        m = ctl.run_metrics(cc)
        assert m["natural_min_joint_term"] > 0
        assert m["physically_consistent_every_step"] is True
        v_r, a_r, s = nt.sliding_error(x[:n], x[n:], xd[:n], xd[n:], a_d, 5.0)
        y = np.concatenate([v_r, np.tanh(v_r / 0.05), a_r]) * np.tile(s, 3)
        negative += int(np.sum(theta0 - 1e6 * y < 0))
    assert negative >= 20  # the Euclidean step leaves the positive orthant


def test_joint_terms_reject_offsets_and_non_positive_guesses():
    from drakeft.online.natural_joint_terms import NaturalJointTerms

    kw = dict(coulomb_velocity=0.05, adaptation_gain=1e-4)
    with pytest.raises(ValueError, match="positive"):
        NaturalJointTerms(("offset",), 2, initial_estimate=[1.0, 1.0], **kw)
    with pytest.raises(ValueError, match="initial estimate"):
        NaturalJointTerms(("viscous",), 2, initial_estimate=[1.0, 0.0], **kw)
    with pytest.raises(ValueError, match="adaptation_gain"):
        NaturalJointTerms(
            ("viscous",), 2, initial_estimate=[1.0, 1.0], coulomb_velocity=0.05,
            adaptation_gain=-1.0,
        )  # fmt: skip


def test_without_joint_terms_the_block_is_bitwise_the_previous_one(panda):
    """20 updates from seeded random inputs: the whole discrete state (193
    numbers) has the SHA-256 of the block before joint terms existed (main at
    c3be3d3, the same script), and no joint-term state or port."""
    import hashlib

    n = panda.num_joints
    ctl = _block(panda, nt.sphere_guess(n, 2.0, 0.1), 0.01, 1e-3)
    rng = np.random.default_rng(11)
    cc = ctl.CreateDefaultContext()
    ctl.get_input_port_estimator().FixValue(cc, np.zeros(ctl.num_parameters))
    for _ in range(20):
        ctl.get_input_port_estimated_state().FixValue(cc, rng.uniform(-1, 1, 2 * n))
        ctl.get_input_port_desired_state().FixValue(cc, rng.uniform(-1, 1, 2 * n))
        ctl.get_input_port_desired_acceleration().FixValue(cc, rng.uniform(-1, 1, n))
        _advance(ctl, cc)
    x = np.concatenate(
        [
            cc.get_discrete_state(i).get_value()
            for i in range(cc.num_discrete_state_groups())
        ]
    )
    assert x.size == 193
    assert hashlib.sha256(x.tobytes()).hexdigest() == (
        "aec2ea8bb2fd9cc8c13214e242fe3f687c63c6741db1f2f1426156087472d92b"
    )
    assert ctl.joint_term_names == ()
    assert "natural_joint_terms" not in ctl.run_metrics(cc)
