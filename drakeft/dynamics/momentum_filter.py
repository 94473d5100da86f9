"""MomentumFilter: the momentum form filtered by 1/(l s + 1), sampled.

Layer: numerics. The compiled step is drakeft.kernels.momentum.
"""

from __future__ import annotations

import numpy as np

from drakeft.dynamics.dynamic import DynamicRegressor
from drakeft.dynamics.inertial import InertialRegressor
from drakeft.kernels.momentum import (
    MF_HEADER,
    MF_REJECTED,
    momentum_filter_packed,
    momentum_filter_state,
)

__all__ = ["MomentumFilter"]


class MomentumFilter:
    r"""The momentum form filtered by 1/(l s + 1), discretized for ZOH torque.

    Continuous form. Filter dp/dt = tau + Y_c Phi (p = Y_p Phi) through
    1/(l s + 1): with x_f the filtered x, s/(l s + 1) p = (p - p_f)/l, so

        tau_f = S_f Phi,   S_f = (Y_p - Y_p,f)/l - Y_c,f,

    exact from t_0 when p_f(t_0) = p(t_0) and tau_f(t_0) = Y_c,f(t_0) = 0. No
    acceleration appears anywhere.

    Discretization (samples t_k = t_0 + k h; the torque tau_k-1 is held over
    [t_k-1, t_k), as the plant's zero-order-hold actuation). Over one period the
    momentum balance is exact:

        p_k - p_k-1 = h tau_k-1 + int_{t_k-1}^{t_k} Y_c Phi dt.

    With a = exp(-h/l), c = (1 - a)/h and the third-order Adams-Moulton rule
    int ~ h/12 (5 Y_c,k + 8 Y_c,k-1 - Y_c,k-2) on the integral,

        tau_f,k = a tau_f,k-1 + (1 - a) tau_k-1                (exact ZOH filter)
        S_f,k   = a S_f,k-1 + c [(Y_p,k - Y_p,k-1)
                                 - h/12 (5 Y_c,k + 8 Y_c,k-1 - Y_c,k-2)],

    S_f,0 = 0, tau_f,0 = 0 and the trapezoidal rule h/2 (Y_c,1 + Y_c,0) on the
    first interval. tau_f is the continuous filter's output at t_k for the held
    torque; S_f is the same filter (pole a, gain c per unit momentum change)
    applied to the momentum increment: the discrete counterpart of
    (Y_p - Y_p,f)/l - Y_c,f. The residual e_k = S_f,k Phi - tau_f,k obeys
    e_k = a e_k-1 + c d_k with d_k = int Y_c Phi - rule = -h^4/24 d^3/dt^3 (Y_c Phi)
    + O(h^5) (and one h^3/12 term from the first interval, which decays as a^k), so

        |tau_f - S_f Phi| -> h^3/24 |d^3/dt^3 (C^T v - g - f(v))| + O(h^4),

    third order in h and independent of l (measured in tests/dynamics/test_dynamics.py:
    a smooth Coulomb term, tanh(v/0.05), makes the third derivative large at
    velocity reversals; the trapezoidal rule left 3e-6 there at 1 kHz).

    A sample with a non-finite q, v or tau is skipped: both S_f and tau_f only
    decay by a over the missing interval (the residual recursion is unchanged),
    the next good sample re-anchors (trapezoid again), and the skip is counted.

    State (``state_size``): [samples (0 before the anchor, 1 after it, 2 later),
    rejected, vec(S_f) (N x P row-major), tau_f (N), vec(E), vec(F)] with
    E = Y_p + 2h/3 Y_c - h/12 Y_c,prev and F = Y_c at the previous sample.

    Args:
        regressor: a DynamicRegressor (or an InertialRegressor: no joint terms).
        base_parameters: a BaseParameters of that regressor's Phi to filter the
            base columns only (S_f in base coordinates), or None.
        time_constant: l (s), >= 2 time_step.
        time_step: h (s), > 0: the sampling (control) period.
    """

    def __init__(
        self, regressor, base_parameters=None, *, time_constant: float, time_step: float
    ):
        if isinstance(regressor, InertialRegressor):
            regressor = DynamicRegressor(regressor)
        if not isinstance(regressor, DynamicRegressor):
            raise ValueError(
                "regressor must be a DynamicRegressor or InertialRegressor, got "
                f"{type(regressor).__name__}"
            )
        h = float(time_step)
        if not (np.isfinite(h) and h > 0):
            raise ValueError(f"time_step must be finite and > 0, got {time_step!r}")
        tc = float(time_constant)
        if not (np.isfinite(tc) and tc >= 2.0 * h):
            raise ValueError(
                f"time_constant must be >= 2 time_steps ({2 * h:g} s), got "
                f"{time_constant!r}"
            )
        self._model = regressor
        self._base = base_parameters
        n = regressor.num_joints
        if base_parameters is not None:
            if base_parameters.num_standard != regressor.num_parameters:
                raise ValueError(
                    f"base_parameters has {base_parameters.num_standard} standard "
                    f"parameters, the regressor {regressor.num_parameters}"
                )
            cols = np.asarray(base_parameters.column_indices, dtype=np.intp)
        else:
            cols = np.arange(regressor.num_parameters, dtype=np.intp)
        self._cols = np.ascontiguousarray(cols)
        p = cols.size
        self.num_outputs = n
        self.num_parameters = p
        self.time_constant = tc
        self.time_step = h
        a = np.exp(-h / tc)
        self._consts = np.array([a, (1.0 - a) / h, h])
        self.state_size = MF_HEADER + 3 * n * p + n
        self._R, self._Z = self._pack(regressor)

    @property
    def regressor_model(self) -> DynamicRegressor:
        return self._model

    def initial_state(self) -> np.ndarray:
        return np.zeros(self.state_size)

    def step(
        self, state: np.ndarray, q: np.ndarray, v: np.ndarray, tau_previous: np.ndarray
    ) -> int:
        """One sample (q_k, v_k) and the torque held since the previous sample, in
        place on ``state`` (C-contiguous float64 arrays; shapes not checked). The
        torque of the first sample is not used. Returns 0, or a nonzero code
        when the sample was skipped (1: q, 2: v, 3: tau not finite)."""
        return momentum_filter_packed(
            state, q, v, tau_previous, self._R, self._Z, self._cols
        )

    def step_state(self, state: np.ndarray, x: np.ndarray, tau_previous) -> int:
        """step with x = [q; v] (2N,) in one array (the LeafSystem's path)."""
        return momentum_filter_state(
            state, x, tau_previous, self._R, self._Z, self._cols
        )

    def _pack(self, model: DynamicRegressor):
        """R = [P_all, consts (3), jm (5), Cn, Y_p, Y_c] (real) and
        Z = [Wc, YWc, Sc, qc, zc, vc] (complex), with this filter's own scratch."""
        Cn, Wc, YWc, *_, jm = model.kernel_arguments()
        n, pa = model.num_joints, model.num_parameters
        R = np.concatenate(
            [[float(pa)], self._consts, jm, Cn.ravel(), np.zeros(2 * n * pa)]
        )
        Z = np.zeros(Wc.size + YWc.size + 10 * n * n + 3 * n, dtype=complex)
        return R, Z

    def regressor(self, state: np.ndarray) -> np.ndarray:
        """S_f (N x P), a view of ``state``."""
        n, p = self.num_outputs, self.num_parameters
        return state[MF_HEADER : MF_HEADER + n * p].reshape(n, p)

    def torque(self, state: np.ndarray) -> np.ndarray:
        """tau_f (N,), a view of ``state``."""
        o = MF_HEADER + self.num_outputs * self.num_parameters
        return state[o : o + self.num_outputs]

    def rejected(self, state: np.ndarray) -> int:
        return int(state[MF_REJECTED])

    def run(self, Q, V, Tau) -> tuple[np.ndarray, np.ndarray]:
        """Filter K samples from the initial state: Q, V (K, N) and Tau (K, N) with
        Tau[k] held over [t_k, t_k+1) (Tau[-1] unused). Returns S_f (K, N, P) and
        tau_f (K, N) at every sample."""
        r = self._model.inertial
        Q = r.check_batch("Q", Q, None)
        k = Q.shape[0]
        V = r.check_batch("V", V, k)
        Tau = r.check_batch("Tau", Tau, k)
        state = self.initial_state()
        Sf = np.empty((k, self.num_outputs, self.num_parameters))
        tf = np.empty((k, self.num_outputs))
        prev = np.zeros(self.num_outputs)
        for i in range(k):
            code = self.step(state, Q[i], V[i], prev)
            if code != 0:
                raise ValueError(f"sample {i} is not finite (code {code})")
            Sf[i] = self.regressor(state)
            tf[i] = self.torque(state)
            prev = Tau[i]
        return Sf, tf


# --------------------------------------------------------------------------------
# Base parameters (SVD-MR, eqs. 13-16)
