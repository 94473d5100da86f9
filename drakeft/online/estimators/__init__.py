"""drakeft.online.estimators: the online estimators of the dynamic parameters,
one law per module, all Drake-free and of one protocol (see
drakeft.online.estimators.base).

- finite_time: FiniteTimeEstimator, the paper's FT estimator (Section III-B);
- gradient: GradientEstimator; rls: RlsEstimator; composite: CompositeEstimator;
  drem: DremEstimator; concurrent: ConcurrentLearningEstimator.

Their kernels are drakeft.kernels.finite_time and drakeft.kernels.estimators.
drakeft.systems.estimators.EstimatorSystem wraps any of them in a LeafSystem.
"""

from drakeft.online.estimators.base import OnlineEstimator
from drakeft.online.estimators.composite import CompositeEstimator
from drakeft.online.estimators.concurrent import ConcurrentLearningEstimator
from drakeft.online.estimators.drem import DremEstimator
from drakeft.online.estimators.finite_time import (
    FiniteTimeEstimator,
    ft_update,
    information_step,
)
from drakeft.online.estimators.gradient import GradientEstimator
from drakeft.online.estimators.rls import RlsEstimator

__all__ = [
    "CompositeEstimator",
    "ConcurrentLearningEstimator",
    "DremEstimator",
    "FiniteTimeEstimator",
    "GradientEstimator",
    "OnlineEstimator",
    "RlsEstimator",
    "ft_update",
    "information_step",
]
