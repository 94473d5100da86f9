"""The payload estimator's inertia prior (``prior_radius``, issue 23).

Oracles: the uniform cube's closed-form inertia carried to the last link's
frame by the pseudo-inertia transform (payload_parameters), and the true
payload of a simulated pick-up.
"""

from __future__ import annotations

import numpy as np
import pytest

from drakeft.payload.estimator import payload_from_parameters, payload_parameters
from drakeft.payload.prior import inertia_prior
from drakeft.payload.simulate import DEFAULT_PAYLOAD, PayloadEvent, simulate_payload


def _rotation(seed):
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_prior_is_the_cube_inscribed_in_the_ball(seed):
    """phi_0 keeps the mass and first moment and puts about the centre of
    mass the inertia of the uniform cube of side 2 r / sqrt 3 (I = m a^2 / 6
    = 2 m r^2 / 9), whatever the estimate's own inertia and the flange pose."""
    rng = np.random.default_rng(seed)
    X = (_rotation(seed), rng.normal(scale=0.1, size=3))
    m, c, r = 1.7, rng.normal(scale=0.05, size=3), 0.08
    phi = payload_parameters(m, c, np.diag([0.3, 0.2, 0.4]), X)
    phi0, sigma = inertia_prior(phi, r)
    a = 2 * r / np.sqrt(3)
    cube = payload_parameters(m, c, (m * a**2 / 6) * np.eye(3), X)
    np.testing.assert_allclose(phi0, cube, rtol=1e-12, atol=1e-15)
    assert sigma == pytest.approx(2 * m * r**2 / 9)
    m0, c0, I0 = payload_from_parameters(phi0, X)
    assert m0 == pytest.approx(m) and np.allclose(c0, c)
    assert np.allclose(I0, (m * a**2 / 6) * np.eye(3))


def test_no_prior_without_a_mass():
    phi0, sigma = inertia_prior(np.r_[-0.01, 0.001, 0.0, 0.0, np.ones(6)], 0.1)
    assert sigma == 0.0 and np.all(phi0[4:] == 0.0)


def test_prior_bounds_the_inertia_and_keeps_mass_and_com():
    """Panda, pick-up of the box at 0.3 s, torque noise 0.05 N m, 17-bit
    encoder counts with the shipped Savitzky-Golay velocity: while the FT
    estimate converges its inertia about the centre of mass reaches ~0.9 kg
    m^2 (the box's is 3.3e-3); with the prior (r = 0.1 m) it stays below 0.05
    from 0.3 s after the pick-up on, and mass and centre of mass still end
    within the acceptance bounds, physically consistent at every step."""
    box = PayloadEvent(0.3, DEFAULT_PAYLOAD.mass, DEFAULT_PAYLOAD.com,
                       DEFAULT_PAYLOAD.inertia)  # fmt: skip
    common = dict(duration=1.6, torque_noise=0.05, seed=3,
                  encoder_resolution=4.79e-5, velocity="savitzky_golay",
                  velocity_window=0.02, velocity_time_constant=0.002)  # fmt: skip
    largest = {}
    for r in (0.0, 0.1):
        run = simulate_payload(
            "panda", [box], **common,
            estimator_options={"time_constant": 0.1, "forgetting": 12.0,
                               "prior_radius": r},
        )  # fmt: skip
        assert run.diverged is None
        m, c, _ = run.vendor(-1)
        assert abs(m - 2.0) / 2.0 < 0.02
        assert np.linalg.norm(c - np.asarray(DEFAULT_PAYLOAD.com)) < 0.005
        assert np.all(run.min_eigenvalue >= -1e-12)
        moments = [
            np.linalg.eigvalsh(run.vendor(k)[2])[-1]
            for k in np.flatnonzero(run.t >= 0.6)
        ]
        largest[r] = max(moments)
    assert largest[0.1] < 0.05 and largest[0.0] > 0.3, largest


def test_change_detection_finds_the_pick_up_and_the_swap_only():
    """Baxter, torque noise 0.05 N m, 17-bit encoders with the shipped
    Savitzky-Golay velocity, pick-up at 0.3 s and swap at 1.3 s, 2 s: with
    change_threshold 4 the estimator detects exactly two changes, each within
    40 ms of its event (the loop time includes the estimator's 10-ms window
    delay), and the mass is within 2 % 0.4 s after each."""
    swap = PayloadEvent(1.3, 1.0, [0.03, -0.02, 0.08], [0.002, 0.003, 0.004, 0, 0, 0])
    box = PayloadEvent(0.3, DEFAULT_PAYLOAD.mass, DEFAULT_PAYLOAD.com,
                       DEFAULT_PAYLOAD.inertia)  # fmt: skip
    run = simulate_payload(
        "baxter", [box, swap], duration=2.0, torque_noise=0.05, seed=4,
        encoder_resolution=4.79e-5, velocity="savitzky_golay",
        velocity_window=0.02, velocity_time_constant=0.002,
        estimator_options={"time_constant": 0.1, "forgetting": 12.0,
                           "prior_radius": 0.1, "change_threshold": 4.0},
    )  # fmt: skip
    assert run.diverged is None
    assert len(run.change_times) == 2, run.change_times
    for t, e in zip(run.change_times, (box, swap), strict=True):
        assert e.time <= t <= e.time + 0.04, run.change_times
        k = int(np.searchsorted(run.t, e.time + 0.4))
        assert abs(run.vendor(k)[0] - e.mass) / e.mass < 0.02


def test_projection_kernel_equals_the_numpy_reference():
    """drakeft.kernels.payload_projection against the numpy Gauss-Newton it
    compiles, cold and warm-started, on random points off the cone."""
    from drakeft.payload.estimator import (
        weighted_projection,
        weighted_projection_reference,
    )

    rng = np.random.default_rng(5)
    moved = 0
    for _ in range(20):
        phi = rng.normal(size=10) * np.r_[1, 0.1, 0.1, 0.1, 0.01 * np.ones(6)]
        A = rng.normal(size=(10, 10))
        W = A @ A.T
        x0, m0, L0 = weighted_projection_reference(phi, W, 8)
        x1, m1, _ = weighted_projection(phi, W, 8)
        assert m0 == m1
        np.testing.assert_allclose(x1, x0, rtol=1e-9, atol=1e-12)
        if m0:
            moved += 1
            xa, _, _ = weighted_projection_reference(phi, W, 3, L0)
            xb, _, _ = weighted_projection(phi, W, 3, L0)
            np.testing.assert_allclose(xb, xa, rtol=1e-9, atol=1e-12)
    assert moved >= 5
