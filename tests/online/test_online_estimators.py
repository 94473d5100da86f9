"""Tests of drakeft.online.FiniteTimeEstimator (eqs. 13, 17-23), Drake-free."""

import math

import numpy as np
import pytest

from drakeft.online.estimators import FiniteTimeEstimator, information_step


def _data(seed, n=3, p=5, k=400):
    rng = np.random.default_rng(seed)
    phi = rng.standard_normal(p)
    S = rng.standard_normal((k, n, p))
    return phi, S, S @ phi


def test_step_is_the_closed_form_of_13_18_19():
    """U, B and the estimate against numpy: U = sum decay^(k-j) h S^T S,
    estimate = (U + e^{-delta t} eta I)^-1 B."""
    phi, S, y = _data(0)
    delta, eta, h = 2.0, 0.5, 0.05
    dut = FiniteTimeEstimator(5, 3, forgetting=delta, initial_information=eta)
    state = dut.initial_state()
    U = np.zeros((5, 5))
    B = np.zeros(5)
    d = math.exp(-delta * h)
    for k in range(S.shape[0]):
        assert dut.step(state, h, S[k], y[k])
        U = d * U + h * S[k].T @ S[k]
        B = d * B + h * S[k].T @ y[k]
        shift = eta * d ** (k + 1)
        np.testing.assert_allclose(
            dut.estimate(state), np.linalg.solve(U + shift * np.eye(5), B), rtol=1e-10
        )
    np.testing.assert_allclose(dut.information_matrix(state), U, rtol=1e-12)
    np.testing.assert_allclose(dut.information_vector(state), B, rtol=1e-12)
    assert np.linalg.norm(dut.estimate(state) - phi) < 1e-12 * np.linalg.norm(phi)
    np.testing.assert_allclose(dut.excitation(state), np.linalg.eigvalsh(U)[0])
    assert dut.rejected(state) == 0
    np.testing.assert_allclose(dut.status(state)[1], d ** S.shape[0], rtol=1e-12)
    # information_step is the same update
    U1, B1, x, rcond = information_step(U, B, S[0], y[0], d, h, 0.1)
    np.testing.assert_allclose(x, np.linalg.solve(U1 + 0.1 * np.eye(5), B1))


def test_bad_samples_are_held_and_counted():
    phi, S, y = _data(1)
    dut = FiniteTimeEstimator(5, 3)
    state = dut.initial_state()
    for k in range(50):
        dut.step(state, 1e-3, S[k], y[k])
    before = dut.estimate(state).copy()
    U = dut.information_matrix(state).copy()
    bad = S[50].copy()
    bad[1, 2] = np.nan
    assert not dut.step(state, 1e-3, bad, y[50])
    assert not dut.step(state, 1e-3, S[51], np.array([np.inf, 0.0, 0.0]))
    np.testing.assert_array_equal(dut.estimate(state), before)
    np.testing.assert_allclose(
        dut.information_matrix(state), math.exp(-2.0 * 2e-3) * U, rtol=1e-14
    )
    assert dut.rejected(state) == 2
    assert np.all(np.isfinite(state))


def test_update_uses_the_internal_state_and_checks_inputs():
    phi, S, y = _data(2)
    dut = FiniteTimeEstimator(5, 3)
    ref = FiniteTimeEstimator(5, 3)
    state = ref.initial_state()
    for k in range(20):
        est = dut.update(1e-3, S[k], y[k])
        ref.step(state, 1e-3, S[k], y[k])
        np.testing.assert_array_equal(est, ref.estimate(state))
    np.testing.assert_array_equal(dut.state, state)
    with pytest.raises(ValueError, match="S must have shape"):
        dut.update(1e-3, S[0][:, :4], y[0])
    with pytest.raises(ValueError, match="y must have shape"):
        dut.update(1e-3, S[0], y[0][:2])
    with pytest.raises(ValueError, match="h must be finite"):
        dut.update(0.0, S[0], y[0])


def test_variable_sample_time():
    """h is the time since the previous sample: decay e^{-delta h_k}."""
    phi, S, y = _data(3)
    dut = FiniteTimeEstimator(5, 3, forgetting=1.0)
    state = dut.initial_state()
    U = np.zeros((5, 5))
    for k, h in enumerate([1e-3, 2e-3, 5e-4, 1e-3]):
        dut.step(state, h, S[k], y[k])
        U = math.exp(-h) * U + h * S[k].T @ S[k]
    np.testing.assert_allclose(dut.information_matrix(state), U, rtol=1e-13)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(num_parameters=0, num_outputs=3), "num_parameters"),
        (dict(num_parameters=2, num_outputs=1.5), "num_outputs"),
        (dict(num_parameters=2, num_outputs=3, forgetting=-1.0), "forgetting"),
        (
            dict(num_parameters=2, num_outputs=3, initial_information=math.nan),
            "initial_information",
        ),
    ],
)
def test_bad_construction(kwargs, match):
    with pytest.raises(ValueError, match=match):
        FiniteTimeEstimator(**kwargs)
