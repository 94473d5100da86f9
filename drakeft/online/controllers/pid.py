"""A discrete PID joint controller (the paper's PID baseline), as a plain class.

Layer: online. Imports numpy only (no pydrake).
"""

from __future__ import annotations

import numpy as np

from drakeft.online.controllers.checks import check_scalar, check_vector

__all__ = ["PidBaseline"]


class PidBaseline:
    r"""A discrete PID joint controller, no Drake.

        tau = -Kp e_q - Ki int e_q dt - Kd edot_q,   e_q = q - q_d,

    with the integral accumulated by the rectangle rule at the control period:
    ``step(q, qdot, q_d, qdot_d, integral)`` returns (tau_k, integral_k+1 =
    integral_k + h e_q). drakeft.systems.controllers.PidBaseline wraps it.

    Args:
        kp: proportional gains (N m/rad), > 0.
        ki: integral gains (N m/(rad s)), >= 0.
        kd: derivative gains (N m s/rad), > 0.
        time_step: h (s), > 0.
    """

    def __init__(self, *, kp, ki, kd, time_step: float = 1e-3):
        kp = np.atleast_1d(check_vector("kp", kp, np.size(kp), positive=True))
        n = kp.shape[0]
        if kp.ndim != 1 or n < 1:
            raise ValueError(f"kp must list >= 1 joint's gain, got shape {kp.shape}")
        self._n = n
        self._kp = check_vector("kp", kp, n, positive=True)
        self._ki = check_vector("ki", ki, n, positive=True, allow_zero=True)
        self._kd = check_vector("kd", kd, n, positive=True)
        self._h = check_scalar("time_step", time_step)

    @property
    def num_joints(self) -> int:
        return self._n

    @property
    def time_step(self) -> float:
        return self._h

    def step(self, q, v, q_d, v_d, integral):
        """(tau_k (N m), integral_k+1 (rad s)) for the inputs at t_k."""
        e_q = q - q_d
        tau = -self._kp * e_q - self._ki * integral - self._kd * (v - v_d)
        return tau, integral + self._h * e_q
