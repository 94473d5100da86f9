"""Tests of the discrete normalized-law steps in drakeft.laws."""

import numpy as np
import pytest

from drakeft import laws

H = 1e-3
GAMMA = 0.025


def _random_spd(rng, n, scale=1e-3, cond=None):
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    if cond is None:
        lam = rng.uniform(0.1, 1.0, n)
    else:
        lam = np.geomspace(1.0 / cond, 1.0, n)
    return scale * (Q * lam) @ Q.T


def test_symmetric_eigh_matches_numpy():
    rng = np.random.default_rng(1)
    for n in (1, 2, 3, 6, 9):
        for _ in range(20):
            A = rng.normal(size=(n, n))
            A = A + A.T
            lam, V = laws.symmetric_eigh(A)
            np.testing.assert_allclose(lam, np.linalg.eigvalsh(A), atol=1e-13)
            np.testing.assert_allclose(V @ np.diag(lam) @ V.T, A, atol=1e-13)
            np.testing.assert_allclose(V.T @ V, np.eye(n), atol=1e-13)


def test_explicit_kinematic_step_moves_h_gamma_along_P():
    rng = np.random.default_rng(2)
    for _ in range(50):
        D = _random_spd(rng, 6)
        theta_true = rng.normal(size=6)
        dut_theta = rng.normal(size=6)
        T = D @ theta_true
        nxt = laws.kinematic_step_explicit(dut_theta, D, T, GAMMA, H)
        P = T - D @ dut_theta
        np.testing.assert_allclose(nxt - dut_theta, H * GAMMA * P / np.linalg.norm(P))
    # P = 0 holds still.
    np.testing.assert_array_equal(
        laws.kinematic_step_explicit(theta_true, D, D @ theta_true, GAMMA, H),
        theta_true,
    )


def _check_inclusion(theta_k, theta_n, D, T, c):
    """theta_n - theta_k in c Sgn(T - D theta_n)."""
    step = theta_n - theta_k
    z = T - D @ theta_n
    if np.linalg.norm(z) <= 1e-12 * max(1.0, np.linalg.norm(T)):
        assert np.linalg.norm(step) <= c * (1 + 1e-12)
    else:
        np.testing.assert_allclose(
            step, c * z / np.linalg.norm(z), rtol=1e-9, atol=1e-15
        )


@pytest.mark.parametrize("cond", [None, 1e2, 3e3, 1e6])
def test_implicit_kinematic_step_solves_backward_euler_inclusion(cond):
    rng = np.random.default_rng(3)
    c = H * GAMMA
    for _ in range(100):
        D = _random_spd(rng, 6, scale=10 ** rng.uniform(-5, 0), cond=cond)
        theta_true = rng.normal(size=6) * 10 ** rng.uniform(-6, 0)
        theta_k = rng.normal(size=6) * 10 ** rng.uniform(-6, 0)
        T = D @ theta_true
        dut = laws.kinematic_step_implicit(theta_k, D, T, GAMMA, H)
        _check_inclusion(theta_k, dut, D, T, c)
        # Contraction: ||theta_tilde|| does not grow.
        assert (
            np.linalg.norm(dut - theta_true)
            <= np.linalg.norm(theta_k - theta_true) * (1 + 1e-12) + 1e-15
        )


def test_implicit_kinematic_step_singular_D():
    rng = np.random.default_rng(4)
    c = H * GAMMA
    for rank in (0, 1, 3, 5):
        for _ in range(20):
            B = rng.normal(size=(6, rank)) * 0.03
            D = B @ B.T
            theta_true = rng.normal(size=6)
            theta_k = rng.normal(size=6)
            T = D @ theta_true
            dut = laws.kinematic_step_implicit(theta_k, D, T, GAMMA, H)
            if rank == 0:
                np.testing.assert_array_equal(dut, theta_k)
                continue
            _check_inclusion(theta_k, dut, D, T, c)
            assert np.all(np.isfinite(dut))


def test_implicit_converges_exactly_and_explicit_chatters():
    rng = np.random.default_rng(5)
    D = _random_spd(rng, 6, scale=1e-2, cond=3e3)
    theta_true = np.array([0.069, 0.069, 0.01, 0.364, 0.374, 0.2295])
    T = D @ theta_true
    imp = exp = np.array([0.05, 0.05, 0.05, 0.2, 0.19, 0.1])
    prev = np.linalg.norm(imp - theta_true)
    for _ in range(20000):
        imp = laws.kinematic_step_implicit(imp, D, T, GAMMA, H)
        exp = laws.kinematic_step_explicit(exp, D, T, GAMMA, H)
        err = np.linalg.norm(imp - theta_true)
        assert err <= prev + 1e-12  # rounding floor: cond(D) eps ||theta||
        prev = err
    assert np.linalg.norm(imp - theta_true) < 1e-11
    # The explicit step moves h Gamma every step, so it never settles.
    assert np.linalg.norm(exp - theta_true) > 1e-7


def test_nonfinite_P_holds_theta():
    D = np.eye(3) * 1e-3
    T = np.array([np.nan, 0.0, 0.0])
    theta = np.ones(3)
    np.testing.assert_array_equal(
        laws.kinematic_step_implicit(theta, D, T, 1, H), theta
    )
    np.testing.assert_array_equal(
        laws.kinematic_step_explicit(theta, D, T, 1, H), theta
    )


def test_leakage_implicit_closed_form_solves_inclusion():
    rng = np.random.default_rng(6)
    gain = 20.0
    c = gain * H
    for _ in range(200):
        n = 43
        phi = rng.normal(size=n) * 10 ** rng.uniform(-4, 0)
        target = phi + rng.normal(size=n) * 10 ** rng.uniform(-4, 0)
        drive = rng.normal(size=n) * 10 ** rng.uniform(-3, 1)
        dut = laws.leakage_step_implicit(phi, drive, target, gain, H)
        # Phi_{k+1} = Phi_k - c drive - c Sgn(Phi_{k+1} - QB)
        e = dut - target
        rest = phi - c * drive - dut  # must be in c Sgn(e)
        if np.linalg.norm(e) > 0:
            np.testing.assert_allclose(rest, c * e / np.linalg.norm(e), atol=1e-12)
        else:
            assert np.linalg.norm(rest) <= c * (1 + 1e-12)


def test_leakage_pulls_toward_target_and_settles():
    rng = np.random.default_rng(7)
    target = rng.normal(size=10)
    zero = np.zeros(10)
    imp = exp = np.zeros(10)
    dist = np.linalg.norm(target)
    for _ in range(int(dist / (20 * H)) + 10):
        imp = laws.leakage_step_implicit(imp, zero, target, 20.0, H)
        exp = laws.leakage_step_explicit(exp, zero, target, 20.0, H)
        d = np.linalg.norm(imp - target)
        assert d <= dist + 1e-15  # moves toward QB (corrected sign)
        dist = d
    np.testing.assert_array_equal(imp, target)
    e = np.linalg.norm(exp - target)
    assert 0 < e <= 20 * H  # explicit chatters within h Gamma_d, never settles


def test_leakage_explicit_formula():
    phi = np.array([1.0, 0.0])
    target = np.zeros(2)
    drive = np.array([0.0, 2.0])
    dut = laws.leakage_step_explicit(phi, drive, target, 10.0, H)
    np.testing.assert_allclose(dut, [1.0 - 0.01, -0.02])


def test_gradient_step_implicit_solves_linear_system():
    rng = np.random.default_rng(8)
    R = rng.normal(size=(3, 6))
    y = rng.normal(size=3)
    theta = rng.normal(size=6)
    dut = laws.gradient_step_implicit(theta, R, y, 50.0, H)
    c = 50.0 * H
    np.testing.assert_allclose(dut - theta, c * R.T @ (y - R @ dut), atol=1e-13)


@pytest.mark.parametrize(
    "gain, time_step, match",
    [(0.0, H, "0.0"), (-1.0, H, "-1.0"), (np.inf, H, "inf"), (1.0, 0.0, "time_step")],
)
def test_bad_gain_and_step_raise(gain, time_step, match):
    D = np.eye(2)
    with pytest.raises(ValueError, match=match):
        laws.kinematic_step_implicit(np.zeros(2), D, np.ones(2), gain, time_step)
    with pytest.raises(ValueError, match=match):
        laws.kinematic_step_explicit(np.zeros(2), D, np.ones(2), gain, time_step)
    with pytest.raises(ValueError, match=match):
        laws.leakage_step_implicit(
            np.zeros(2), np.zeros(2), np.ones(2), gain, time_step
        )
    with pytest.raises(ValueError, match=match):
        laws.leakage_step_explicit(
            np.zeros(2), np.zeros(2), np.ones(2), gain, time_step
        )


def test_bad_shapes_raise():
    with pytest.raises(ValueError, match=r"\(3, 3\)"):
        laws.kinematic_step_implicit(np.zeros(2), np.eye(3), np.ones(2), 1.0, H)
    with pytest.raises(ValueError, match=r"\(3,\)"):
        laws.leakage_step_implicit(np.zeros(2), np.zeros(3), np.ones(2), 1.0, H)
    with pytest.raises(ValueError, match=r"\(4, 6\)"):
        laws.gradient_step_implicit(np.zeros(6), np.zeros((4, 6)), np.zeros(3), 1.0, H)
