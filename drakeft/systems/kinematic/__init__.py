"""Kinematic-parameter estimation blocks (paper Section III-A, eqs. 3 and 7-12).

Discrete-time or stateless blocks, wired as

    plant state --> KinematicRegressor --position_regressor--> KinematicFilter
    measured x --------------------------------------------->  KinematicFilter
    KinematicFilter --filtered_regressor, filtered_velocity--> estimator

where the estimator is a FiniteTimeKinematicEstimator (eq. 12) or the
GradientKinematicEstimator baseline (the paper's filtered-velocity form), or,
in the position form, without the filter:

    plant state --> KinematicRegressor --position_regressor--> estimator
    measured x ---------------------------measured_position--> estimator

with PositionKinematicEstimator (the law (12) on W and x - x0) or
KinematicRLSEstimator (either form). Every estimator has the same outputs
(estimated_parameters, excitation, residual_norm, rejected_count, information);
the position form's inputs are those of KinematicFilter, so it replaces the
filter and estimator pair.

Sampled-data scheme (why the filter takes the *position* regressor). With
x = W(q) theta + x0(q) (eq. 1-2, linear in the DH lengths) and R = dW/dt
(eq. 3), eq. (8)-(9) needs R_f theta = xdot_f, with xdot_f = (x - x_f)/l1.
In continuous time that holds if R and x are filtered by the same filter with
consistent initial conditions. In discrete time a sampled R is not the exact
derivative of the sampled W, so filtering R and x separately leaves a residual
T - D theta of order 1e-3 (NOTES.md), and the badly conditioned D turns it into
centimetres of parameter error. KinematicFilter therefore filters the augmented
position regressor W_a = [W, x0] and the measured x with one and the same exact
discrete filter and defines

    R_f,k := (W_k - W_f,k) / l1,   xdot_f,k := ((x_k - x0_k) - (x_f,k - x0_f,k)) / l1.

Since the filter is linear and theta is constant, x_f = W_f theta + x0_f holds
to rounding when x = W theta + x0, so R_f theta = xdot_f at every sample, and
then T = D theta to rounding. R_f,k - a R_f,k-1 = (W_k - W_k-1)/l1: this is eq.
(9) driven by the exact finite difference of W instead of the sampled R.

The blocks wrap the Drake-free laws of drakeft.online.kinematic (their
kernels are in drakeft.kernels.kinematic). One module per block:

- :mod:`.regressor`: KinematicRegressor (and PositionRegressorSampler, its W_a);
- :mod:`.filter`: KinematicFilter (optionally evaluating W_a of a chain itself);
- :mod:`.estimator`: KinematicEstimatorBase, FiniteTimeKinematicEstimator (either
  form; PositionKinematicEstimator is its position form),
  GradientKinematicEstimator;
- :mod:`.rls`: KinematicRLSEstimator.

Layer: systems. Imports numerics (drakeft.kinematics) and drakeft.online.
"""

from drakeft.systems.kinematic.estimator import (
    FORMS,
    FiniteTimeKinematicEstimator,
    GradientKinematicEstimator,
    KinematicEstimatorBase,
    PositionKinematicEstimator,
)
from drakeft.systems.kinematic.filter import KinematicFilter
from drakeft.systems.kinematic.regressor import (
    KinematicRegressor,
    PositionRegressorSampler,
)
from drakeft.systems.kinematic.rls import KinematicRLSEstimator

__all__ = [
    "FORMS",
    "FiniteTimeKinematicEstimator",
    "GradientKinematicEstimator",
    "KinematicEstimatorBase",
    "KinematicFilter",
    "KinematicRLSEstimator",
    "KinematicRegressor",
    "PositionKinematicEstimator",
    "PositionRegressorSampler",
]
