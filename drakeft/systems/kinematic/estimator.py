"""The finite-time and gradient kinematic estimator blocks (eqs. 10-12).

KinematicEstimatorBase holds the ports, the discrete state and the output
wiring every kinematic estimator shares; each block runs one Drake-free law of
drakeft.online.kinematic over its discrete state, in place.

Layer: systems. Imports drakeft.online.kinematic only.
"""

from __future__ import annotations

from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from drakeft.online.kinematic import (
    FORMS,
    FiniteTimeKinematicLaw,
    GradientKinematicLaw,
    KinematicLaw,
)

#: The status the periodic updates return (Drake copies it): made once.
_SUCCEEDED = EventStatus.Succeeded()

__all__ = [
    "FORMS",
    "FiniteTimeKinematicEstimator",
    "GradientKinematicEstimator",
    "KinematicEstimatorBase",
    "PositionKinematicEstimator",
]


class KinematicEstimatorBase(LeafSystem):
    """Shared ports, state and checks of the kinematic estimators.

    ``law.form`` chooses the measurement y = S theta they are driven by, and so
    their input ports (the outputs are the same for every estimator):

    - "filtered": S = R_f, y = xdot_f (eq. 9), inputs ``filtered_regressor``
      (3h) and ``filtered_velocity`` (3) from a KinematicFilter;
    - "position": S = W(q), y = x - x0(q), inputs ``position_regressor``
      (W_a = [W, x0], 3(h+1), straight from a KinematicRegressor) and
      ``measured_position`` (3): the same two inputs as KinematicFilter, so a
      position-form estimator replaces the filter and estimator pair.

    Args:
        law: the Drake-free law (drakeft.online.kinematic.KinematicLaw) the
            block runs; its state lives in the block's discrete state.
    """

    def __init__(self, law: KinematicLaw):
        super().__init__()
        self._law = law
        h = law.num_parameters
        self._h = h
        if law.form == "filtered":
            self._regressor_input = self.DeclareVectorInputPort(
                "filtered_regressor", 3 * h
            )
            self._measurement_input = self.DeclareVectorInputPort(
                "filtered_velocity", 3
            )
        else:
            self._regressor_input = self.DeclareVectorInputPort(
                "position_regressor", 3 * (h + 1)
            )
            self._measurement_input = self.DeclareVectorInputPort(
                "measured_position", 3
            )
        state = law.initial_state()
        # Discrete state groups: 0 theta_hat, 1 lambda_min(D), 2 ||P||,
        # 3 rejected count, 4 information [vec(D); T], 5 the law's own (if any).
        self._g_theta = self.DeclareDiscreteState(state["theta"])
        self._g_lam = self.DeclareDiscreteState(1)
        self._g_res = self.DeclareDiscreteState(1)
        self._g_count = self.DeclareDiscreteState(1)
        self._g_info = self.DeclareDiscreteState(h * h + h)
        self._g_extra = (
            self.DeclareDiscreteState(state["prior"]) if "prior" in state else None
        )
        self.DeclarePeriodicDiscreteUpdateEvent(law.time_step, 0.0, self._update)
        self._estimated_parameters = self.DeclareStateOutputPort(
            "estimated_parameters", self._g_theta
        )
        self._excitation = self.DeclareStateOutputPort("excitation", self._g_lam)
        self._residual_norm = self.DeclareStateOutputPort("residual_norm", self._g_res)
        self._rejected = self.DeclareStateOutputPort("rejected_count", self._g_count)
        if law.centered:
            # The state holds [vec(D); P = T - D theta_hat]; T is formed on output.
            self._information = self.DeclareVectorOutputPort(
                "information",
                BasicVector(h * h + h),
                self._calc_information,
                prerequisites_of_calc={self.xd_ticket()},
            )
        else:
            self._information = self.DeclareStateOutputPort("information", self._g_info)

    def _calc_information(self, context, output):
        output.SetFromVector(
            self._law.information(
                context.get_discrete_state(self._g_theta).value(),
                context.get_discrete_state(self._g_info).value(),
            )
        )

    @property
    def law(self) -> KinematicLaw:
        """The Drake-free law this block runs (drakeft.online.kinematic)."""
        return self._law

    @property
    def _sign(self) -> float:
        # +1: the converging law. Tests flip it to -1 to show the sign matters.
        return self._law.sign

    @_sign.setter
    def _sign(self, value: float) -> None:
        self._law.sign = float(value)

    @property
    def time_step(self) -> float:
        return self._law.time_step

    @property
    def gain(self) -> float:
        return self._law.gain

    @property
    def form(self) -> str:
        """ "filtered" or "position": which inputs the block has."""
        return self._law.form

    def get_input_port_filtered_regressor(self):
        if self.form != "filtered":
            raise RuntimeError("a position-form estimator has no filtered_regressor")
        return self._regressor_input

    def get_input_port_filtered_velocity(self):
        if self.form != "filtered":
            raise RuntimeError("a position-form estimator has no filtered_velocity")
        return self._measurement_input

    def get_input_port_position_regressor(self):
        if self.form != "position":
            raise RuntimeError("a filtered-form estimator has no position_regressor")
        return self._regressor_input

    def get_input_port_measured_position(self):
        if self.form != "position":
            raise RuntimeError("a filtered-form estimator has no measured_position")
        return self._measurement_input

    def get_input_port_regressor(self):
        """The regressor input of either form (filtered_regressor or
        position_regressor)."""
        return self._regressor_input

    def get_input_port_measurement(self):
        """The measurement input of either form (filtered_velocity or
        measured_position)."""
        return self._measurement_input

    def get_output_port_estimated_parameters(self):
        return self._estimated_parameters

    def get_output_port_excitation(self):
        return self._excitation

    def get_output_port_residual_norm(self):
        return self._residual_norm

    def get_output_port_rejected_count(self):
        return self._rejected

    def get_output_port_information(self):
        return self._information

    def _step(self, context, discrete_state) -> bool:
        # discrete_state holds the current values on entry: the law writes
        # into it in place (one kernel call, nothing boxed back).
        return self._law.update(
            discrete_state.get_mutable_value(self._g_theta),
            discrete_state.get_mutable_value(self._g_info),
            self._regressor_input.Eval(context),
            self._measurement_input.Eval(context),
            discrete_state.get_mutable_value(self._g_lam),
            discrete_state.get_mutable_value(self._g_res),
        )

    def _update(self, context, discrete_state):
        if not self._step(context, discrete_state):
            # A non-finite sample: the state is held and counted.
            discrete_state.get_mutable_value(self._g_count)[0] += 1.0
        return _SUCCEEDED


class FiniteTimeKinematicEstimator(KinematicEstimatorBase):
    r"""The finite-time kinematic estimator of eqs. (10)-(12), discrete time.

    Auxiliary matrices (eq. 10, forgetting vartheta), exactly discretized for
    samples held over one step h:

        D_k = e^{-vartheta h} D_k-1 + w R_f^T R_f,
        T_k = e^{-vartheta h} T_k-1 + w R_f^T xdot_f,
        w = (1 - e^{-vartheta h}) / vartheta,

    with D(0) = T(0) = 0, then P = T - D theta_hat and the normalized law (12)
    with the sign that converges (theta_tilde = theta_hat - theta, P = -D
    theta_tilde):

        theta_hat_dot = Gamma P / ||P||.

    The default ``discretization="implicit"`` takes the chattering-free
    backward-Euler step of drakeft.laws.kinematic_step_implicit (with exact
    data ||theta_tilde|| never grows); ``"explicit"`` takes the forward-Euler
    step (chatters with amplitude h Gamma). The block works for any DHChain.

    ``form="position"`` runs the same law on the position itself (S = W,
    y = x - x0, no filter): see PositionKinematicEstimator, which is this block
    with that form. The law is drakeft.online.kinematic.FiniteTimeKinematicLaw.

    Outputs depend on the state only. ``excitation`` is lambda_min(D),
    ``residual_norm`` is ||P|| = ||T - D theta_hat|| after the step,
    ``information`` is [vec(D) (row-major); T] and ``rejected_count`` counts
    steps whose inputs had a non-finite entry (the state is held).

    .. pydrake_system::

        name: FiniteTimeKinematicEstimator
        input_ports:
        - filtered_regressor
        - filtered_velocity
        output_ports:
        - estimated_parameters
        - excitation
        - residual_norm
        - rejected_count
        - information

    Args:
        num_parameters: h.
        gain: Gamma (m/s), > 0.
        forgetting: vartheta (1/s), > 0.
        initial_estimate: theta_hat(0) (h,), m.
        time_step: update period h (s), > 0.
        discretization: "implicit" (default) or "explicit".
        form: "filtered" (default; inputs filtered_regressor and
            filtered_velocity) or "position" (inputs position_regressor and
            measured_position).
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
            FiniteTimeKinematicLaw(
                num_parameters,
                gain,
                forgetting,
                initial_estimate,
                time_step,
                discretization,
                form,
            )
        )


class PositionKinematicEstimator(FiniteTimeKinematicEstimator):
    r"""The finite-time law (12) on the position itself: no filter, no 1/l1.

    FiniteTimeKinematicEstimator with ``form="position"`` (one block, one law).

    The end-effector position is linear in theta, x = W(q) theta + x0(q), so the
    auxiliary matrices of eq. (10) can be built from W and y = x - x0 directly:

        D(t) = int_0^t e^{-vartheta (t - r)} W^T W dr,
        T(t) = int_0^t e^{-vartheta (t - r)} W^T (x - x0) dr,

    discretized exactly for samples held over one step h,

        D_k = e^{-vartheta h} D_k-1 + w W_k^T W_k,
        T_k = e^{-vartheta h} T_k-1 + w W_k^T (x_k - x0_k),
        w = (1 - e^{-vartheta h}) / vartheta,

    then P = T - D theta_hat and theta_hat_dot = Gamma P / ||P|| (eq. 12, the
    converging sign), with the implicit (chattering-free) step of
    drakeft.laws.kinematic_step_implicit by default. T = D theta holds exactly
    for noise-free x, so the estimate converges in finite time as with the
    filtered form (Theorem 1: D > 0 once the arm has moved). With noise d on x,
    T - D theta = int e^{-vartheta (t - r)} W^T d dr: the noise enters at its
    own size, where the filtered form's xdot_f = (x - x_f)/l1 multiplies it by
    1/l1 (100 in the paper). The fixed point D^-1 T is then the
    exponentially weighted least-squares estimate of theta, whose floor is
    plain least squares on the same samples (the minimum-variance unbiased
    estimate for white Gaussian d). Measured on the paper's 40-s trajectory
    (1 ms samples, 1-dBW noise): the expected final max_j |theta_hat_j -
    theta_j| of plain least squares is 0.181 sigma (0.905 mm at sigma =
    0.005; a1 and d3 are correlated at -0.993 there). The forgetting raises
    it by 0.8 % at vartheta = 0.015 1/s (the paper's), but a single seed's
    ratio to its floor is then 1.04 +- 0.31; at 0.001 1/s by < 0.01 %, and
    the ratio is 1.001 +- 0.022 (benchmarks/kinematic_position_noise.py
    --floor-analysis).

    The state holds D and the residual P = T - D theta_hat itself, accumulated
    as P_k = e^{-vartheta h} P_k-1 + w W_k^T (y_k - W_k theta_hat_k-1) and moved
    with the step (P <- P - D delta). The laws are translation invariant, so they
    take P directly. Accumulating T instead leaves a rounding residual relative
    to |T| (~20 m s after 40 s): measured 1.2e-9 m of final error noise-free on
    the paper's trajectory, against 1.2e-10 m (the DH model's own mismatch to
    the URDF, ~1e-11 m, amplified by cond(D) ~ 1e4) with P.

    The inputs are those of KinematicFilter (this block replaces the filter and
    estimator pair); the outputs are those of FiniteTimeKinematicEstimator, with
    the same meaning (``excitation`` = lambda_min(D), ``residual_norm`` =
    ||T - D theta_hat|| after the step, ``information`` = [vec(D); T],
    ``rejected_count`` = steps with a non-finite input, held). Outputs depend on
    the state only.

    .. pydrake_system::

        name: PositionKinematicEstimator
        input_ports:
        - position_regressor
        - measured_position
        output_ports:
        - estimated_parameters
        - excitation
        - residual_norm
        - rejected_count
        - information

    ``position_regressor`` is W_a = [W, x0] (3 x (h+1) row-major, m) as output
    by KinematicRegressor; ``measured_position`` is x (m), in the chain's frame 0.

    Args:
        num_parameters: h.
        gain: Gamma (m/s), > 0.
        forgetting: vartheta (1/s), > 0.
        initial_estimate: theta_hat(0) (h,), m.
        time_step: update period h (s), > 0.
        discretization: "implicit" (default) or "explicit".
    """

    def __init__(
        self,
        num_parameters: int,
        gain: float,
        forgetting: float,
        initial_estimate,
        time_step: float = 1e-3,
        discretization: str = "implicit",
    ):
        super().__init__(
            num_parameters,
            gain,
            forgetting,
            initial_estimate,
            time_step,
            discretization,
            form="position",
        )


class GradientKinematicEstimator(KinematicEstimatorBase):
    r"""The gradient baseline of the paper's Fig. 5, discrete time.

        theta_hat_dot = Gamma_g R_f^T (xdot_f - R_f theta_hat),

    taken with the backward-Euler step of drakeft.laws.gradient_step_implicit
    (stable for any gain, so a gain sweep is not limited by h). It also keeps
    D and T of eq. (10) to report the same diagnostics as
    FiniteTimeKinematicEstimator; they do not drive the estimate.

    .. pydrake_system::

        name: GradientKinematicEstimator
        input_ports:
        - filtered_regressor
        - filtered_velocity
        output_ports:
        - estimated_parameters
        - excitation
        - residual_norm
        - rejected_count
        - information

    Args:
        num_parameters: h.
        gain: Gamma_g (1/s per (1/s)^2, i.e. s), > 0.
        forgetting: vartheta (1/s) of the diagnostic D and T, > 0.
        initial_estimate: theta_hat(0) (h,), m.
        time_step: update period h (s), > 0.
    """

    def __init__(
        self,
        num_parameters: int,
        gain: float,
        forgetting: float,
        initial_estimate,
        time_step: float = 1e-3,
    ):
        super().__init__(
            GradientKinematicLaw(
                num_parameters, gain, forgetting, initial_estimate, time_step
            )
        )
