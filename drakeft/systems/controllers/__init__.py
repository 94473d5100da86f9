"""Discrete-time joint controllers of Section IV (eqs. 25-29) and their baselines.

Every controller here has the same ports, so a baseline is swapped without
rewiring:

- inputs ``estimated_state`` [q; qdot] (rad, rad/s), ``desired_state``
  [q_d; qdot_d] (rad, rad/s), ``desired_acceleration`` qddot_d (rad/s^2) and
  ``estimator`` (Q B_c of DynamicFiniteTimeEstimator; unused by some);
- outputs ``actuation`` tau (N m) and ``estimated_parameters`` Phi_hat.

Each runs a periodic discrete update at ``time_step`` (the control period). It
holds tau in discrete state and outputs it (zero-order hold), so it has no
direct feedthrough and the loop plant -> estimator -> controller -> plant is not
algebraic. At the update at t_k the adaptive controllers first advance the
estimate Phi_hat_k -> Phi_hat_k+1 with the inputs at t_k, then compute tau_k
with Phi_hat_k+1 (a semi-implicit, symplectic-Euler-like ordering). Using
Phi_hat_k instead makes the sampled adaptation loop (gradient term through the
arm's inertia) forward Euler, which is unstable at a far lower gain.

Error signals (25) with the sign of qdot_r corrected (NOTES.md): the paper's
qdot_r = qdot_d + lambda e_q contradicts e_s = edot_q + lambda e_q; here

    e_q = q - q_d,  qdot_r = qdot_d - lambda e_q,  qddot_r = qddot_d - lambda edot_q,
    e_s = qdot - qdot_r = edot_q + lambda e_q.

One block per module, each a thin wrapper of its Drake-free law in
drakeft.online.controllers: base (the shared ports, state and update),
adaptive_ft, slotine_li, na2015, pid, composite, joint_terms.

The module-level signs that tests flip live where they are read:
adaptive_ft.LEAKAGE_SIGN (when a block is built) and composite.TRACKING_TERM_SIGN
(at every update); set them there, not on this package.
"""

from drakeft.online.controllers.adaptive_ft import DISCRETIZATIONS, LEAKAGE_STEPS
from drakeft.online.controllers.robust import ROBUST_TERMS, robust_term
from drakeft.systems.controllers.adaptive_ft import (
    LEAKAGE_SIGN,
    AdaptiveFiniteTimeController,
)
from drakeft.systems.controllers.base import (
    DiscreteJointController,
    RegressorController,
)
from drakeft.systems.controllers.composite import (
    TRACKING_TERM_SIGN,
    CompositeAdaptiveController,
)
from drakeft.systems.controllers.joint_terms import JointTermFeedforward
from drakeft.systems.controllers.na2015 import Na2015Controller
from drakeft.systems.controllers.pid import PidBaseline
from drakeft.systems.controllers.slotine_li import SlotineLiController

__all__ = [
    "AdaptiveFiniteTimeController",
    "SlotineLiController",
    "Na2015Controller",
    "PidBaseline",
    "CompositeAdaptiveController",
    "JointTermFeedforward",
    "DiscreteJointController",
    "RegressorController",
    "robust_term",
    "DISCRETIZATIONS",
    "LEAKAGE_SIGN",
    "LEAKAGE_STEPS",
    "ROBUST_TERMS",
    "TRACKING_TERM_SIGN",
]
