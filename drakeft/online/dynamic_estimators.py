"""The online estimators of the dynamic parameters other than the paper's FT
estimator, under their old module name (kept for user code).

They live in the package drakeft.online.estimators, one law per module.
"""

from drakeft.online.estimators.composite import CompositeEstimator
from drakeft.online.estimators.concurrent import ConcurrentLearningEstimator
from drakeft.online.estimators.drem import DremEstimator
from drakeft.online.estimators.gradient import GradientEstimator
from drakeft.online.estimators.rls import RlsEstimator

__all__ = [
    "CompositeEstimator",
    "ConcurrentLearningEstimator",
    "DremEstimator",
    "GradientEstimator",
    "RlsEstimator",
]
