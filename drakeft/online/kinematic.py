"""The kinematic laws of Section III-A (eqs. 9-12) as plain classes, without Drake.

- :class:`KinematicSampleFilter`: the filters of eq. (9), discretized so that
  R_f theta = xdot_f holds to rounding (drakeft.systems.kinematic.KinematicFilter
  explains why it filters the position regressor);
- :class:`FiniteTimeKinematicLaw`: eq. (10) and the finite-time law (12), in the
  filtered form (S = R_f, y = xdot_f) or the position form (S = W, y = x - x0);
- :class:`GradientKinematicLaw`: the gradient baseline of Fig. 5;
- :class:`KinematicRLSLaw`: recursive least squares with bounded covariance.

Each law holds its constants only. Its state lives in the caller's arrays
(``initial_state()`` makes them) and ``update(...)`` advances it in place with
one compiled-kernel call that returns only a flag: nothing is allocated on the
Python side per step (the kernels' own temporaries aside). The LeafSystems of
drakeft.systems.kinematic wrap these classes over their discrete state (one
implementation, the same numbers).

Units as in drakeft.systems.kinematic: theta (m), gains Gamma (m/s), forgetting
vartheta (1/s), time steps h (s).

Layer: online. Imports numpy and drakeft.kernels only.
"""

from __future__ import annotations

import math

import numpy as np

from drakeft.kernels.kinematic import (
    LAW_FT_EXPLICIT,
    LAW_FT_IMPLICIT,
    LAW_GRADIENT,
    centered_update_into,
    estimator_update_into,
    filter_step,
    filter_update_into,
    rls_update_into,
)

__all__ = [
    "DISCRETIZATIONS",
    "FORMS",
    "FiniteTimeKinematicLaw",
    "GradientKinematicLaw",
    "KinematicLaw",
    "KinematicRLSLaw",
    "KinematicSampleFilter",
    "positive",
    "positive_int",
]

#: Measurement forms of the kinematic estimators (their inputs).
FORMS = ("filtered", "position")
#: Discretizations of the finite-time law (12).
DISCRETIZATIONS = ("implicit", "explicit")


def positive(name: str, value) -> float:
    """``value`` as a finite float > 0, else ValueError naming ``name``."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive number, got {value!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be finite and > 0, got {value}")
    return value


def positive_int(name: str, value) -> int:
    """``value`` as an int >= 1, else ValueError naming ``name``."""
    if isinstance(value, bool) or int(value) != value or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def _discretization(value: str) -> str:
    if value not in DISCRETIZATIONS:
        raise ValueError(
            f"discretization must be 'implicit' or 'explicit', got {value!r}"
        )
    return value


class KinematicSampleFilter:
    r"""The first-order filters of eq. (9), exactly discretized (zero-order hold).

    With a = exp(-h / l1) and the sample u_k = [vec(W_a,k); x_k]:

        u_f,k = a u_f,k-1 + (1 - a) u_k-1,   u_f,0 = u_0,
        R_f,k = (W_k - W_f,k) / l1,
        xdot_f,k = ((x_k - x_f,k) - (x0_k - x0_f,k)) / l1.

    The state is ``internal`` = [u_last; u_f] (2 (3 (h + 1) + 3)).

    Args:
        num_parameters: h, the number of unknown lengths.
        time_constant: l1 (s), > 0.
        time_step: sample period h (s), > 0.
        zero_initial_position: start x_f at 0 as eq. (9) prints (for comparison).
    """

    def __init__(
        self,
        num_parameters: int,
        time_constant: float,
        time_step: float = 1e-3,
        zero_initial_position: bool = False,
    ):
        h = positive_int("num_parameters", num_parameters)
        self.time_constant = positive("time_constant", time_constant)
        self.time_step = positive("time_step", time_step)
        self.a = math.exp(-self.time_step / self.time_constant)
        self.inv_l1 = 1.0 / self.time_constant
        self.num_parameters = h
        #: Sizes of vec(W_a) and of one sample u.
        self.regressor_size = 3 * (h + 1)
        self.sample_size = self.regressor_size + 3
        self.zero_initial_position = bool(zero_initial_position)

    def initialize(self, Wa, x) -> tuple[bool, np.ndarray, np.ndarray, np.ndarray]:
        """(finite, internal, R_f, xdot_f) of the first sample (W_a, x); a
        non-finite sample gives a zero internal state and finite False."""
        nw, nu = self.regressor_size, self.sample_size
        internal = np.zeros(2 * nu)
        finite = bool(np.all(np.isfinite(Wa)) and np.all(np.isfinite(x)))
        if finite:
            internal[:nw] = Wa
            internal[nw:nu] = x
            internal[nu:] = internal[:nu]
            if self.zero_initial_position:
                internal[nu + nw :] = 0.0
        _, internal, Rf, xf = filter_step(
            internal,
            Wa,
            x,
            self.a,
            self.num_parameters,
            1.0 / self.time_constant,
            False,
        )
        return finite, internal, Rf, xf

    def update(self, internal, Wa, x, Rf, xf) -> bool:
        """One step in place: ``internal``, ``Rf`` (3h) and ``xf`` (3) take the
        new values; a non-finite sample leaves them unchanged and returns False."""
        return filter_update_into(
            internal, Wa, x, self.a, self.num_parameters, self.inv_l1, Rf, xf
        )


class KinematicLaw:
    """Constants, state layout and checks shared by the kinematic laws.

    State (the caller's arrays, from ``initial_state()``): ``theta`` (h,),
    ``info`` (h h + h,) = [vec(D) row-major; T] (or [vec(D); P = T - D theta]
    when ``centered``), and the scalars ``excitation`` = lambda_min(D) and
    ``residual`` = ||T - D theta|| as arrays of shape (1,).

    ``form`` chooses the measurement y = S theta: "filtered" (S = R_f (3h),
    y = xdot_f (3), from a KinematicSampleFilter) or "position" (S = W_a =
    [W, x0] (3 (h + 1)), y = x (3)).
    """

    #: True: ``info`` holds the residual P = T - D theta_hat instead of T.
    centered = False

    def __init__(
        self,
        num_parameters: int,
        gain: float,
        forgetting: float,
        time_step: float,
        initial_estimate,
        form: str = "filtered",
    ):
        h = positive_int("num_parameters", num_parameters)
        if form not in FORMS:
            raise ValueError(f"form must be one of {FORMS}, got {form!r}")
        self.num_parameters = h
        self.form = form
        self.gain = positive("gain", gain)
        self.forgetting = positive("forgetting", forgetting)
        self.time_step = positive("time_step", time_step)
        if np.iscomplexobj(initial_estimate):
            raise ValueError("initial_estimate must be real, got a complex array")
        theta0 = np.asarray(initial_estimate, dtype=float)
        if theta0.shape != (h,):
            raise ValueError(
                f"initial_estimate must have shape ({h},), got {theta0.shape}"
            )
        if not np.all(np.isfinite(theta0)):
            raise ValueError(f"initial_estimate has non-finite entries: {theta0}")
        self.initial_estimate = theta0.copy()
        self.c = self.gain * self.time_step
        #: +1: the converging law. Tests flip it to -1 to show the sign matters.
        self.sign = 1.0
        # Exact discretization of eq. (10) for a sample held over one step.
        self.decay = math.exp(-self.forgetting * self.time_step)
        self.weight = (1.0 - self.decay) / self.forgetting
        self.law = LAW_FT_IMPLICIT

    @property
    def regressor_size(self) -> int:
        """Size of the regressor input S of this form."""
        h = self.num_parameters
        return 3 * h if self.form == "filtered" else 3 * (h + 1)

    def initial_state(self) -> dict:
        """Fresh state arrays: theta, info, excitation, residual (and the law's
        own, if any)."""
        h = self.num_parameters
        return dict(
            theta=self.initial_estimate.copy(),
            info=np.zeros(h * h + h),
            excitation=np.zeros(1),
            residual=np.zeros(1),
        )

    def information(self, theta, info) -> np.ndarray:
        """[vec(D); T] from the state (T = P + D theta when ``centered``)."""
        out = np.array(info, dtype=float)
        if self.centered:
            h = self.num_parameters
            out[h * h :] += out[: h * h].reshape(h, h) @ theta
        return out

    def update(self, theta, info, S, y, excitation, residual) -> bool:
        """One step of eq. (10) and the law, in place; False (and nothing
        changed) on a non-finite S or y."""
        if self.centered:
            return centered_update_into(
                theta,
                info,
                S,
                y,
                self.form == "position",
                self.decay,
                self.weight,
                self.c,
                self.law,
                self.sign,
                excitation,
                residual,
            )
        return estimator_update_into(
            theta,
            info,
            S,
            y,
            self.decay,
            self.weight,
            self.c,
            self.law,
            self.sign,
            excitation,
            residual,
        )


class FiniteTimeKinematicLaw(KinematicLaw):
    r"""Eq. (10) and the finite-time law (12), theta_hat_dot = Gamma P / ||P||.

        D_k = e^{-vartheta h} D_k-1 + w S_k^T S_k,
        T_k = e^{-vartheta h} T_k-1 + w S_k^T y_k,   w = (1 - e^{-vartheta h}) /
        vartheta,

    then P = T - D theta_hat and the implicit (chattering-free, default) or
    explicit step of drakeft.laws. The filtered form keeps T; the position form
    keeps P itself (rounding relative to |P|, see
    drakeft.systems.kinematic.PositionKinematicEstimator).

    Args:
        num_parameters: h.
        gain: Gamma (m/s), > 0.
        forgetting: vartheta (1/s), > 0.
        initial_estimate: theta_hat(0) (h,), m.
        time_step: h (s), > 0.
        discretization: "implicit" (default) or "explicit".
        form: "filtered" (default) or "position".
    """

    def __init__(
        self,
        num_parameters: int,
        gain: float,
        forgetting: float,
        initial_estimate,
        time_step: float = 1e-3,
        discretization: str = "implicit",
        form: str = "filtered",
    ):
        super().__init__(
            num_parameters, gain, forgetting, time_step, initial_estimate, form
        )
        self.discretization = _discretization(discretization)
        self.law = LAW_FT_IMPLICIT if discretization == "implicit" else LAW_FT_EXPLICIT
        self.centered = form == "position"


class GradientKinematicLaw(KinematicLaw):
    r"""The gradient baseline, theta_hat_dot = Gamma_g R_f^T (xdot_f - R_f
    theta_hat), by the backward-Euler step of drakeft.laws.gradient_step_implicit
    (filtered form). D and T of eq. (10) are kept for the diagnostics only.

    Args:
        num_parameters: h.
        gain: Gamma_g (s), > 0.
        forgetting: vartheta (1/s) of the diagnostic D and T, > 0.
        initial_estimate: theta_hat(0) (h,), m.
        time_step: h (s), > 0.
    """

    def __init__(
        self,
        num_parameters: int,
        gain: float,
        forgetting: float,
        initial_estimate,
        time_step: float = 1e-3,
    ):
        super().__init__(num_parameters, gain, forgetting, time_step, initial_estimate)
        self.law = LAW_GRADIENT


class KinematicRLSLaw(KinematicLaw):
    r"""Recursive least squares with exponential forgetting and bounded
    covariance, in information form (see
    drakeft.systems.kinematic.KinematicRLSEstimator for the math).

    Its state adds ``prior`` (1,) = d_k (d_0 = 1 / p_0); ``excitation`` must hold
    the previous step's lambda_min(D) on entry (the covariance bound reads it).

    Args:
        num_parameters: h.
        forgetting: vartheta (1/s), > 0.
        initial_estimate: theta_0 (h,), m.
        time_step: h (s), > 0.
        initial_covariance: p_0, > 0.
        covariance_bound: p_max >= p_0 (default p_0).
        form: "position" (default) or "filtered".
    """

    centered = True

    def __init__(
        self,
        num_parameters: int,
        forgetting: float,
        initial_estimate,
        time_step: float = 1e-3,
        initial_covariance: float = 1e12,
        covariance_bound: float | None = None,
        form: str = "position",
    ):
        p0 = positive("initial_covariance", initial_covariance)
        p_max = (
            p0
            if covariance_bound is None
            else positive("covariance_bound", covariance_bound)
        )
        self.initial_covariance = p0
        self.d_min = 1.0 / p_max
        super().__init__(
            num_parameters, 1.0, forgetting, time_step, initial_estimate, form
        )

    def initial_prior(self) -> np.ndarray:
        """prior(0) = [1 / p_0]."""
        return np.array([1.0 / self.initial_covariance])

    def initial_state(self) -> dict:
        state = super().initial_state()
        state["prior"] = self.initial_prior()
        return state

    def update(self, theta, info, S, y, excitation, residual, prior) -> bool:
        """One RLS step in place (``prior`` too); False on a non-finite S or y."""
        return rls_update_into(
            theta,
            self.initial_estimate,
            info,
            prior,
            excitation,
            residual,
            S,
            y,
            self.form == "position",
            self.decay,
            self.weight,
            self.d_min,
        )
