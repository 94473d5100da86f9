"""drakeft.online: the paper's laws as plain classes, without Drake's systems.

For a real robot's control callback (libfranka, ur_rtde, the Baxter SDK) and for
the LeafSystems of drakeft.systems, which wrap these same classes (one
implementation). Nothing here allocates per call.

The estimators (drakeft.online.estimators, one law per module: the paper's
FiniteTimeEstimator, GradientEstimator, RlsEstimator, CompositeEstimator,
DremEstimator, ConcurrentLearningEstimator; ``make_estimator`` builds one by kind
from drakeft.online.registry), the natural adaptive law (NaturalAdaptiveLaw) and
the controllers are importable from here without pydrake.

Each estimator follows the protocol of the handbook: ``initial_state()``,
``step(state, h, S, y)`` in place, ``estimate(state)``, ``excitation(state)``,
``rejected(state)`` and ``update(h, S, y)`` on an internal state. The LeafSystem
wrapper is drakeft.systems.estimators.EstimatorSystem. The controller
(``AdaptiveFiniteTimeController``) has ``torque(t, q, qdot, q_d, qdot_d,
qddot_d, parameter_target)`` for callbacks and ``step(...)`` on caller-owned
state; drakeft.systems.controllers.AdaptiveFiniteTimeController wraps it.
"""

from drakeft.online.controllers import (
    AdaptiveFiniteTimeController,
    CompositeAdaptiveController,
    JointTermFeedforward,
    Na2015Controller,
    PidBaseline,
    SlotineLiController,
)
from drakeft.online.estimators import (
    CompositeEstimator,
    ConcurrentLearningEstimator,
    DremEstimator,
    FiniteTimeEstimator,
    GradientEstimator,
    RlsEstimator,
)
from drakeft.online.kinematic import (
    FiniteTimeKinematicLaw,
    GradientKinematicLaw,
    KinematicRLSLaw,
    KinematicSampleFilter,
)
from drakeft.online.natural import NaturalAdaptiveLaw
from drakeft.online.registry import ESTIMATORS, make_estimator

__all__ = [
    "ESTIMATORS",
    "AdaptiveFiniteTimeController",
    "CompositeAdaptiveController",
    "CompositeEstimator",
    "ConcurrentLearningEstimator",
    "DremEstimator",
    "FiniteTimeEstimator",
    "FiniteTimeKinematicLaw",
    "GradientEstimator",
    "GradientKinematicLaw",
    "JointTermFeedforward",
    "KinematicRLSLaw",
    "KinematicSampleFilter",
    "Na2015Controller",
    "NaturalAdaptiveLaw",
    "PidBaseline",
    "RlsEstimator",
    "SlotineLiController",
    "make_estimator",
]
