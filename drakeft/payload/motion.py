"""The pick-and-place motion of ``experiment: payload`` (``trajectory:
pick_and_place``).

Layer: payload (numpy only).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["PickAndPlace"]


class PickAndPlace:
    """A pick-and-place-like motion that stops at every grasp.

    From the excitation's start pose q0 the arm repeats a cycle: out to the
    place pose q0 + A and back, q = q0 + A u, with A = ``amplitude`` x [1,
    0.5, 1, 0.6, 1.5, 1.2, 2] (the wrist turns the most, as when a part is
    re-oriented; for N != 7 the first N factors, cycled) and u = 10 tau^3 -
    15 tau^4 + 6 tau^5 the minimum-jerk profile over each half cycle (tau
    from 0 to 1 out, from 1 to 0 back): velocity and acceleration are 0 at
    both poses. A grasp needs the hand at rest: at each time of ``stops``
    (the pick-ups, swaps and releases) the arm is at q0 and holds there for
    ``dwell`` s, half before and half after; between two stops it makes n =
    round(L / period) cycles of L / n s, L the time left for moving (none if
    n = 0: it waits at q0), and from the last stop on cycles of ``period``.
    The wrist's peak speed and acceleration at the defaults: 1.36-1.5 rad/s
    and 3.8-4.6 rad/s^2 (cycles of 2.2 and 2 s), the old cosine swing's 1.26
    and 3.9.

    The first version (a plain cosine of period 2 s from t = 0) put the
    default pick-up (0.5 s) and release (5.5 s) on its fastest swing, where no
    gripper grasps; on Baxter the 2-kg box is 18x the bare wrist's M_77 and
    the loop spent more than 1 s absorbing the error it built in the ~0.15 s
    the estimate needs (docs/payload.md)."""

    FACTORS = (1.0, 0.5, 1.0, 0.6, 1.5, 1.2, 2.0)

    def __init__(
        self,
        q0,
        period: float = 2.0,
        amplitude: float = 0.4,
        stops=(),
        dwell: float = 0.3,
    ):
        q0 = np.asarray(q0, float)
        n = q0.size
        self.q0 = q0.copy()
        self.A = amplitude * np.array([self.FACTORS[i % 7] for i in range(n)])
        self.period = float(period)
        self.dwell = float(dwell)
        if not (self.period > 0 and self.dwell >= 0):
            raise ValueError(
                f"period must be > 0 and dwell >= 0, got {period}, {dwell}"
            )
        stops = sorted(float(t) for t in stops if float(t) > 0)
        half = 0.5 * self.dwell
        #: (start of motion, cycle length, number of cycles or None = no end)
        self.segments = []
        edges = [0.0, *stops]
        for k, a in enumerate(edges):
            begin = a + (half if k else 0.0)
            if k + 1 == len(edges):
                self.segments.append((begin, self.period, None))
                break
            length = edges[k + 1] - half - begin
            cycles = int(round(length / self.period)) if length > 0 else 0
            if cycles > 0:
                self.segments.append((begin, length / cycles, cycles))

    def _phase(self, t: float):
        """(s, ds/dt, d2s/dt2) of the current cycle, s in [0, 1] the fraction
        of the way to the place pose; (0, 0, 0) at rest."""
        for begin, length, cycles in self.segments:
            if t < begin:
                break
            x = (t - begin) / length
            if cycles is not None and x >= cycles:
                continue
            tau = 2.0 * (x - math.floor(x))  # out on [0, 1), back on [1, 2)
            sign = 1.0
            if tau >= 1.0:
                tau, sign = 2.0 - tau, -1.0
            r = 2.0 / length  # d tau / dt
            u = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
            du = 30.0 * tau**2 * (1.0 - tau) ** 2 * r * sign
            ddu = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) * r * r
            return u, du, ddu
        return 0.0, 0.0, 0.0

    def evaluate(self, t: float):
        u, du, ddu = self._phase(t)
        return self.q0 + self.A * u, self.A * du, self.A * ddu
