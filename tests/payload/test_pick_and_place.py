"""The pick-and-place motion (drakeft.payload.simulate.PickAndPlace): at rest
at every grasp, and its velocity and acceleration are the derivatives of its
position (oracle: central differences)."""

from __future__ import annotations

import numpy as np
import pytest

from drakeft.payload.motion import PickAndPlace

STOPS = (0.5, 3.0, 5.5)


def _samples(motion, t):
    q, v, a = zip(*(motion.evaluate(x) for x in t), strict=True)
    return np.array(q), np.array(v), np.array(a)


def test_at_rest_at_every_grasp_for_the_dwell():
    q0 = np.linspace(-0.5, 0.5, 7)
    motion = PickAndPlace(q0, stops=STOPS, dwell=0.3)
    for stop in STOPS:
        for t in np.linspace(stop - 0.15, stop + 0.15, 13):
            q, v, a = motion.evaluate(t)
            np.testing.assert_allclose(q, q0, atol=1e-15)
            assert np.all(v == 0) and np.all(a == 0), (t, v, a)
    # before the first grasp there is no room for a 2-s cycle: it waits
    assert np.all(motion.evaluate(0.2)[1] == 0)
    # and it moves between grasps, to the place pose and back
    assert np.max(np.abs(motion.evaluate(1.2)[1])) > 0.5
    q, v, a = motion.evaluate(0.65 + 1.1)  # half a 2.2-s cycle after the dwell
    np.testing.assert_allclose(q, q0 + motion.A)
    assert np.max(np.abs(v)) < 1e-12 and np.max(np.abs(a)) < 1e-9


def test_derivatives_are_consistent_and_continuous():
    motion = PickAndPlace(np.zeros(7), stops=STOPS)
    h = 1e-5
    t = np.arange(0.0, 7.0, 0.0137)
    q, v, a = _samples(motion, t)
    qp, vp, _ = _samples(motion, t + h)
    qm, vm, _ = _samples(motion, t - h)
    np.testing.assert_allclose((qp - qm) / (2 * h), v, atol=1e-6)
    np.testing.assert_allclose((vp - vm) / (2 * h), a, atol=1e-4)
    # continuous position, velocity and acceleration (minimum jerk, no steps)
    fine = np.arange(0.0, 7.0, 1e-4)
    qf, vf, af = _samples(motion, fine)
    for x, bound in ((qf, 1e-3), (vf, 1e-2), (af, 0.1)):
        assert np.max(np.abs(np.diff(x, axis=0))) < bound


def test_without_stops_it_cycles_from_the_start():
    motion = PickAndPlace(np.zeros(3), period=2.0)
    np.testing.assert_allclose(motion.evaluate(1.0)[0], motion.A)
    np.testing.assert_allclose(motion.evaluate(2.0)[0], 0.0, atol=1e-15)
    with pytest.raises(ValueError, match="period"):
        PickAndPlace(np.zeros(3), period=0.0)
