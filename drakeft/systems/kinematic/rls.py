"""KinematicRLSEstimator: recursive least squares on either measurement form.

Layer: systems. Imports drakeft.online.kinematic only.
"""

from __future__ import annotations

from drakeft.online.kinematic import KinematicRLSLaw
from drakeft.systems.kinematic.estimator import KinematicEstimatorBase

__all__ = ["KinematicRLSEstimator"]


class KinematicRLSEstimator(KinematicEstimatorBase):
    r"""Recursive least squares with exponential forgetting and bounded covariance.

    The estimate minimizes the exponentially weighted squared error of the
    measurement y = S theta (S = W, y = x - x0 in the position form; S = R_f,
    y = xdot_f in the filtered form) plus a decaying prior:

        theta_k = argmin sum_j w rho_{j+1..k} ||y_j - S_j theta||^2
                  + d_k ||theta - theta_0||^2,

    i.e. the covariance-form RLS recursion with P_0 = p_0 I,

        P^- = P_k-1 / rho_k,  G = P^- S^T (S P^- S^T + I / w)^-1,
        theta_k = theta_k-1 + G (y_k - S theta_k-1),  P_k = P^- - G S P^-,

    computed in its information form, which has no cancellation (P_0 = 1e12 I
    would lose every digit in P^- - G S P^-):

        D_k = rho_k D_k-1 + w S^T S,  T_k = rho_k T_k-1 + w S^T y,
        d_k = rho_k d_k-1 (d_0 = 1 / p_0),
        theta_k = (D_k + d_k I)^-1 (T_k + d_k theta_0),  P_k = (D_k + d_k I)^-1.

    The state holds D and the residual r = T - D theta_hat rather than T
    (r_k = rho r_k-1 + w S^T (y - S theta_k-1), then r <- r - D delta), so that
    rounding is relative to |r|, not to |T|; the step delta = theta_k - theta_k-1
    = (D_k + d_k I)^-1 (r + d_k (theta_0 - theta_k-1)) uses the eigen-
    decomposition that also gives ``excitation``.

    D and T are those of eq. (10) (w = (1 - e^{-vartheta h}) / vartheta), so the
    outputs mean what they mean for the other estimators. Forgetting
    rho = e^{-vartheta h}, bounded: when rho lambda_min(D_k-1 + d_k-1 I) would
    fall below 1 / p_max (covariance windup while the arm rests), rho is raised
    to keep lambda_max(P_k) <= p_max; while the information is still below
    1 / p_max nothing is forgotten. p_max = p_0 by default. The law is
    drakeft.online.kinematic.KinematicRLSLaw.

    .. pydrake_system::

        name: KinematicRLSEstimator
        input_ports:
        - position_regressor
        - measured_position
        output_ports:
        - estimated_parameters
        - excitation
        - residual_norm
        - rejected_count
        - information

    With ``form="filtered"`` the inputs are ``filtered_regressor`` and
    ``filtered_velocity`` instead (from a KinematicFilter). ``excitation`` is
    lambda_min(D) (data only, without the prior), ``residual_norm`` is
    ||T - D theta_hat|| (the prior's pull, ~d_k ||theta_hat - theta_0||).

    Args:
        num_parameters: h.
        forgetting: vartheta (1/s), > 0.
        initial_estimate: theta_0 (h,), m.
        time_step: update period h (s), > 0.
        initial_covariance: p_0 (units of 1/D: 1/s for the position form), > 0.
            The prior biases the estimate by about ||theta_hat(0) - theta|| /
            (p_0 lambda_min(D)); the default 1e12 leaves 1e-10 m on the paper's
            trajectory (lambda_min(D) ~ 1e-2 s at 40 s for Baxter's DH lengths)
            but 7e-9 m for the 17 joint-origin combinations, which that
            trajectory barely excites.
        covariance_bound: p_max >= p_0 (default p_0).
        form: "position" (default) or "filtered".
    """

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
        super().__init__(
            KinematicRLSLaw(
                num_parameters,
                forgetting,
                initial_estimate,
                time_step,
                initial_covariance,
                covariance_bound,
                form,
            )
        )

    def _step(self, context, discrete_state) -> bool:
        return self._law.update(
            discrete_state.get_mutable_value(self._g_theta),
            discrete_state.get_mutable_value(self._g_info),
            self._regressor_input.Eval(context),
            self._measurement_input.Eval(context),
            discrete_state.get_mutable_value(self._g_lam),
            discrete_state.get_mutable_value(self._g_res),
            discrete_state.get_mutable_value(self._g_extra),
        )
