"""The Slotine-Li feedback (27) that the gradient-type adaptive laws share.

    tau = -K1 e_s + S_r(qddot_r, qdot_r, qdot, q) Phi_hat + tau_r,        (27)

with e_s, qdot_r, qddot_r of eq. (25) (the sign of qdot_r corrected, NOTES.md):

    e_q = q - q_d,  qdot_r = qdot_d - lambda e_q,  qddot_r = qddot_d - lambda edot_q,
    e_s = qdot - qdot_r = edot_q + lambda e_q.

``RegressorLaw`` holds the gains and the regressor; a subclass gives the
adaptation Phi_hat_k -> Phi_hat_k+1 (``adapt``), and ``step`` runs one control
period: the estimate is advanced with the inputs at t_k, then tau_k is computed
with Phi_hat_k+1 (see drakeft.systems.controllers).

Layer: online. Imports numpy and drakeft.kernels only (no pydrake): the
regressor object is passed in (a drakeft.dynamics.InertialRegressor).
"""

from __future__ import annotations

import time

import numpy as np

from drakeft.kernels.controllers import (
    ROBUST_CODE,
    leakage_step_kernel,
    robust_torque,
    sliding_errors,
)
from drakeft.online.controllers.checks import (
    check_initial_parameters,
    check_regressor_and_base,
    check_scalar,
    check_vector,
)
from drakeft.online.controllers.robust import check_robust

__all__ = ["RegressorLaw", "warm_up_kernels"]


def _readonly(a):
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def warm_up_kernels(n: int, p: int) -> None:
    """Compiles (or loads from numba's cache) the kernels for the argument types
    the update sees (state vectors from Drake are read-only), so that the first
    control step does not pay for it inside a timed simulation."""
    z, S = np.zeros(n), np.zeros((n, 10 * n))
    cols = np.arange(p, dtype=np.intp)
    for phi in (np.zeros(p), _readonly(np.zeros(p))):
        leakage_step_kernel(phi, S, cols, z, np.zeros(p), 1e-3, True, 1.0, np.empty(p))
        robust_torque(z, z, S[:, :p].copy(), phi, z, 2, 1.0, np.empty(n))
    sliding_errors(z, z, z, z, z, 1.0, np.empty(n), np.empty(n), np.empty(n))


class RegressorLaw:
    """tau = -K1 e_s + S_r Phi_hat + tau_r (27) around an adaptation law.

    ``timing["regressor"]`` accumulates the wall time (s) of the regressor
    calls (a LeafSystem wrapper may replace the dict by its own).

    Args:
        regressor: drakeft.dynamics.InertialRegressor (``slotine_li``).
        base_parameters: drakeft.dynamics.BaseParameters, or None (all 10 N).
        K1: damping gains (N m s/rad), N positive numbers (or one).
        K2: robust-term gains (N m), N numbers >= 0.
        lambda_: lambda of (25) (1/s), > 0.
        time_step: control period h (s), > 0.
        robust: "sign", "boundary_layer" or "none" (see robust_term).
        boundary_layer: epsilon (rad/s) of the boundary-layer robust term.
        initial_parameters: Phi_hat(0); zeros by default.
    """

    def __init__(
        self,
        regressor,
        base_parameters,
        *,
        K1,
        K2,
        lambda_,
        time_step,
        robust: str,
        boundary_layer: float,
        initial_parameters=None,
    ):
        check_regressor_and_base(regressor, base_parameters)
        n = int(regressor.num_joints)
        p = int(base_parameters.num_base) if base_parameters is not None else 10 * n
        self._n, self._p = n, p
        self._regressor = regressor
        self._base = base_parameters
        self._columns = (
            np.asarray(base_parameters.column_indices, dtype=np.intp)
            if base_parameters is not None
            else None
        )
        self._S_full = np.empty((n, 10 * n))
        self._cols = (
            self._columns if self._columns is not None else np.arange(10 * n)
        ).astype(np.intp)
        self._K1 = check_vector("K1", K1, n, positive=True)
        self._K2 = check_vector("K2", K2, n, positive=True, allow_zero=True)
        self._lambda = check_scalar("lambda", lambda_)
        check_robust(robust)
        self._robust = robust
        self._robust_code = ROBUST_CODE[robust]
        self._boundary_layer = (
            check_scalar("boundary_layer", boundary_layer)
            if robust == "boundary_layer"
            else float(boundary_layer)
        )
        self._h = check_scalar("time_step", time_step)
        self._phi0 = check_initial_parameters(initial_parameters, p)
        self.timing = {"regressor": 0.0}
        warm_up_kernels(n, p)

    # ---- description -------------------------------------------------------------

    @property
    def num_joints(self) -> int:
        return self._n

    @property
    def num_parameters(self) -> int:
        """P, the size of Phi_hat."""
        return self._p

    @property
    def time_step(self) -> float:
        return self._h

    @property
    def initial_parameters(self) -> np.ndarray:
        return self._phi0.copy()

    # ---- the law ---------------------------------------------------------------

    def errors(self, q, v, q_d, v_d, qdd_d):
        """Returns (e_q, qdot_r, qddot_r, e_s) of eq. (25), corrected sign."""
        n = self._n
        v_r, vdot_r, e_s = np.empty(n), np.empty(n), np.empty(n)
        sliding_errors(
            *(np.ascontiguousarray(x, dtype=float) for x in (q, v, q_d, v_d, qdd_d)),
            self._lambda,
            v_r,
            vdot_r,
            e_s,
        )
        return np.asarray(q) - np.asarray(q_d), v_r, vdot_r, e_s

    def slotine_li_regressor(self, q, v, v_r, vdot_r) -> np.ndarray:
        """S_r(qddot_r, qdot_r, qdot, q) (N x P) in this law's parameters."""
        t1 = time.perf_counter()
        S = self._regressor.slotine_li_unchecked(
            np.ascontiguousarray(q, dtype=float),
            np.ascontiguousarray(v, dtype=float),
            np.ascontiguousarray(v_r, dtype=float),
            np.ascontiguousarray(vdot_r, dtype=float),
            self._S_full,
        )
        self.timing["regressor"] += time.perf_counter() - t1
        if self._columns is not None:
            return np.ascontiguousarray(S[:, self._columns])
        return S.copy()

    def feedback(self, e_s, S_r, phi) -> np.ndarray:
        """tau (N m) of (27) for the sliding error e_s, S_r and Phi_hat."""
        tau = np.empty(self._n)
        robust_torque(
            self._K1,
            e_s,
            S_r,
            np.ascontiguousarray(phi),
            self._K2,
            self._robust_code,
            self._boundary_layer,
            tau,
        )
        return tau

    def adapt(self, S_r, e_s, phi, *law_inputs) -> np.ndarray:
        """Phi_hat_k+1 from Phi_hat_k = ``phi`` (a subclass's law)."""
        raise NotImplementedError

    def step(self, q, v, q_d, v_d, qdd_d, phi, *law_inputs):
        """One control period: returns (tau_k, Phi_hat_k+1) for the inputs at
        t_k (rad, rad/s, rad/s^2) and Phi_hat_k = ``phi`` (not modified);
        ``law_inputs`` are the adaptation's own (see the subclass)."""
        _, v_r, vdot_r, e_s = self.errors(q, v, q_d, v_d, qdd_d)
        S_r = self.slotine_li_regressor(q, v, v_r, vdot_r)
        phi_next = self.adapt(S_r, e_s, phi, *law_inputs)
        return self.feedback(e_s, S_r, phi_next), phi_next
