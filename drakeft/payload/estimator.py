"""Payload identification from the end link's regressor columns (issue 23, item 1).

Layer: numerics (imports drakeft.dynamics and drakeft.online; no systems).

The arm's model is known: Phi_arm, its 10 N standard parameters without the
payload (the URDF's, or an identified_robot.yaml's). A payload rigidly held by
the last link adds its 10 parameters phi_p to the last link's, so with the
acceleration-free filtered regressor S_f and torque tau_f of
drakeft.dynamics.MomentumFilter (tau_f = S_f Phi, exactly, for the held torque)

    y = tau_f - S_f Phi_arm = S_f,N phi_p,

with S_f,N the last link's 10 columns: the known arm is moved to the measured
side and only 10 parameters are estimated. phi_p is in the last link's body
frame B (inertia about Bo); the vendors' form (mass, centre of mass in the
flange frame F, 3 x 3 inertia about the centre of mass in F) is
``payload_from_parameters``, with the flange pose X_BF.

The law (``PayloadEstimator``):

``finite_time``: the FT estimator of eqs. (13), (17)-(23) with forgetting
  (drakeft.online.FiniteTimeEstimator) on (S_f,N, y): U = int e^-delta(t-r)
  S^T S, b = int e^-delta(t-r) S^T y, phi_hat = (e^-delta t eta 1 + U)^-1 b; it
  forgets a payload that was swapped with the time constant 1/delta. With
  ``consistent=True`` the output is projected on the pseudo-inertia cone
  {P >= 0}: the nearest point in the metric of the FT information U
  (``project_to_cone_weighted``; a released payload, P = 0, is on the cone).
  The Frobenius projection (``project_to_cone``, negative eigenvalues set to
  0) biased the inertia along well informed directions, and the controller
  carried that bias into the wrist (docs/payload.md). Options (on in the
  experiment's defaults, off in this class's): ``prior_radius``, an inertia
  prior weighed by the fit's own residual variance (drakeft.payload.prior),
  and ``change_threshold``, payload-change detection that restarts the
  momentum filter and discounts the old information.

Class defaults delta = 8/s, l = 5 ms (exact plant velocity): on Panda and
Baxter with 0.05 N m torque noise, mass within 2 % 0.46-0.70 s and centre of
mass within 5 mm 0.8-1.6 s after a pick-up or swap
(tests/payload/test_payload.py asserts the 2-s bounds on Baxter). With encoder
velocities the experiment's defaults are delta = 6/s, l = 100 ms, with the prior
and the change detection
(drakeft.payload.config.PayloadFiniteTime; benchmarks/payload_table.py).

``natural``: the natural law driven by the same information: the gradient
  of J = (phi - x)^T A (phi - x) / 2, with x, A the FT fit's estimate and
  information (the MAP's with the inertia prior), taken in the log-det metric
  of the pseudo-inertia: B = dual(A (phi_hat - x)), P_hat+ = the exponential
  step of dP/dt = -c P B P, positive definite at every step by construction.
  Step rules (``natural_step``): "fixed", c = h / gamma (the first version);
  "steepest", c the minimizer of J along the tangent, c = <B, P B P> / d^T A
  d (d the parameters of P B P), capped so that no eigenvalue of P changes by
  more than a factor e^``natural_max_log`` (0.1), ``natural_iterations``
  steps per sample (the experiment: 2). On a detected change P restarts from
  ``natural_guess``. Why the fixed gain was slow (docs/payload.md): the
  rate is P B P, quadratic in P, so (1) the first guess, 0.1 kg in a 10-cm
  cube at the link origin, moved its centre of mass at the rate of its own
  small second moment (Panda: the centre of mass still 26 cm off 2.5 s after
  the pick-up); (2) the FT fit's minimizer is off the cone on most samples
  (its Sigma_c is below the noise), so without the prior the flow drove P
  towards the boundary, where its rate vanishes; (3) one gamma cannot suit
  the mass (rate ~ m^2 A) and the inertia (rate ~ lambda(Sigma)^2 A, 1e-6
  of it), while the line-search step adapts c to the current P and A.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from drakeft.dynamics import MomentumFilter
from drakeft.online.estimators import FiniteTimeEstimator
from drakeft.online.natural import (
    NaturalAdaptiveLaw,
    phi_from_pseudo_inertia,
    regressor_dual,
)
from drakeft.payload.cone import (
    project_to_cone,
    project_to_cone_weighted,
    weighted_projection,
    weighted_projection_reference,
)
from drakeft.payload.parameters import (
    check_payload,
    inertia_matrix,
    numbers,
    payload_from_parameters,
    payload_parameters,
)
from drakeft.payload.prior import GATE, INERTIA, inertia_prior

__all__ = [
    "LAWS",
    "PayloadEstimator",
    "check_payload",
    "inertia_matrix",
    "payload_from_parameters",
    "payload_parameters",
    "project_to_cone",
    "project_to_cone_weighted",
    "weighted_projection",
    "weighted_projection_reference",
]

LAWS = ("finite_time", "natural")
NATURAL_STEPS = ("fixed", "steepest")
#: the natural law's default initial mass (kg)
NATURAL_MASS = 0.5


def natural_guess(flange=None, radius: float = 0.0, mass: float = NATURAL_MASS):
    """The natural law's default initial (and reset) guess: ``mass`` kg at the
    flange origin with the inertia of the inertia prior's body
    (``inertia_prior``: the uniform cube inscribed in the ball of ``radius``
    about the centre of mass; ``radius`` 0: of 0.1 m). Its rate in the
    log-det metric scales with P^2, so the guess's extent sets how fast the
    centre of mass can move: a small body far from the payload's centre of
    mass (the first default, a 10-cm cube of 0.1 kg at the link origin)
    left the centre of mass where it was (docs/payload.md)."""
    X = flange if flange is not None else (np.eye(3), np.zeros(3))
    r = float(radius) if radius > 0 else 0.1
    return payload_parameters(mass, np.zeros(3), (2 * mass * r * r / 9) * np.eye(3), X)


class PayloadEstimator:
    """The payload's 10 parameters, sample by sample, from (q, qdot, tau).

    Args:
        regressor: drakeft.dynamics.InertialRegressor of the arm (N links); the
            payload rides on the last link.
        arm_parameters: Phi_arm (10 N), the known arm without the payload.
        time_step: h (s), the sampling period.
        time_constant: l (s) of the momentum filter, >= 2 h.
        forgetting: delta (1/s) of the FT estimator, > 0.
        initial_information: eta of Q0 = eta 1, > 0.
        law: "finite_time", or "natural": the natural law's exponential step
            on the payload's pseudo-inertia P, dP/dt = -c P B P with B =
            dual(A (phi_hat - x)) (the FT fit's gradient, the prior's with
            ``prior_radius``); P stays positive definite at every step.
        consistent: project the FT estimate on the pseudo-inertia cone, in the
            metric of the FT information U (``project_to_cone_weighted``).
        adaptation_gain: gamma > 0 of the natural law.
        initial_payload: phi_p(0) of the natural law (10), positive definite,
            also its restart after a detected change; default
            ``natural_guess(flange, prior_radius)``.
        natural_step: "fixed" (c = h / gamma) or "steepest" (see the module
            docstring), with ``natural_iterations`` steps per sample and the
            eigenvalue cap ``natural_max_log``.
        prior_radius: r (m) >= 0; > 0: the FT estimate's inertia about the
            centre of mass is weighed against ``inertia_prior`` (a body within
            r of its centre of mass) by the fit's residual variance
            (``_with_prior``), and the cone projection uses that MAP's
            information. 0: off.
        change_threshold: kappa >= 0; > 0: a payload change is detected when
            ``change_samples`` successive samples have a residual against the
            current estimate above kappa times the fit's residual RMS of l
            ago (``_detect``); the momentum filter then restarts and the FT
            information is multiplied by ``change_discount``. 0: off.
    """

    def __init__(
        self,
        regressor,
        arm_parameters,
        *,
        time_step: float,
        time_constant: float = 0.005,
        forgetting: float = 8.0,
        initial_information: float = 1e-3,
        law: str = "finite_time",
        consistent: bool = True,
        adaptation_gain: float = 1.0,
        initial_payload=None,
        flange=None,
        prior_radius: float = 0.0,
        change_threshold: float = 0.0,
        change_samples: int = 5,
        change_discount: float = 1e-3,
        natural_step: str = "fixed",
        natural_iterations: int = 1,
        natural_max_log: float = 0.1,
    ):
        if law not in LAWS:
            raise ValueError(f"law must be one of {LAWS}, got {law!r}")
        n = int(regressor.num_joints)
        self._n = n
        self._arm = numbers("arm_parameters", arm_parameters, 10 * n)
        self._filter = MomentumFilter(
            regressor, time_constant=time_constant, time_step=time_step
        )
        self._fstate = self._filter.initial_state()
        self._ft = FiniteTimeEstimator(
            10, n, forgetting=forgetting, initial_information=initial_information
        )
        self._ftstate = self._ft.initial_state()
        self.h = float(time_step)
        self.law = law
        self.consistent = bool(consistent)
        self._S = np.zeros((n, 10))
        self._y = np.zeros(n)
        #: samples whose FT estimate was projected on the cone
        self.projected = 0
        self._estimate = np.zeros(10)
        #: Gauss-Newton iterations of the projection per sample (warm-started
        #: from the previous sample's factor).
        self.projection_iterations = 8
        self._factor = None
        self.prior_radius = float(prior_radius)
        if not (math.isfinite(self.prior_radius) and self.prior_radius >= 0):
            raise ValueError(f"prior_radius must be >= 0 m, got {prior_radius!r}")
        self._l = float(time_constant)
        #: [int e^-delta(t-r) |y|^2, int e^-delta(t-r) N]: with U and b, the
        #: FT fit's weighted residual and its weight (``residual_variance``)
        self._yy = np.zeros(2)
        self._decay = math.exp(-float(forgetting) * self.h)
        #: the prior's weight lambda of the last sample (0: no prior)
        self.prior_weight = 0.0
        self.change_threshold = float(change_threshold)
        self.change_samples = int(change_samples)
        self.change_discount = float(change_discount)
        #: sample times (in samples since the start) of detected changes
        self.changes: list[int] = []
        self._count = 0
        self._k = 0
        # the start counts as a change: the fit's residual variance needs 3 l of
        # data before it is a reference (a detection at 0.126 s, the arm at
        # rest with no payload, on both pick-and-place runs otherwise)
        self._last_change = 0
        self._vars = deque(maxlen=max(1, int(round(time_constant / time_step))) + 1)
        self._natural = None
        self.natural_step = natural_step
        self.natural_iterations = int(natural_iterations)
        self.natural_max_log = float(natural_max_log)
        if natural_step not in NATURAL_STEPS:
            raise ValueError(
                f"natural_step must be one of {NATURAL_STEPS}, got {natural_step!r}"
            )
        if law == "natural":
            self._natural = NaturalAdaptiveLaw(1, adaptation_gain)
            if initial_payload is None:
                initial_payload = natural_guess(flange, self.prior_radius)
            self._P = self._natural.initial_state(initial_payload)
            self._P0 = self._P.copy()
            self._estimate[:] = phi_from_pseudo_inertia(self._P[0])
            self._grad = np.zeros(10)

    def update(self, q, v, tau_previous) -> np.ndarray:
        """One sample: q, v (N,) and the torque (N m) held since the previous
        sample (measured). Returns phi_p_hat (10,) (a view; copy to keep)."""
        q = np.ascontiguousarray(q, float)
        v = np.ascontiguousarray(v, float)
        tau = np.ascontiguousarray(tau_previous, float)
        code = self._filter.step(self._fstate, q, v, tau)
        if code != 0 or self._fstate[0] < 2:
            return self._estimate
        Sf = self._filter.regressor(self._fstate)
        self._S[:] = Sf[:, 10 * (self._n - 1) :]
        self._y[:] = self._filter.torque(self._fstate) - Sf @ self._arm
        self._k += 1
        if self.change_threshold > 0 and self._detect():
            return self._estimate
        if self._ft.step(self._ftstate, self.h, self._S, self._y):
            self._yy *= self._decay
            self._yy += self.h * np.array([self._y @ self._y, self._n])
        if self._natural is not None:
            self._natural_update()
            return self._estimate
        raw = self._ft.estimate(self._ftstate)
        U = self._ft.information_matrix(self._ftstate)
        if self.prior_radius > 0:
            raw, U = self._with_prior(raw, U)
        if self.consistent:
            out, moved, self._factor = weighted_projection(
                raw, U, self.projection_iterations, self._factor
            )
            self.projected += int(moved)
            self._estimate[:] = out
        else:
            self._estimate[:] = raw
        return self._estimate

    def _target(self):
        """(x, A): the minimizer and Hessian of the cost the natural law
        descends, J = (phi - x)^T A (phi - x) / 2: the FT fit's (A = U + eta
        e^-delta t 1, x its estimate), with the inertia prior when
        ``prior_radius`` > 0 (``_with_prior``: the MAP)."""
        raw = self._ft.estimate(self._ftstate)
        U = self._ft.information_matrix(self._ftstate)
        if self.prior_radius > 0:
            x, A = self._with_prior(raw, U)
            if A is not U:
                return x, A
        shift = self._ft.initial_information * self._ft.status(self._ftstate)[1]
        return raw, U + shift * np.eye(10)

    def _natural_update(self) -> None:
        x, A = self._target()
        if self.natural_step == "fixed":
            grad = A @ (self._estimate - x)
            self._natural.step_duals(self._P, regressor_dual(grad)[None], self.h)
            self._estimate[:] = phi_from_pseudo_inertia(self._P[0])
            return
        for _ in range(self.natural_iterations):
            self._steepest(A, A @ x)

    def _steepest(self, U, b) -> None:
        """One natural-gradient step with the step length that minimizes
        the FT cost J = phi^T U phi / 2 - b^T phi along its tangent: B =
        dual(U phi - b), the natural direction D = -P B P (phi-coordinates
        d), c* = <B, P B P> / d^T U d, then the exponential-map step of
        length c* (P stays positive definite)."""
        phi = self._estimate
        B = regressor_dual(U @ phi - b)
        P = self._P[0]
        d = phi_from_pseudo_inertia(P @ B @ P)
        num = float(np.sum(B * (P @ B @ P)))
        den = float(d @ U @ d)
        if not (num > 0 and den > 0):
            return
        c = num / den
        # at most a factor e^natural_max_log on any eigenvalue of P per step (the
        # eigenvalues of L^T B L, P = L L^T, are those of P B): the tangent's
        # optimum is not the geodesic's, and an eigenvalue driven to ~0 stalls
        # the law (its rate scales with P^2)
        lam = float(np.max(np.abs(np.linalg.eigvals(P @ B).real)))
        if lam > 0:
            c = min(c, self.natural_max_log / lam)
        # step_duals takes c = h / gamma: scale B so that the step is c
        scale = c * self._natural.gamma[0] / self.h
        self._natural.step_duals(self._P, (scale * B)[None], self.h)
        self._estimate[:] = phi_from_pseudo_inertia(self._P[0])

    def _detect(self) -> bool:
        """A payload change: the sample's residual against the current FT
        estimate, z = |y - S phi_hat|^2 / (N sigma_f^2), above kappa^2 for
        ``change_samples`` samples in a row (not within l of the last
        change). On a change the momentum filter restarts (its relation tau_f
        = S_f Phi is exact from a restart, so no sample mixes the old payload
        with the new) and the FT information U, b is discounted by
        ``change_discount`` (the old payload stays as a weak prior, forgotten
        at delta as before)."""
        x = self._ft.estimate(self._ftstate)
        r = self._y - self._S @ x
        # the reference variance: the fit's l ago (the change's own residual
        # soon raises sigma_f^2, and a reference that follows it hides the
        # change: Baxter's pick-and-place pick-up was missed so)
        self._vars.append(self.residual_variance())
        var = self._vars[0]
        z = float(r @ r) / (self._n * var) if var > 0 else 0.0
        if (
            z > self.change_threshold**2
            and (self._k - self._last_change) * self.h >= 3 * self._l
        ):
            self._count += 1
        else:
            self._count = 0
        if self._count < self.change_samples:
            return False
        self._count = 0
        self._last_change = self._k
        self.changes.append(self._k)
        self._fstate[:] = self._filter.initial_state()
        p = 10
        self._ftstate[: p * p + p] *= self.change_discount
        self._yy *= self.change_discount
        if self._natural is not None:
            # the natural law restarts from its initial guess: its rate
            # scales with P^2, and a P driven towards the boundary (a
            # released payload, P = 0, is only approached) would stall it
            self._P[:] = self._P0
            self._estimate[:] = phi_from_pseudo_inertia(self._P[0])
        return True

    def residual_variance(self) -> float:
        """sigma_f^2 (N^2 m^2): the FT fit's mean squared residual of the
        filtered torque per joint, (int e^-delta(t-r) |y - S phi_hat|^2) /
        (int e^-delta(t-r) N), from U, b and int e^-delta(t-r) |y|^2."""
        U = self._ft.information_matrix(self._ftstate)
        b = self._ft.information_vector(self._ftstate)
        x = self._ft.estimate(self._ftstate)
        if not self._yy[1] > 0:
            return 0.0
        rss = self._yy[0] - 2.0 * float(x @ b) + float(x @ U @ x)
        return max(rss, 0.0) / self._yy[1]

    def _with_prior(self, raw, U):
        """The MAP estimate with the inertia prior (``inertia_prior``) and its
        information: x = (U + Lambda)^-1 (U raw + Lambda phi_0), Lambda =
        lambda diag(0 0 0 0 1 1 1 1 1 1), lambda = sigma_f^2 l / sigma^2.

        Why lambda: the FT estimate's covariance is ~ sigma_f^2 tau_c U^-1
        with U = int e^-delta(t-r) S^T S and tau_c the residual's correlation
        time; the momentum filter's residual is white noise through a first-
        order filter of time constant l, whose integrated autocorrelation is
        2 l, and the forgetting's squared weights halve it (int w^2 S^T S ~
        U / 2 for a stationary S): tau_c ~ l. So U / (sigma_f^2 l) is the
        estimate's information and 1 / sigma^2 the prior's, per inertia
        entry; their sum, scaled back by sigma_f^2 l, is U + Lambda. The
        prior decides the inertia in the directions the data do not inform
        (eigenvalues of U below lambda) and the data the rest; mass and first
        moment are not weighed (their directions are well informed). Off
        while the mass is not 3 standard deviations above 0."""
        phi0, sigma = inertia_prior(raw, self.prior_radius)
        var = self.residual_variance()
        # the prior needs a mass: off (lambda = 0) unless m_hat is 3 standard
        # deviations (sigma_f^2 l (U^-1)_00)^1/2 above 0 (before a pick-up,
        # after a release: the parallel-axis term |h|^2 / m of noise is not a
        # prior)
        try:
            shift = self._ft.initial_information * self._ft.status(self._ftstate)[1]
            u00 = float(np.linalg.solve(U + shift * np.eye(10), np.eye(10)[0])[0])
        except np.linalg.LinAlgError:
            u00 = math.inf
        std_m = math.sqrt(max(var * self._l * u00, 0.0))
        lam = 0.0
        if sigma > 0 and raw[0] > GATE * std_m:
            lam = var * self._l / sigma**2
        self.prior_weight = lam
        if lam == 0.0:
            return raw, U
        # the FT estimate's own regularized normal equations, plus Lambda:
        # (U + eta e^-delta t 1 + Lambda) x = b + Lambda phi_0
        shift = self._ft.initial_information * self._ft.status(self._ftstate)[1]
        A = U + shift * np.eye(10)
        A[INERTIA, INERTIA] += lam
        rhs = self._ft.information_vector(self._ftstate).copy()
        rhs[INERTIA] += lam * phi0[INERTIA]
        return np.linalg.solve(A, rhs), A

    def estimate(self) -> np.ndarray:
        """phi_p_hat (10,), the output (projected if ``consistent``)."""
        return self._estimate

    def raw_estimate(self) -> np.ndarray:
        """The FT estimate before the projection (10,); the natural law's
        estimate itself."""
        if self._natural is not None:
            return self._estimate
        return self._ft.estimate(self._ftstate)
