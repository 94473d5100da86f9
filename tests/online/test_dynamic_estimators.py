"""Tests of the Drake-free dynamic estimators (drakeft.online.dynamic_estimators)
and their registry (drakeft.online.registry)."""

import math

import numpy as np
import pytest

from drakeft.dynamics import BaseParameters, InertialRegressor
from drakeft.excitation import FourierExcitation
from drakeft.kernels import linalg as _linalg
from drakeft.models import make_baxter_plant, models_dir
from drakeft.online.dynamic_estimators import (
    CompositeEstimator,
    ConcurrentLearningEstimator,
    DremEstimator,
    GradientEstimator,
    RlsEstimator,
)
from drakeft.online.registry import ESTIMATORS, estimator_config, make_estimator

H = 1e-3
KINDS = ["gradient", "rls", "drem", "composite", "concurrent"]


@pytest.fixture(scope="module")
def baxter():
    """One 5-s period of Baxter's base regressor along the shipped excitation at
    1 kHz, with y = S Phi_r (noise-free): (S (K, 7, 43), Y (K, 7), Phi_r)."""
    plant = make_baxter_plant()
    regressor = InertialRegressor(plant)
    base = BaseParameters.from_regressor(regressor)
    phi_r = base.project(regressor.parameters(plant.CreateDefaultContext()))
    excitation = FourierExcitation.load(
        models_dir().parent / "diagrams" / "dynamic_excitation.yaml"
    )
    Q, V, A = excitation.evaluate_batch(np.arange(0.0, excitation.period, H))
    S = np.ascontiguousarray(base.reduce(regressor.regressor_batch(Q, V, A)))
    # The oracle of y: Remark 4 (S_r Phi_r = S Phi), checked in test_dynamics.py.
    return S, np.ascontiguousarray(S @ phi_r), phi_r


def _run(dut, S, Y, duration, phi=None, state=None, t0=0.0):
    """Steps dut along the periodic data for ``duration`` s; returns
    (state, relative error at the end)."""
    if state is None:
        state = dut.initial_state()
    K = S.shape[0]
    k0 = round(t0 / H)
    for k in range(k0, k0 + round(duration / H)):
        dut.step(state, H, S[k % K], Y[k % K])
    if phi is None:
        return state, None
    err = np.linalg.norm(dut.estimate(state) - phi) / np.linalg.norm(phi)
    return state, float(err)


def _jacobi_gain(S, gamma):
    return gamma / np.einsum("kij,kij->j", S, S) * S.shape[0]


# ---- kernels -----------------------------------------------------------------


def test_min_eigenvalue_matches_numpy():
    rng = np.random.default_rng(0)
    for n in (1, 3, 10, 43):
        for _ in range(5):
            B = rng.normal(size=(n + 3, n))
            A = B.T @ B
            L = np.zeros((n, n))
            v = rng.normal(size=n)
            w = np.zeros(n)
            dut = _linalg.min_eigenvalue(A, L, v, w)
            expected = np.linalg.eigvalsh(A)[0]
            assert dut == pytest.approx(expected, rel=1e-7)
    A = np.zeros((4, 4))
    A[0, 0] = 1.0
    assert _linalg.min_eigenvalue(A, np.zeros((4, 4)), np.ones(4), np.zeros(4)) == 0


# ---- fixed inputs against hand computations ---------------------------------


def _small_data(rng, n=2, p=3):
    return rng.normal(size=(n, p)), rng.normal(size=n)


def test_gradient_step_by_hand():
    rng = np.random.default_rng(1)
    S, y = _small_data(rng)
    gain = np.array([0.5, 2.0, 3.0])
    mu = 0.3
    dut = GradientEstimator(
        3, 2, gain=gain, normalization=mu, initial_estimate=[1, 2, 3]
    )
    x = dut.initial_state()
    theta = x[:3].copy()
    h = 0.01
    assert dut.step(x, h, S, y)
    c = h / (1 + mu * np.sum(S**2))
    G = np.diag(gain)
    # backward Euler of theta_dot = Gamma S^T (y - S theta) / m^2, solved directly
    expected = np.linalg.solve(np.eye(3) + c * G @ S.T @ S, theta + c * G @ S.T @ y)
    np.testing.assert_allclose(dut.estimate(x), expected, rtol=1e-14)
    assert dut.excitation(x) == pytest.approx(np.sum(S**2))


def test_rls_step_by_hand_in_information_form():
    rng = np.random.default_rng(2)
    S, y = _small_data(rng)
    delta, h, p0 = 0.7, 0.05, 2.0
    dut = RlsEstimator(3, 2, forgetting=delta, initial_covariance=p0, max_trace=1e9)
    x = dut.initial_state()
    x[:3] = [0.1, -0.2, 0.3]
    theta, P = x[:3].copy(), dut.covariance(x).copy()
    for _ in range(3):  # three steps of the same data, by the normal equations
        assert dut.step(x, h, S, y)
        lam = math.exp(-delta * h)
        info = lam * np.linalg.inv(P) + S.T @ S
        theta = np.linalg.solve(info, lam * np.linalg.inv(P) @ theta + S.T @ y)
        P = np.linalg.inv(info)
    np.testing.assert_allclose(dut.estimate(x), theta, rtol=1e-12)
    np.testing.assert_allclose(dut.covariance(x), P, rtol=1e-12)
    assert dut.excitation(x) == pytest.approx(np.linalg.eigvalsh(info)[0], rel=1e-12)


def test_rls_trace_bound_rescales_covariance():
    # No excitation (S = 0): P grows by 1/lambda per step until the bound holds.
    delta, h = 10.0, 0.1
    dut = RlsEstimator(2, 1, forgetting=delta, initial_covariance=1.0, max_trace=5.0)
    x = dut.initial_state()
    S, y = np.zeros((1, 2)), np.zeros(1)
    dut.step(x, h, S, y)
    g = math.exp(delta * h)  # 2.718: trace 5.44 > 5
    assert x[3] == pytest.approx(2 * g)
    np.testing.assert_allclose(dut.covariance(x), 2.5 * np.eye(2), rtol=1e-14)


def test_composite_step_by_hand():
    rng = np.random.default_rng(3)
    S, y = _small_data(rng)
    drive = rng.normal(size=3)
    lam0, g0, k0, h = 0.8, 2.0, 10.0, 0.02
    dut = CompositeEstimator(3, 2, forgetting=lam0, initial_gain=g0, max_trace=k0)
    x = dut.initial_state()
    x[:3] = [0.3, 0.2, -0.1]
    theta, G = x[:3].copy(), dut.gain_matrix(x).copy()
    assert dut.step_composite(x, h, S, y, drive)
    lam_t = lam0 * (1 - np.trace(G) / k0)
    Gn = np.linalg.inv(math.exp(-lam_t * h) * np.linalg.inv(G) + h * S.T @ S)
    first = np.linalg.solve(np.eye(3) + h * Gn @ S.T @ S, theta + h * Gn @ S.T @ y)
    expected = first - h * Gn @ drive
    np.testing.assert_allclose(dut.gain_matrix(x), Gn, rtol=1e-12)
    np.testing.assert_allclose(dut.estimate(x), expected, rtol=1e-12)
    assert x[4] == pytest.approx(lam_t)
    # step() is the same law without the tracking term
    dut2 = CompositeEstimator(3, 2, forgetting=lam0, initial_gain=g0, max_trace=k0)
    x2 = dut2.initial_state()
    x2[:3] = [0.3, 0.2, -0.1]
    dut2.step(x2, h, S, y)
    np.testing.assert_allclose(dut2.estimate(x2), first, rtol=1e-12)


def test_composite_bounded_gain_forgetting_stops_at_k0():
    dut = CompositeEstimator(2, 1, forgetting=5.0, initial_gain=1.0, max_trace=4.0)
    x = dut.initial_state()
    for _ in range(2000):
        dut.step(x, 0.01, np.zeros((1, 2)), np.zeros(1))
    tr = np.trace(dut.gain_matrix(x))
    assert 3.9 < tr <= 4.0  # grows toward k0, never past it


def test_drem_step_by_hand_with_the_adjugate():
    rng = np.random.default_rng(4)
    S, y = rng.normal(size=(1, 2)), rng.normal(size=1)
    a, gamma, h = 0.9, 50.0, 0.01
    dut = DremEstimator(2, 1, forgetting=a, gain=gamma, initial_estimate=[0.5, -0.5])
    x = dut.initial_state()
    Phi0 = np.array([[2.0, 0.3], [0.3, 0.5]])
    Y0 = np.array([0.1, 0.4])
    dut.extended_regressor(x)[:] = Phi0
    dut.extended_measurement(x)[:] = Y0
    assert dut.step(x, h, S, y)
    Phi = math.exp(-a * h) * Phi0 + h * S.T @ S
    Y = math.exp(-a * h) * Y0 + h * S.T @ y
    det = Phi[0, 0] * Phi[1, 1] - Phi[0, 1] ** 2
    adj = np.array([[Phi[1, 1], -Phi[0, 1]], [-Phi[0, 1], Phi[0, 0]]])
    delta = math.sqrt(det / (Phi[0, 0] * Phi[1, 1]))
    target = adj @ Y / det  # the mixed regressions det * phi_i = (adj Y)_i
    expected = target + (np.array([0.5, -0.5]) - target) * math.exp(
        -gamma * delta**2 * h
    )
    np.testing.assert_allclose(dut.extended_regressor(x), Phi, rtol=1e-14)
    np.testing.assert_allclose(dut.estimate(x), expected, rtol=1e-13)
    assert dut.excitation(x) == pytest.approx(delta, rel=1e-14)


def test_drem_holds_while_the_extension_is_singular():
    dut = DremEstimator(3, 1, initial_estimate=[1.0, 2.0, 3.0])
    x = dut.initial_state()
    assert dut.step(x, H, np.array([[1.0, 0.0, 0.0]]), np.array([5.0]))
    np.testing.assert_array_equal(dut.estimate(x), [1.0, 2.0, 3.0])
    assert dut.excitation(x) == 0.0 and dut.rejected(x) == 0


def test_concurrent_recording_and_step_by_hand():
    h = 0.0625  # binary-exact times: 4 steps per recording interval
    dut = ConcurrentLearningEstimator(
        2, 1, gain=3.0, normalization=0.5, stack_size=2, record_interval=0.25, novelty=0
    )
    x = dut.initial_state()
    s1, s2, s3 = np.array([[1.0, 0.0]]), np.array([[0.0, 0.5]]), np.array([[0.0, 2.0]])
    y1, y2, y3 = np.array([1.0]), np.array([2.0]), np.array([3.0])
    dut.step(x, h, s1, y1)  # the first sample is recorded
    for _ in range(3):
        dut.step(x, h, s2, y2)  # too soon: not recorded
    assert dut.num_recorded(x) == 1
    dut.step(x, h, s2, y2)  # 0.25 s later: recorded
    assert dut.num_recorded(x) == 2
    np.testing.assert_allclose(dut.stack_information(x), np.diag([1.0, 0.25]))
    assert dut.excitation(x) == pytest.approx(0.25, rel=1e-9)
    # Stack full: s1 in place of either sample cannot raise lambda_min = 0.25.
    for _ in range(4):
        dut.step(x, h, s1, y1)
    np.testing.assert_allclose(dut.stack_information(x), np.diag([1.0, 0.25]))
    for _ in range(3):
        dut.step(x, h, s2, y2)
    # s3 in place of s2 gives lambda_min 1, in place of s1 gives 0: swap s2.
    theta = dut.estimate(x).copy()
    dut.step(x, h, s3, y3)
    Om = np.diag([1.0, 4.0])
    Xi = s1.T @ y1 + s3.T @ y3
    np.testing.assert_allclose(dut.stack_information(x), Om)
    gamma, w = 3.0, 1.0 / (1.0 + 0.5 * 4.0)
    expected = np.linalg.solve(
        np.eye(2) + h * gamma * (w * s3.T @ s3 + Om),
        theta + h * gamma * (w * s3.T @ y3 + Xi),
    )
    np.testing.assert_allclose(dut.estimate(x), expected, rtol=1e-13)
    assert dut.excitation(x) == pytest.approx(1.0, rel=1e-9)


# ---- bad samples and bad arguments -------------------------------------------


@pytest.mark.parametrize("kind", KINDS)
def test_bad_samples_are_rejected_and_counted(kind):
    rng = np.random.default_rng(5)
    dut = make_estimator({"kind": kind}, 4, 2)
    x = dut.initial_state()
    S, y = rng.normal(size=(2, 4)), rng.normal(size=2)
    for _ in range(3):
        assert dut.step(x, H, S, y)
    before = x.copy()
    bad_S = S.copy()
    bad_S[1, 2] = np.nan
    assert not dut.step(x, H, bad_S, y)
    assert not dut.step(x, H, S, np.array([np.inf, 0.0]))
    assert not dut.step(x, 0.0, S, y)
    assert not dut.step(x, float("nan"), S, y)
    assert dut.rejected(x) == 4
    changed = np.flatnonzero(x != before)
    np.testing.assert_array_equal(changed, [4])  # only the rejection count
    with pytest.raises(ValueError, match="S must have shape"):
        dut.step(x, H, S.T, y)
    with pytest.raises(ValueError, match="y must have shape"):
        dut.step(x, H, S, np.zeros(3))


@pytest.mark.parametrize(
    "spec, match",
    [
        ({"kind": "kalman"}, "unknown estimator kind 'kalman'"),
        ({"forgetting": 1.0}, "unknown estimator kind None"),
        ({"kind": "rls", "forget": 1.0}, "unknown field 'forget'"),
        ({"kind": "rls", "forgetting": "fast"}, "field 'forgetting' must be a number"),
        ({"kind": "rls", "forgetting": -1.0}, "forgetting must be finite and >= 0"),
        ({"kind": "drem", "gain": 0.0}, "gain must be finite and > 0"),
        ({"kind": "concurrent", "stack_size": 2.5}, "'stack_size' must be a number"),
        ({"kind": "composite", "max_trace": 1.0}, "max_trace"),
    ],
)
def test_registry_errors_are_one_line(spec, match):
    with pytest.raises(ValueError, match=match) as info:
        make_estimator(spec, 43, 7)
    assert "\n" not in str(info.value)


def test_registry_builds_every_kind_with_its_defaults():
    assert set(ESTIMATORS) == {
        "ft",
        "gradient",
        "rls",
        "drem",
        "composite",
        "concurrent",
    }
    for kind in KINDS:
        kind_out, config = estimator_config({"kind": kind})
        assert kind_out == kind and type(config) is ESTIMATORS[kind][0]
        dut = make_estimator(config, 43, 7, initial_estimate=np.full(43, 0.5))
        assert (dut.num_parameters, dut.num_outputs) == (43, 7)
        x = dut.initial_state()
        assert x.shape == (dut.state_size,)
        np.testing.assert_array_equal(dut.estimate(x), 0.5)
        assert dut.rejected(x) == 0
    dut = make_estimator({"kind": "rls", "forgetting": 0.25}, 43, 7)
    assert dut.forgetting == 0.25
    dut = make_estimator({"kind": "ft", "forgetting": 1.5}, 43, 7)
    assert type(dut).__name__ == "FiniteTimeEstimator" and dut.forgetting == 1.5
    with pytest.raises(ValueError, match="no initial_estimate"):
        make_estimator({"kind": "ft"}, 43, 7, initial_estimate=np.ones(43))


def test_update_keeps_an_internal_state():
    rng = np.random.default_rng(6)
    S, y = rng.normal(size=(2, 3)), rng.normal(size=2)
    dut = RlsEstimator(3, 2)
    x = dut.initial_state()
    for _ in range(5):
        out = dut.update(H, S, y)
        dut.step(x, H, S, y)
    np.testing.assert_array_equal(out, dut.estimate(x))


# ---- noise-free convergence on Baxter (P = 43, N = 7) ---------------------------

# (kind, gains, duration in s): each reaches 1e-6 relative well before the end.
CONVERGENCE = [
    ("gradient", "jacobi", 250.0),
    ("rls", {"forgetting": 0.5}, 20.0),
    ("drem", {"forgetting": 1.0, "gain": 100.0}, 15.0),
    ("composite", {"forgetting": 0.5}, 40.0),
    ("concurrent", {"gain": 10.0}, 10.0),
]


def _make(kind, gains, S):
    if gains == "jacobi":  # gradient: Gamma = gamma diag(mean S^T S)^-1
        return GradientEstimator(43, 7, gain=_jacobi_gain(S, 2.0))
    return make_estimator({"kind": kind, **gains}, 43, 7)


@pytest.mark.parametrize("kind, gains, duration", CONVERGENCE)
def test_noise_free_convergence_on_baxter(baxter, kind, gains, duration):
    S, Y, phi = baxter
    dut = _make(kind, gains, S)
    x, err = _run(dut, S, Y, duration, phi)
    assert err < 1e-6, err
    assert dut.rejected(x) == 0


def _flip_sign(kind, dut, x):
    """Breaks the law's sign (as a sign error in the code would)."""
    if kind == "gradient":
        dut._gain *= -1.0
    elif kind in ("drem", "concurrent"):
        dut._consts[1 if kind == "drem" else 0] *= -1.0
    elif kind == "rls":
        dut.covariance(x)[:] *= -1.0
    elif kind == "composite":
        dut.gain_matrix(x)[:] *= -1.0


@pytest.mark.parametrize("kind, gains, duration", CONVERGENCE)
def test_a_flipped_sign_does_not_converge(baxter, kind, gains, duration):
    # The check of test_noise_free_convergence_on_baxter fails on a wrong sign.
    S, Y, phi = baxter
    dut = _make(kind, gains, S)
    x = dut.initial_state()
    _flip_sign(kind, dut, x)
    x, _ = _run(dut, S, Y, min(duration, 10.0), state=x)
    theta = dut.estimate(x)
    assert not np.all(np.isfinite(theta)) or (
        np.linalg.norm(theta - phi) / np.linalg.norm(phi) > 0.1
    )


# Parameters change at t = 10 s (a payload): with forgetting the estimate tracks
# the new ones; with the forgetting broken (rate 0) it stays off.
FORGETTING = [
    ("rls", {"forgetting": 1.0}, 0),
    ("drem", {"forgetting": 1.0, "gain": 100.0}, 0),
    ("composite", {"forgetting": 1.0}, 0),
]


@pytest.mark.parametrize("broken", [False, True])
@pytest.mark.parametrize("kind, gains, index", FORGETTING)
def test_forgetting_tracks_a_parameter_change(baxter, kind, gains, index, broken):
    S, Y, phi = baxter
    dut = make_estimator({"kind": kind, **gains}, 43, 7)
    if broken:
        dut._consts[index] = 0.0
    x, _ = _run(dut, S, Y, 10.0)
    phi2 = phi * np.linspace(0.8, 1.2, phi.size)
    x, err = _run(dut, S, np.ascontiguousarray(S @ phi2), 15.0, phi2, state=x, t0=10.0)
    if broken:
        assert err > 1e-2, err
    else:
        assert err < 1e-4, err


def test_drem_scaled_determinant_stays_well_scaled(baxter):
    # The reason for the scaling: det(Phi_e) itself is astronomically far from 1.
    S, Y, phi = baxter
    dut = DremEstimator(43, 7, forgetting=1.0)
    x, _ = _run(dut, S, Y, 10.0)
    Phi = dut.extended_regressor(x)
    sign, logdet = np.linalg.slogdet(Phi)
    assert sign > 0 and abs(logdet / math.log(10)) > 20  # |log10 det| > 20
    d = np.diag(Phi)
    expected = math.exp((logdet - np.log(d).sum()) / 43)
    assert dut.excitation(x) == pytest.approx(expected, rel=1e-10)
    assert 0.1 < dut.excitation(x) < 1.0


def test_concurrent_stack_information_is_the_stack(baxter):
    S, Y, phi = baxter
    dut = ConcurrentLearningEstimator(43, 7, stack_size=10, record_interval=0.05)
    x, _ = _run(dut, S, Y, 5.0)
    p, n, m = 43, 7, 10
    o = p + 4 + p * p + p + n * p
    stack = x[o : o + m * n * p].reshape(m, n, p)
    Om = np.einsum("mij,mik->jk", stack, stack)
    np.testing.assert_allclose(dut.stack_information(x), Om, rtol=1e-12, atol=1e-9)
    assert dut.excitation(x) == pytest.approx(np.linalg.eigvalsh(Om)[0], rel=1e-7)
    assert dut.num_recorded(x) == m
