"""The adaptive finite-time controller (eqs. 25, 27, 29) as a plain class.

``AdaptiveFiniteTimeController`` runs the whole control step, (25), S_r, (29) and
(27), in one compiled kernel that writes into preallocated arrays: nothing is
allocated per call, and nothing of Drake's systems framework is involved, so it
can be called from a real robot's torque callback (libfranka, ur_rtde, the
Baxter SDK) as well as from the LeafSystem
``drakeft.systems.controllers.AdaptiveFiniteTimeController``, which wraps this
class (one implementation) and keeps Phi_hat and tau in its Context's discrete
state.

Error signals (25) with the sign of qdot_r corrected (NOTES.md):

    e_q = q - q_d,  qdot_r = qdot_d - lambda e_q,  qddot_r = qddot_d - lambda edot_q,
    e_s = qdot - qdot_r = edot_q + lambda e_q.

Two discretizations of (27), (29) with control period h
---------------------------------------------------------
``"explicit"`` (the paper reproduction's): at t_k,

    Phi_k+1 = prox_QB(Phi_k - h Gamma_d S_r^T e_s),                          (29)
    tau_k   = -K1 e_s + S_r Phi_k+1 + tau_r(e_s),                            (27)

where prox_QB(y) = QB + max(0, 1 - h Gamma_d/||y - QB||)(y - QB) is the implicit
(chattering-free) step of the leakage toward QB = Q B_c (drakeft.laws). Frozen
along the trajectory (M, S_r constant, C neglected), with dPhi = Phi_hat - Phi_r
and D = K1 (+ K2/epsilon inside the boundary layer) the error obeys

    e_k+1 = e_k + h M^-1 (-(D + h Gamma_d S_r S_r^T) e_k + S_r dPhi_k),
    dPhi_k+1 = dPhi_k - h Gamma_d S_r^T e_k.

Its damping is stable only while h lambda_max(M^-1 D) < 2, and the gradient
term closes an integral loop of "stiffness" Gamma_d S_r S_r^T through the
(light) wrist inertia: on Baxter with the paper's gains the sampled spectral
radius is 10.6 at 1 kHz (1.0 at 2 kHz).

``"sample_rate_aware"``: the damping (with the robust term's linear part) and
the gradient term act on *predicted* sliding errors instead of e_s at t_k, as
stable-PD control does for a PD law (Tan, Liu and Turk, 2011). Over one hold
interval the model of the error is, with inertia M_hat and the current
estimate (C neglected),

    M_hat (e_k+1 - e_s) = h (tau_k - S_r Phi_k).

The step is a Lie splitting of the backward-Euler step of that model into its
dissipative part and its adaptive part:

    (M_hat + h D_k) e_D = M_hat e_s                  damping, implicit
    (M_hat + h^2 Gamma_d S_r S_r^T) e_G = M_hat e_D  gradient, implicit given e_D
    Phi_k+1 = prox_QB(Phi_k - h Gamma_d S_r^T e_G),                          (29')
    tau_k   = -D_k e_D + S_r Phi_k+1,                                        (27')

where e_D is the error predicted after the damping torque -h D_k e_D alone and
e_G the one predicted after the gradient's torque change -h Gamma_d S_r S_r^T e_G
as well (M_hat e_s - h D e_D = M_hat e_D), so the gradient term of (29) is
applied implicitly, through its effect on the next torque. D_k = K1 + K2/rho_k
with rho_k = max(||e_s||, epsilon) (boundary layer) or ||e_s|| ("sign"), D_k =
K1 ("none"): the robust term is -K2 e_D/rho_k, its gain lagged by one step. S_r
and M_hat are evaluated at the middle of the hold interval, at
(q + h/2 qdot, qdot + h/2 qddot_r, qdot_r + h/2 qddot_r, qddot_r): the torque
is held over [t_k, t_k + h], and its model term is matched best there (on
Baxter at 1 kHz, 10-s runs: tracking RMSE 1.54e-5 rad with it, 2.19e-5 without,
against 1.03e-5 for the explicit law at 2 kHz).

Frozen along the trajectory (drakeft.laws.ft_sampled_closed_loop_matrix), with
P1 = (M_hat + h D)^-1 M_hat and P2 = (M_hat + h^2 Gamma_d S_r S_r^T)^-1 M_hat P1,

    e_k+1 = e_k + h M^-1 (-D P1 e_k - h Gamma_d S_r S_r^T P2 e_k + S_r dPhi_k),
    dPhi_k+1 = dPhi_k - h Gamma_d S_r^T P2 e_k.

For one joint (inertia M, gain k, regressor s, M_hat = r M, kappa = h k/M,
w = h^2 Gamma_d s^2/M) the Jury conditions are kappa P1 < 2 and
2 kappa P1 + w P2 < 4 with P1 = r/(r + kappa), P2 = P1 r/(r + w): they hold for
every h > 0 when r <= 1 (and r = 1 is exact), and for overestimates
r < 2 - kappa + sqrt(kappa^2 + 4) (at least 2); M_hat -> 0 removes all
feedback. On Baxter with the paper's gains and M_hat = M, the spectral radius
along the trajectory is 1 (to rounding; the unseen parameter directions) at
2 kHz, 1 kHz and 500 Hz, and 2.16 at 250 Hz. Measured in closed loop (30-s
runs from Phi_hat(0) = 0, benchmarks/rate_study.py): converged at 1 kHz
(relative error 7.2e-14, tracking RMSE 1.35e-5 rad); at 500 Hz only with
``nominal_parameters`` (the URDF's inertia for M_hat: 1.6e-13, 3.2e-5 rad); the
early transient, not the frozen loop, decides (docs/DEVELOPMENT.md).

The inertia model is M_hat = M(q; QB_k) + mu h diag(K1): the arm's mass
matrix for the parameter target QB = Q B_c (or for fixed ``nominal_parameters``,
e.g. the URDF's), computed in the kernel from the same Newton-Euler pass as S_r
(see ``inertia``), plus a floor mu h K1 (``inertia_floor`` = mu, 1/2 by default)
that keeps feedback while QB(0) = 0 carries no inertia. QB rather than Phi_hat:
Q B_c is the estimator's regularized least-squares solution, shrunk toward 0
while the data are poor, whereas Phi_hat is driven by the gradient term and
overshoots early (measured on Baxter, 10-s runs: at 1 kHz both converge, RMSE
1.540e-5 / 1.541e-5 rad; an earlier, coupled variant of this step diverged
within 0.5 s with M(q; Phi_hat) and converged with M(q; QB); neither source
is stable at 667 Hz or 500 Hz without a prior). If M(q; QB) + floor is not
positive definite (an early, poor target), the floor alone is used. With the floor alone
(r = mu kappa for one joint) the sufficient condition above holds while
h k/M < 4.8 for mu = 1/2, 2.4 times the explicit limit of 2.

Limits: M_hat -> infinity gives back the explicit scheme exactly (e_D = e_G =
e_s, and the mid-interval shift aside), and h -> 0 gives e_D, e_G = e_s + O(h)
and the regressor at the sample itself, i.e. the continuous-time laws (27),
(29); the floor vanishes with h as well.

Latency per call (benchmarks/bench_online.py, Baxter, 43 base parameters, the
2-core development VM shared with other jobs, load average 11-14; medians over
5 rounds of 5000 calls): explicit p50 5.1-5.2 us, p99 9-20 us;
sample-rate-aware p50 7.0-7.2 us, p99 16-27 us (8.9 us at p99 on the quiet
machine, load 1.2). The explicit step is one Newton-Euler pass (2.4 us) plus
O(N P) work; the sample-rate-aware step adds the mass matrix (O(N^2) spatial
products), S_r S_r^T (O(N^2 P)) and three 7 x 7 Cholesky factorizations. The
high percentiles above p99 (milliseconds) are preemption on the shared machine.

Layer: online. Imports no pydrake (drakeft.kernels, numpy): usable in a
robot's control callback without Drake. The compiled step is
drakeft.kernels.ft_control.ft_control_step.
"""

from __future__ import annotations

import math

import numpy as np

from drakeft.kernels.controllers import ROBUST_CODE, sliding_errors
from drakeft.kernels.ft_control import (
    G_EPS,
    G_FLOOR,
    G_GAMMA,
    G_IMPLICIT,
    G_LAMBDA,
    G_NOMINAL,
    G_ROBUST,
    G_SRA,
    NUM_SCALARS,
    ft_control_step,
)
from drakeft.kernels.mass_matrix import mass_matrix_kernel
from drakeft.kernels.slotine_li import slotine_li_kernel
from drakeft.online.controllers.checks import (
    check_regressor_and_base,
    check_scalar,
    check_vector,
)
from drakeft.online.controllers.robust import check_robust

__all__ = [
    "AdaptiveFiniteTimeController",
    "DISCRETIZATIONS",
    "LEAKAGE_SIGN",
    "LEAKAGE_STEPS",
]

LEAKAGE_STEPS = ("implicit", "explicit")
DISCRETIZATIONS = ("explicit", "sample_rate_aware")

#: Sign of the leakage of (29): +1 pulls Phi_hat toward Q B_c (derived from
#: Appendix B). The printed sign of (29) is -1; it pushes Phi_hat away (tests
#: pass -1 to check that they would catch it).
LEAKAGE_SIGN = 1.0

#: Names of the arguments that ft_control_step's codes 1-5 report as not finite.
INPUT_NAMES = ("q", "qdot", "qdot_r", "qddot_r", "parameter_target")


class AdaptiveFiniteTimeController:
    r"""The adaptive FT controller (27) with the FT adaptation law (29), no Drake.

        tau = -K1 e_s + S_r(qddot_r, qdot_r, qdot, q) Phi_hat_r + tau_r,   (27)
        tau_r = -K2 e_s / ||e_s||  (or its boundary-layer form),
        Phi_hat_r_dot = -Gamma_d (S_r^T e_s + (Phi_hat_r - QB)/||Phi_hat_r - QB||),
                                                                           (29)

    with the leakage sign that pulls Phi_hat_r toward QB = Q B_c (Appendix B),
    discretized "explicit"ly or "sample_rate_aware" (see the module docstring
    for the derivation). Two ways to call it:

    - ``torque(t, q, qdot, q_d, qdot_d, qddot_d, parameter_target=None)`` for a
      robot callback: keeps Phi_hat in this object, takes h = t - t_previous
      (``time_step`` on the first call or after ``reset``), returns tau (N m) as
      a view of an internal buffer that the next call overwrites;
    - ``step(x, xd, qddot_d, parameter_target, parameters, tau, h)``: the same
      law on caller-owned state (the LeafSystem's discrete state), in place.

    Per call: no allocation (inputs are copied into preallocated buffers); on
    Baxter with 43 parameters about 5 us (explicit) and 7 us
    (sample-rate-aware) at the median, p99 below 30 us on the shared VM (see
    the module docstring; benchmarks/bench_online.py prints the percentiles).
    The object holds scratch arrays (and shares the regressor's): use one
    object per thread.

    Args:
        regressor: drakeft.dynamics.InertialRegressor.
        base_parameters: drakeft.dynamics.BaseParameters, or None (all 10 N).
        K1: damping gains (N m s/rad), N positive numbers (or one).
        K2: robust-term gains (N m), N numbers >= 0.
        adaptation_gain: Gamma_d (parameter units per second), > 0.
        lambda_: lambda of (25) (1/s), > 0.
        time_step: nominal control period h (s), > 0.
        robust: "boundary_layer" (default), "sign" (literal) or "none".
        boundary_layer: epsilon (rad/s) of the boundary-layer robust term (the
            config's 0.5 by default).
        leakage: "implicit" (default) or "explicit" step of the leakage of (29).
        discretization: "explicit" (default) or "sample_rate_aware".
        inertia_floor: mu of the floor mu h diag(K1) added to M_hat (kg m^2 per
            (N m s/rad * s)), >= 0; sample-rate-aware only. Keep it with a
            nominal prior too: the frozen analysis with M_hat = M prefers none
            (at 500 Hz on Baxter stable for K1 up to 16x the paper's without
            it, 1.25x with it), but the 500 Hz runs with the URDF's inertia and
            Phi_hat(0) = 0 diverged without it and converged with it.
        nominal_parameters: fixed parameters (P,) for M_hat (e.g. the URDF's,
            projected on the base parameters); None uses the parameter target QB.
        initial_parameters: Phi_hat_r(0); zeros by default (Section V-B).
    """

    def __init__(
        self,
        regressor,
        base_parameters=None,
        *,
        K1,
        K2,
        adaptation_gain: float,
        lambda_: float,
        time_step: float = 1e-3,
        robust: str = "boundary_layer",
        boundary_layer: float = 0.5,
        leakage: str = "implicit",
        discretization: str = "explicit",
        inertia_floor: float = 0.5,
        nominal_parameters=None,
        initial_parameters=None,
    ):
        check_regressor_and_base(regressor, base_parameters)
        n = int(regressor.num_joints)
        p = int(base_parameters.num_base) if base_parameters is not None else 10 * n
        self._n, self._p = n, p
        self._regressor = regressor
        self._K1 = check_vector("K1", K1, n, positive=True)
        self._K2 = check_vector("K2", K2, n, positive=True, allow_zero=True)
        self._gamma = check_scalar("adaptation_gain (Gamma_d)", adaptation_gain)
        self._lambda = check_scalar("lambda", lambda_)
        self._h = check_scalar("time_step", time_step)
        check_robust(robust)
        if leakage not in LEAKAGE_STEPS:
            raise ValueError(f"leakage must be one of {LEAKAGE_STEPS}, got {leakage!r}")
        if discretization not in DISCRETIZATIONS:
            raise ValueError(
                f"discretization must be one of {DISCRETIZATIONS}, got "
                f"{discretization!r}"
            )
        eps = (
            check_scalar("boundary_layer", boundary_layer)
            if robust == "boundary_layer"
            else float(boundary_layer)
        )
        mu = check_scalar("inertia_floor", inertia_floor, allow_zero=True)
        if (
            discretization == "sample_rate_aware"
            and mu == 0.0
            and (nominal_parameters is None)
        ):
            raise ValueError(
                "inertia_floor must be > 0 when M_hat comes from the target (Q B_c = 0 "
                "would give M_hat = 0 and no feedback)"
            )
        self._robust, self._leakage, self._discretization = (
            robust,
            leakage,
            discretization,
        )
        nominal = (
            np.zeros(0)
            if nominal_parameters is None
            else check_vector(
                "nominal_parameters", nominal_parameters, p, positive=False
            )
        )
        self._phi0 = (
            np.zeros(p)
            if initial_parameters is None
            else check_vector(
                "initial_parameters", initial_parameters, p, positive=False
            )
        )
        scalars = np.zeros(NUM_SCALARS)
        scalars[G_LAMBDA] = self._lambda
        scalars[G_GAMMA] = self._gamma
        scalars[G_EPS] = eps
        scalars[G_ROBUST] = ROBUST_CODE[robust]
        scalars[G_IMPLICIT] = 1.0 if leakage == "implicit" else 0.0
        scalars[G_SRA] = 1.0 if discretization == "sample_rate_aware" else 0.0
        scalars[G_FLOOR] = mu
        scalars[G_NOMINAL] = 1.0 if nominal.size else 0.0
        self._gains = np.concatenate([self._K1, self._K2, scalars, nominal])
        self._gains.setflags(write=False)
        cols = (
            np.asarray(base_parameters.column_indices, dtype=np.intp)
            if base_parameters is not None
            else np.arange(10 * n, dtype=np.intp)
        )
        self._cols = np.ascontiguousarray(cols)
        C, W, YW = regressor.kernel_arguments()
        self._C, self._W, self._YW = C, W, YW
        self._S = np.empty((n, 10 * n))
        self._work = np.zeros(9 * n + p + 10 * n)
        self._mats = np.zeros((2, n, n))
        self._d = np.zeros((n, 6))
        # torque()'s own state and input buffers
        self._phi = self._phi0.copy()
        self._tau = np.zeros(n)
        self._qb = self._phi0.copy()
        self._x = np.zeros(2 * n)
        self._xd = np.zeros(2 * n)
        self._qdd = np.zeros(n)
        self._t_last = None
        self.floor_fallbacks = 0
        self._warm_up()

    # ---- description -------------------------------------------------------------

    @property
    def num_joints(self) -> int:
        return self._n

    @property
    def num_parameters(self) -> int:
        """P, the size of Phi_hat and of the parameter target."""
        return self._p

    @property
    def time_step(self) -> float:
        return self._h

    @property
    def discretization(self) -> str:
        return self._discretization

    @property
    def initial_parameters(self) -> np.ndarray:
        return self._phi0.copy()

    # ---- the law ---------------------------------------------------------------

    def step(self, x, xd, qddot_d, parameter_target, parameters, tau, h=None) -> int:
        """One control step on caller-owned state, in place.

        Args:
            x: [q; qdot] (rad, rad/s), (2N,) contiguous float64.
            xd: [q_d; qdot_d] (rad, rad/s), (2N,).
            qddot_d: (rad/s^2), (N,).
            parameter_target: Q B_c from the estimator, (P,).
            parameters: Phi_hat_k on entry, Phi_hat_k+1 on exit, (P,), writable.
            tau: receives tau_k (N m), (N,), writable.
            h: step (s); ``time_step`` if None.

        Returns 0, or -1 when the sample-rate-aware step fell back to the floor
        inertia (M(q; QB) + floor not positive definite).

        Raises:
            ValueError: a non-finite input (nothing is written then).
        """
        code = self._kernel(x, xd, qddot_d, parameter_target, parameters, tau, h)
        if code > 0:
            self.raise_not_finite(code, x, xd, qddot_d)
        return code

    def kernel_constants(self, h=None, sign=LEAKAGE_SIGN) -> tuple:
        """The arguments of ft_control_step between its inputs (x, xd, qdd_d,
        qb) and its state (phi, tau): gains, step h, columns, leakage sign,
        chain data and workspaces (bind them once on a hot path)."""
        return (
            self._gains, self._h if h is None else h, self._cols, sign, self._C,
            self._W, self._YW, self._S, self._work, self._mats, self._d,
        )  # fmt: skip

    def _kernel(self, x, xd, qdd_d, qb, phi, tau, h=None, sign=LEAKAGE_SIGN) -> int:
        """The kernel call (no checks); returns its code (see ft_control_step)."""
        code = ft_control_step(
            x, xd, qdd_d, qb, *self.kernel_constants(h, sign), phi, tau
        )
        if code < 0:
            self.floor_fallbacks += 1
        return code

    def torque(
        self, t: float, q, qdot, q_d, qdot_d, qddot_d, parameter_target=None
    ) -> np.ndarray:
        """tau (N m) at time t (s) for a robot callback; advances Phi_hat.

        q, qdot, q_d, qdot_d, qddot_d: (N,) in rad, rad/s, rad/s^2.
        parameter_target: Q B_c (P,) from the estimator; None keeps the last one
        given (initially Phi_hat(0)). h = t - t_previous, ``time_step`` on the
        first call. Returns a view of an internal buffer (copy it to keep it).

        Raises:
            ValueError: t not after the previous call's, or a non-finite input.
        """
        n = self._n
        t = float(t)
        if self._t_last is None:
            h = self._h
        else:
            h = t - self._t_last
            if not (h > 0.0 and math.isfinite(h)):
                raise ValueError(
                    f"t must increase between calls: got {t} after {self._t_last}"
                )
        x, xd = self._x, self._xd
        x[:n] = q
        x[n:] = qdot
        xd[:n] = q_d
        xd[n:] = qdot_d
        self._qdd[:] = qddot_d
        if parameter_target is not None:
            self._qb[:] = parameter_target
        self.step(x, xd, self._qdd, self._qb, self._phi, self._tau, h)
        self._t_last = t
        return self._tau

    def estimate(self) -> np.ndarray:
        """Phi_hat (P,) of ``torque``'s internal state (a view)."""
        return self._phi

    def reset(self, parameters=None) -> None:
        """Restarts ``torque``'s clock; Phi_hat <- parameters (or Phi_hat(0))."""
        self._t_last = None
        self._phi[:] = self._phi0 if parameters is None else parameters
        self._qb[:] = self._phi
        self._tau[:] = 0.0

    def errors(self, q, v, q_d, v_d, qdd_d):
        """(e_q, qdot_r, qddot_r, e_s) of eq. (25), corrected sign."""
        n = self._n
        v_r, vdot_r, e_s = np.empty(n), np.empty(n), np.empty(n)
        args = (np.ascontiguousarray(a, dtype=float) for a in (q, v, q_d, v_d, qdd_d))
        sliding_errors(*args, self._lambda, v_r, vdot_r, e_s)
        return np.asarray(q) - np.asarray(q_d), v_r, vdot_r, e_s

    def inertia(self, q, parameters=None) -> np.ndarray:
        """M(q; Phi) (N x N, kg m^2) for parameters Phi in this controller's
        coordinates (Phi_hat of ``torque`` if None), by mass_matrix_kernel."""
        q = np.ascontiguousarray(q, dtype=float)
        if q.shape != (self._n,) or not np.all(np.isfinite(q)):
            raise ValueError(f"q must be {self._n} finite numbers, got {q}")
        phi = self._phi if parameters is None else parameters
        phi_std = np.zeros(10 * self._n)
        phi_std[self._cols] = phi
        z = np.zeros(self._n)
        slotine_li_kernel(q, z, z, z, self._C, self._S, self._W, self._YW)
        out = np.empty((self._n, self._n))
        mass_matrix_kernel(self._C, self._W, phi_std, np.zeros((self._n, 6)), out)
        return out

    # ---- internals ---------------------------------------------------------------

    def raise_not_finite(self, code, x, xd, qdd_d):
        n = self._n
        if code == 5:
            raise ValueError("parameter_target must be finite")
        _, v_r, vdot_r, _ = self.errors(x[:n], x[n:], xd[:n], xd[n:], qdd_d)
        value = (x[:n], x[n:], v_r, vdot_r)[code - 1]
        raise ValueError(f"{INPUT_NAMES[code - 1]} must be finite, got {value}")

    def _warm_up(self) -> None:
        """Compiles (or loads from numba's cache) the kernel for writable and
        read-only inputs (Drake's port values are read-only), so that the first
        call in a control loop or a timed simulation does not pay for it."""
        n, p = self._n, self._p
        for ro in (False, True):
            z = np.zeros(2 * n)
            qdd, qb = np.zeros(n), self._phi0.copy()
            if ro:
                for a in (z, qdd, qb):
                    a.setflags(write=False)
            self._kernel(z, z, qdd, qb, np.zeros(p), np.zeros(n))
        self.floor_fallbacks = 0
