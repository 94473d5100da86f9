"""The joint controllers' laws as plain classes, without Drake's systems.

One law per module; drakeft.systems.controllers wraps each in a LeafSystem (one
implementation):

- adaptive_ft: AdaptiveFiniteTimeController, eqs. (25), (27), (29), one
  compiled step (drakeft.kernels.ft_control);
- slotine_li: SlotineLiController, the gradient-law baseline;
- na2015: Na2015Controller, the estimation-error law after [26];
- composite: CompositeAdaptiveController (Slotine and Li 1989);
- pid: PidBaseline;
- joint_terms: JointTermFeedforward, the joint-term feedforward (27f);
- regressor_law: RegressorLaw, the feedback (27) the gradient laws share;
- robust: the robust term tau_r; checks: the constructors' argument checks.

Layer: online. Imports no pydrake.
"""

from drakeft.kernels.controllers import (
    leakage_step_kernel,
    sliding_errors,
    torque_kernel,
)
from drakeft.kernels.mass_matrix import mass_matrix_kernel
from drakeft.online.controllers.adaptive_ft import (
    DISCRETIZATIONS,
    LEAKAGE_SIGN,
    LEAKAGE_STEPS,
    AdaptiveFiniteTimeController,
)
from drakeft.online.controllers.composite import CompositeAdaptiveController
from drakeft.online.controllers.joint_terms import JointTermFeedforward
from drakeft.online.controllers.na2015 import Na2015Controller
from drakeft.online.controllers.pid import PidBaseline
from drakeft.online.controllers.regressor_law import RegressorLaw
from drakeft.online.controllers.robust import ROBUST_TERMS, robust_term
from drakeft.online.controllers.slotine_li import SlotineLiController

__all__ = [
    "AdaptiveFiniteTimeController",
    "CompositeAdaptiveController",
    "JointTermFeedforward",
    "Na2015Controller",
    "PidBaseline",
    "RegressorLaw",
    "SlotineLiController",
    "DISCRETIZATIONS",
    "LEAKAGE_SIGN",
    "LEAKAGE_STEPS",
    "ROBUST_TERMS",
    "leakage_step_kernel",
    "mass_matrix_kernel",
    "robust_term",
    "sliding_errors",
    "torque_kernel",
]
