"""drakeft.online: the paper's laws as plain classes, without Drake's systems.

For a real robot's control callback (libfranka, ur_rtde, the Baxter SDK) and for
the LeafSystems of drakeft.systems, which wrap these same classes (one
implementation). Nothing here allocates per call.

Each estimator follows the protocol of the handbook: ``initial_state()``,
``step(state, h, S, y)`` in place, ``estimate(state)``, ``excitation(state)``,
``rejected(state)`` and ``update(h, S, y)`` on an internal state. The LeafSystem
wrapper is drakeft.systems.estimators.EstimatorSystem. The controller
(``AdaptiveFiniteTimeController``) has ``torque(t, q, qdot, q_d, qdot_d,
qddot_d, parameter_target)`` for callbacks and ``step(...)`` on caller-owned
state; drakeft.systems.controllers.AdaptiveFiniteTimeController wraps it.
"""

from drakeft.online.controllers import AdaptiveFiniteTimeController
from drakeft.online.estimators import FiniteTimeEstimator

__all__ = ["AdaptiveFiniteTimeController", "FiniteTimeEstimator"]

# The kinematic laws (helper kin): plain classes wrapped by drakeft.systems.kinematic.
from drakeft.online.kinematic import (  # noqa: E402
    FiniteTimeKinematicLaw,
    GradientKinematicLaw,
    KinematicRLSLaw,
    KinematicSampleFilter,
)

__all__ += [
    "FiniteTimeKinematicLaw",
    "GradientKinematicLaw",
    "KinematicRLSLaw",
    "KinematicSampleFilter",
]
