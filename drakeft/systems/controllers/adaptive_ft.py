"""The adaptive finite-time controller (27), (29) as a LeafSystem.

Layer: systems. The law is drakeft.online.controllers.AdaptiveFiniteTimeController
(one implementation); this block keeps Phi_hat and tau in its Context.
"""

from __future__ import annotations

from time import perf_counter as _clock

from drakeft.kernels.ft_control import ft_control_step
from drakeft.online.controllers.adaptive_ft import LEAKAGE_SIGN as _ONLINE_SIGN
from drakeft.online.controllers.adaptive_ft import (
    AdaptiveFiniteTimeController as OnlineAdaptiveFiniteTimeController,
)
from drakeft.systems.controllers.base import DiscreteJointController

__all__ = ["AdaptiveFiniteTimeController", "LEAKAGE_SIGN"]

#: Sign of the leakage of (29) used by AdaptiveFiniteTimeController, read when
#: a block is built: +1 pulls Phi_hat toward Q B_c (derived from Appendix B).
#: The printed sign of (29) is -1; it pushes Phi_hat away (tests set it to -1
#: to check that they would catch it).
LEAKAGE_SIGN = _ONLINE_SIGN


class AdaptiveFiniteTimeController(DiscreteJointController):
    r"""The adaptive finite-time controller (27) with the FT adaptation law (29).

        tau = -K1 e_s + S_r(qddot_r, qdot_r, qdot, q) Phi_hat_r + tau_r,   (27)
        tau_r = -K2 e_s / ||e_s||  (or its boundary-layer form),
        Phi_hat_r_dot = -Gamma_d (S_r^T e_s + (Phi_hat_r - QB)/||Phi_hat_r - QB||),
                                                                           (29)

    with the leakage sign that pulls Phi_hat_r toward Q B_c (Appendix B: the
    printed sign pushes it away). The law is the Drake-free
    ``drakeft.online.AdaptiveFiniteTimeController`` (one implementation, one
    compiled kernel for (25), S_r, (29), (27)); this block keeps Phi_hat and tau
    in its Context's discrete state and runs that kernel on them in place at
    every period ``time_step``. See drakeft.online.controllers for the two
    discretizations:

    - ``"explicit"`` (default): Phi_k+1 = prox_QB(Phi_k - h Gamma_d S_r^T e_s),
      tau_k = -K1 e_s + S_r Phi_k+1 + tau_r(e_s); the leakage step is
      drakeft.laws.leakage_step_implicit (chattering-free; Phi_hat reaches
      Q B_c exactly once the gradient term vanishes) or, for comparison,
      leakage_step_explicit. Stable on Baxter with the paper's gains at 2 kHz,
      not at 1 kHz.
    - ``"sample_rate_aware"``: the damping, the robust term's linear part and
      the gradient term act on the predicted next sliding error
      e_p = (M_hat + h D + h^2 Gamma_d S_r S_r^T)^-1 M_hat e_s, with
      M_hat = M(q; Q B_c) + mu h diag(K1) (stable-PD style); the limit
      h -> 0 is the continuous law.

    With ``base_parameters=None`` it runs on the full 10 N inertial parameters
    (the ablation without model reduction).

    .. pydrake_system::

        name: AdaptiveFiniteTimeController
        input_ports:
        - estimated_state
        - desired_state
        - desired_acceleration
        - estimator
        output_ports:
        - actuation
        - estimated_parameters

    Args:
        regressor: drakeft.dynamics.InertialRegressor (``slotine_li``).
        base_parameters: drakeft.dynamics.BaseParameters, or None (full model).
        K1: damping gains (N m s/rad), N positive numbers (or one).
        K2: robust-term gains (N m), N numbers >= 0.
        adaptation_gain: Gamma_d (parameter units per second), > 0.
        lambda_: lambda of (25) (1/s), > 0.
        time_step: control period h (s), > 0.
        robust: "boundary_layer" (default), "sign" (literal) or "none".
        boundary_layer: epsilon (rad/s) of the boundary-layer robust term (the
            config's 0.5 by default).
        leakage: "implicit" (default) or "explicit" discretization of (29).
        discretization: "explicit" (default) or "sample_rate_aware".
        inertia_floor: mu of the inertia floor (sample-rate-aware only), >= 0.
        nominal_parameters: fixed parameters for M_hat (sample-rate-aware only;
            None: the ``estimator`` input Q B_c).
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
        law = OnlineAdaptiveFiniteTimeController(
            regressor,
            base_parameters,
            K1=K1,
            K2=K2,
            adaptation_gain=adaptation_gain,
            lambda_=lambda_,
            time_step=time_step,
            robust=robust,
            boundary_layer=boundary_layer,
            leakage=leakage,
            discretization=discretization,
            inertia_floor=inertia_floor,
            nominal_parameters=nominal_parameters,
            initial_parameters=initial_parameters,
        )
        self._law = law
        super().__init__(
            law.num_joints, law.num_parameters, time_step, law.initial_parameters
        )
        self.timing["regressor"] = None  # inside the kernel, not timed apart
        # LEAKAGE_SIGN read now: tests patch it before building a block.
        self._constants = law.kernel_constants(self._h, LEAKAGE_SIGN)

    @property
    def law(self):
        """The drakeft.online.AdaptiveFiniteTimeController this block runs."""
        return self._law

    def _update(self, context, discrete_state):
        # The whole step in one kernel (eqs. 25, 27, 29), on the discrete state
        # in place: Drake initializes discrete_state to the current values, so it
        # holds Phi_hat_k on entry. Each input is read once. The law's constant
        # arguments are bound once (self._constants): this runs every step.
        t0 = _clock()
        x = self._estimated_state.Eval(context)
        xd = self._desired_state.Eval(context)
        qdd_d = self._desired_acceleration.Eval(context)
        code = ft_control_step(
            x,
            xd,
            qdd_d,
            self._estimator.Eval(context),
            *self._constants,
            discrete_state.get_mutable_value(self._phi_index),
            discrete_state.get_mutable_value(self._tau_index),
        )
        if code:
            if code > 0:
                self._law.raise_not_finite(code, x, xd, qdd_d)
            self._law.floor_fallbacks += 1
        timing = self.timing
        timing["update"] += _clock() - t0
        timing["calls"] += 1
