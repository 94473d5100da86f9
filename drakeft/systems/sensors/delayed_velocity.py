"""A lag-free velocity for identification: a symmetric derivative stencil over
a window of positions, with the position and the torque delayed to the window's
centre.

Layer: systems. The update is drakeft.kernels.sensors.delayed_velocity_step.
"""

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from drakeft.kernels.sensors import delayed_velocity_step
from drakeft.systems.sensors.checks import (
    check_num_joints,
    check_steps,
    check_time_step,
)

__all__ = ["STENCILS", "DelayedVelocityEstimator", "derivative_stencil"]

#: Velocity schemes of DelayedVelocityEstimator (derivative_stencil).
STENCILS = ("central", "savitzky_golay")


def derivative_stencil(scheme: str, half_window: int, degree: int = 1) -> np.ndarray:
    r"""Weights w_-m..w_m (2m + 1) of a symmetric derivative stencil,
    qdot(t_k) ~ sum_j w_j q_k+j / h, for m = ``half_window`` >= 1 samples.

    - "central": w_-m = -1/(2m), w_m = 1/(2m) (else 0): the central
      difference (q_k+m - q_k-m)/(2 m h) over d = m h, exactly the mean of
      qdot over [t_k - d, t_k + d]. Truncation d^2/6 qdddot + O(d^4); white
      position noise of standard deviation s gives s / (sqrt(2) d).
    - "savitzky_golay": the slope at t_k of the least-squares polynomial of
      ``degree`` through the 2m + 1 samples (Savitzky and Golay 1964; degree
      2r has the slope of degree 2r - 1 on a symmetric window). Degree 1 (or 2):
      w_j = 3 j / (m (m + 1) (2m + 1)), truncation
      (3m^2 + 3m - 1)/(5 m^2) d^2/6 qdddot + O(d^4) (about d^2/10 qdddot), noise
      s sqrt(3 / (m (m + 1) (2m + 1))) / h: sqrt((m + 1)(2m + 1)/(6m)) times
      smaller than the central difference's over the same window. Degree 3
      (or 4): exact for cubics, truncation O(d^4), more noise.

    Every stencil is antisymmetric (w_-j = -w_j): sum w_j = 0 and
    sum j w_j = 1, so it is exact for a line and has no lag at t_k.
    """
    if scheme not in STENCILS:
        raise ValueError(f"scheme must be one of {STENCILS}, got {scheme!r}")
    m = check_steps("half_window", half_window)
    if m < 1:
        raise ValueError(f"half_window must be >= 1 sample, got {half_window}")
    if scheme == "central":
        w = np.zeros(2 * m + 1)
        w[0], w[-1] = -0.5 / m, 0.5 / m
        return w
    degree = check_steps("degree", degree)
    if not 1 <= degree <= 2 * m:
        raise ValueError(
            f"degree must be in 1..{2 * m} (2 half_window) for a window of "
            f"{2 * m + 1} samples, got {degree}"
        )
    j = np.arange(-m, m + 1, dtype=float) / m  # scaled: well conditioned
    A = np.vander(j, degree + 1, increasing=True)
    w = np.linalg.lstsq(A, np.eye(2 * m + 1), rcond=None)[0][1] / m
    w = 0.5 * (w - w[::-1])  # exactly antisymmetric
    return w


class DelayedVelocityEstimator(LeafSystem):
    r"""A lag-free velocity estimate for identification, at a delay of d + h.

    Identification does not need the present: it may run d = m h late
    (h = ``time_step``) and estimate the velocity at t - d from positions on
    both sides of it, with no filter lag. At every sample t_j = j h the block
    reads the position q_j and the torque u_j held over [t_j-1, t_j) (what an
    ``actuation`` port holds when a discrete update runs at t_j), and sets

        q_out = q_j-m,
        v_out = sum_{i=-m..m} w_i q_j-m+i / h     (derivative_stencil),
        u_out = u_j-m  (the torque held over [t_j-m-1, t_j-m)),

    the ring buffers of the last 2m + 1 positions and m + 1 torques being
    discrete state. The outputs depend on the state only, so a discrete block
    updating at t_j+1 reads (q, qdot) at t_k = t_j-m and the torque held over
    [t_k-1, t_k): exactly the (state at t_k, torque over the previous period)
    pairing of FilteredRegressor, for the sample k = j - m, read (m + 1) h
    late. The estimate's error at t_k is the stencil's truncation (O(d^2) for
    "central" and Savitzky-Golay degree 1, O(d^4) for degree 3) plus its gain
    on the position noise (quantization: s = delta / sqrt(12)); it has no lag.

    Start: the arm is taken to be at rest before the first sample: the first
    periodic update (at t = 0) fills both buffers with its reading (q_0, u_0);
    the initialization event does the same with the values its inputs have
    then (which, behind another discrete block such as a SampleDelay, are
    that block's defaults) so that the outputs are defined before t = 0.

    A non-finite position or torque is counted (``rejected_count``) and
    stored as NaN: every output whose window holds it is NaN (2m + 1 state
    samples, 1 torque sample), so the block downstream skips (and counts)
    exactly the samples it spoils instead of
    reading a held or shifted value.

    .. pydrake_system::

        name: DelayedVelocityEstimator
        input_ports:
        - position
        - torque
        output_ports:
        - estimated_state
        - torque
        - rejected_count

    Args:
        num_joints: N.
        time_step: h (s), > 0: the sampling (control) period.
        weights: w (2m + 1,), m >= 1, antisymmetric with sum j w_j = 1 (see
            derivative_stencil).
    """

    def __init__(self, num_joints: int, time_step: float, weights):
        super().__init__()
        n = check_num_joints(num_joints)
        w = np.asarray(weights, dtype=float)
        if w.ndim != 1 or w.size < 3 or w.size % 2 == 0:
            raise ValueError(
                f"weights must have 2m + 1 >= 3 entries, got shape {w.shape}"
            )
        m = (w.size - 1) // 2
        j = np.arange(-m, m + 1)
        if (
            not np.all(np.isfinite(w))
            or np.abs(w + w[::-1]).max() > 1e-12 * np.abs(w).max()
            or abs(j @ w - 1.0) > 1e-9
        ):
            raise ValueError(
                "weights must be a finite antisymmetric derivative stencil "
                f"(w_-j = -w_j, sum j w_j = 1), got {w.tolist()}"
            )
        self._n, self._m = n, m
        self._h = check_time_step(time_step)
        self._w = w.copy()
        self._wh = w / self._h
        self._position = self.DeclareVectorInputPort("position", n)
        self._torque_in = self.DeclareVectorInputPort("torque", n)
        # One group: [q_out; v_out (2N), u_out (N), rejected count (1),
        # history filled (1), positions (2m + 1 rows of N, oldest first),
        # torques (m + 1 rows)].
        self._o_filled = 3 * n + 1
        size = 3 * n + 2 + (2 * m + 1) * n + (m + 1) * n
        self._index = self.DeclareDiscreteState(size)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(self._h, 0.0, self._update)
        xd = {self.xd_ticket()}
        self._state = self.DeclareVectorOutputPort(
            "estimated_state",
            BasicVector(2 * n),
            lambda c, out: out.SetFromVector(self._x(c)[: 2 * n]),
            prerequisites_of_calc=xd,
        )
        self._torque = self.DeclareVectorOutputPort(
            "torque",
            BasicVector(n),
            lambda c, out: out.SetFromVector(self._x(c)[2 * n : 3 * n]),
            prerequisites_of_calc=xd,
        )
        self._rejected = self.DeclareVectorOutputPort(
            "rejected_count",
            BasicVector(1),
            lambda c, out: out.SetAtIndex(0, self._x(c)[3 * n]),
            prerequisites_of_calc=xd,
        )

    @property
    def time_step(self) -> float:
        return self._h

    @property
    def half_window(self) -> int:
        """m (samples): the stencil spans [t - m h, t + m h]."""
        return self._m

    @property
    def delay(self) -> float:
        """(m + 1) h (s): how late a block updating at t_j+1 reads sample t_j-m."""
        return (self._m + 1) * self._h

    @property
    def weights(self) -> np.ndarray:
        return self._w.copy()

    def get_input_port_position(self):
        return self._position

    def get_input_port_torque(self):
        return self._torque_in

    def get_output_port_estimated_state(self):
        return self._state

    def get_output_port_torque(self):
        return self._torque

    def get_output_port_rejected_count(self):
        return self._rejected

    def _x(self, context):
        return context.get_discrete_state(self._index).get_value()

    def _initialize(self, context, discrete_state):
        x = discrete_state.get_mutable_value(self._index)
        delayed_velocity_step(
            x,
            np.asarray(self._position.Eval(context), dtype=float),
            np.asarray(self._torque_in.Eval(context), dtype=float),
            self._wh,
            self._n,
            self._m,
            True,
        )
        return EventStatus.Succeeded()

    def _update(self, context, discrete_state):
        x = discrete_state.get_mutable_value(self._index)
        delayed_velocity_step(
            x,
            np.asarray(self._position.Eval(context), dtype=float),
            np.asarray(self._torque_in.Eval(context), dtype=float),
            self._wh,
            self._n,
            self._m,
            x[self._o_filled] == 0.0,
        )
        x[self._o_filled] = 1.0
        return EventStatus.Succeeded()
