"""The paper's interval-excitation joint reference as a Drake source system."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.trajectories import PiecewisePolynomial

__all__ = [
    "IntervalExcitationSource",
    "PAPER_INTERVAL_EXCITATION",
    "interval_excitation_trajectory",
]

#: Section V-A: q_di = a_i cos(0.3 t + b_i pi) + c_i, moving 0-12 s and 18-24 s.
PAPER_INTERVAL_EXCITATION = dict(
    amplitude=(0.1, 0.1, 0.3, 0.3, 0.5, 0.5, 0.5),
    phase=(0.0, 0.4, 0.1, 0.3, 0.6, 0.8, 0.5),
    offset=(0.2, 0.15, -0.1, -0.1, 0.0, 0.0, 0.0),
    frequency=0.3,
    moving_intervals=((0.0, 12.0), (18.0, 24.0)),
)


class IntervalExcitationSource(LeafSystem):
    r"""Outputs the interval-excitation joint reference of Section V-A.

    The reference is the paper's cosine, advanced only while the arm is meant
    to move:

        q_d,i(t) = a_i cos(omega s(t) + b_i pi) + c_i,
        s(t) = |[0, t] intersected with the moving intervals|  (s),

    so q_d is continuous, and it holds still (qdot_d = 0) outside the moving
    intervals (12-18 s and after 24 s for the paper). Inside them
    qdot_d,i = -a_i omega sin(omega s + b_i pi) and
    qddot_d,i = -a_i omega^2 cos(omega s + b_i pi). qdot_d jumps at the
    interval ends, as in the paper's Fig. 4. The system is a pure function of
    time and has no state.

    .. pydrake_system::

        name: IntervalExcitationSource
        output_ports:
        - desired_state
        - desired_acceleration
        - desired_position
        - desired_velocity

    ``desired_state`` is [q_d; qdot_d] (the vocabulary of
    InverseDynamicsController); the other ports are q_d, qdot_d and qddot_d.

    Args:
        amplitude: a_i per joint (rad).
        phase: b_i per joint, in units of pi (dimensionless).
        offset: c_i per joint (rad).
        frequency: omega (rad/s), > 0.
        moving_intervals: sorted, disjoint (start, end) pairs (s) during which
            the reference moves.
    """

    def __init__(
        self,
        amplitude: Sequence[float],
        phase: Sequence[float],
        offset: Sequence[float],
        frequency: float = 0.3,
        moving_intervals: Sequence[tuple[float, float]] = ((0.0, 12.0), (18.0, 24.0)),
    ):
        super().__init__()
        a = np.asarray(amplitude, dtype=float)
        b = np.asarray(phase, dtype=float)
        c = np.asarray(offset, dtype=float)
        if a.ndim != 1 or a.size == 0:
            raise ValueError(f"amplitude must be a non-empty vector, got {a.shape}")
        if b.shape != a.shape or c.shape != a.shape:
            raise ValueError(
                f"amplitude, phase and offset must have equal lengths; got "
                f"{a.shape}, {b.shape}, {c.shape}"
            )
        for name, v in (("amplitude", a), ("phase", b), ("offset", c)):
            if not np.all(np.isfinite(v)):
                raise ValueError(f"{name} has non-finite entries: {v}")
        if not (np.isfinite(frequency) and frequency > 0):
            raise ValueError(f"frequency must be finite and > 0, got {frequency}")
        intervals = np.asarray(moving_intervals, dtype=float).reshape(-1, 2)
        if (
            not np.all(np.isfinite(intervals))
            or np.any(intervals[:, 1] <= intervals[:, 0])
            or np.any(intervals[1:, 0] < intervals[:-1, 1])
            or np.any(intervals[:, 0] < 0)
        ):
            raise ValueError(
                "moving_intervals must be sorted, disjoint (start, end) pairs with "
                f"0 <= start < end; got {intervals.tolist()}"
            )
        self._a, self._b, self._c = a, b * np.pi, c
        self._omega = float(frequency)
        self._intervals = intervals
        self._interval_list = [(float(a), float(b)) for a, b in intervals]
        n = a.size
        self._n = n
        # The outputs depend on time only: cached until the time changes.
        time_only = {self.time_ticket()}
        self._desired_state = self.DeclareVectorOutputPort(
            "desired_state", BasicVector(2 * n), self._calc_state, time_only
        )
        self._desired_acceleration = self.DeclareVectorOutputPort(
            "desired_acceleration", BasicVector(n), self._calc_acceleration, time_only
        )
        self._desired_position = self.DeclareVectorOutputPort(
            "desired_position", BasicVector(n), self._calc_position, time_only
        )
        self._desired_velocity = self.DeclareVectorOutputPort(
            "desired_velocity", BasicVector(n), self._calc_velocity, time_only
        )

    # ------------------------------------------------------------------ numerics
    @property
    def moving_intervals(self) -> np.ndarray:
        """The (start, end) pairs (s) during which the reference moves."""
        return self._intervals.copy()

    @property
    def num_joints(self) -> int:
        """N, the number of joints of the reference."""
        return self._n

    def moving_reference(self, s: float) -> tuple[np.ndarray, np.ndarray]:
        """(q_d, qdot_d) while moving, at excitation time s = s(t) (rad, rad/s):
        a cos(omega s + b pi) + c and -a omega sin(omega s + b pi)."""
        phase = self._omega * s + self._b
        return self._a * np.cos(phase) + self._c, -self._a * self._omega * np.sin(phase)

    def excitation_time(self, t: float) -> tuple[float, float]:
        """(s(t), ds/dt): time spent moving up to t (s), and 1 if moving at t."""
        s = 0.0
        ds = 0.0
        for start, end in self._interval_list:
            if t >= end:
                s += end - start
            elif t >= start:
                s += t - start
                ds = 1.0
        return s, ds

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_d, qdot_d, qddot_d) at time t (rad, rad/s, rad/s^2)."""
        s, ds = self.excitation_time(t)
        phase = self._omega * s + self._b
        ac = self._a * np.cos(phase)
        q = ac + self._c
        qd = (-self._omega * ds) * self._a * np.sin(phase)
        qdd = (-(self._omega**2) * ds) * ac
        return q, qd, qdd

    # --------------------------------------------------------------- accessors
    def get_output_port_desired_state(self):
        return self._desired_state

    def get_output_port_desired_acceleration(self):
        return self._desired_acceleration

    def get_output_port_desired_position(self):
        return self._desired_position

    def get_output_port_desired_velocity(self):
        return self._desired_velocity

    # ---------------------------------------------------------------- outputs
    def _calc_state(self, context, output):
        q, qd, _ = self.evaluate(context.get_time())
        output.SetFromVector(np.concatenate([q, qd]))

    def _calc_acceleration(self, context, output):
        output.SetFromVector(self.evaluate(context.get_time())[2])

    def _calc_position(self, context, output):
        output.SetFromVector(self.evaluate(context.get_time())[0])

    def _calc_velocity(self, context, output):
        output.SetFromVector(self.evaluate(context.get_time())[1])


def interval_excitation_trajectory(
    source: IntervalExcitationSource, end_time: float, knot_spacing: float = 0.01
) -> PiecewisePolynomial:
    """The reference of ``source`` as a PiecewisePolynomial, for TrajectorySource.

    On each moving interval, a cubic Hermite spline through exact values and
    slopes at knots ``knot_spacing`` apart (error of q_d about
    a (omega dt)^4 / 384, 1e-13 rad for the paper at 10 ms; qdot_d about 1e-10
    rad/s); on each hold, a constant. The derivative jumps at the interval
    ends are kept (right-continuous, like ``source``). Drake's C++
    TrajectorySource then replaces a Python source evaluated at every step.

    Args:
        source: the exact reference.
        end_time: last time the trajectory must cover (s); it holds afterwards.
        knot_spacing: spacing of the spline knots (s), > 0.
    """
    if not (np.isfinite(knot_spacing) and knot_spacing > 0):
        raise ValueError(f"knot_spacing must be finite and > 0, got {knot_spacing}")
    if not (np.isfinite(end_time) and end_time > 0):
        raise ValueError(f"end_time must be finite and > 0, got {end_time}")
    edges = {0.0, float(end_time)}
    for a, b in source.moving_intervals:
        edges.update((float(a), float(b)))
    edges = sorted(e for e in edges if 0.0 <= e <= max(end_time, 0.0) + 1e-12)
    traj = None
    for t0, t1 in zip(edges[:-1], edges[1:], strict=True):
        mid = 0.5 * (t0 + t1)
        if source.excitation_time(mid)[1] > 0:
            n = max(2, int(np.ceil((t1 - t0) / knot_spacing)) + 1)
            breaks = np.linspace(t0, t1, n)
            q = np.empty((source.num_joints, n))
            qd = np.empty((source.num_joints, n))
            for k, t in enumerate(breaks):
                # Slopes from inside the interval (the right end is a hold).
                s, _ = source.excitation_time(t)
                q[:, k], qd[:, k] = source.moving_reference(s)
            piece = PiecewisePolynomial.CubicHermite(breaks, q, qd)
        else:
            q0 = source.evaluate(t0)[0]
            piece = PiecewisePolynomial.ZeroOrderHold(
                [t0, t1], np.column_stack([q0, q0])
            )
        if traj is None:
            traj = piece
        else:
            traj.ConcatenateInTime(piece)
    return traj
