"""The estimator's initial estimate from the config's ``prior``
(drakeft.experiments.dynamic.prior.estimator_prior): an estimator of
drakeft.online that starts at Phi_0 instead of 0.

The online estimators other than FT take ``initial_estimate`` themselves. The
FT estimator's estimate is (e^{-delta t} eta I + U)^-1 B (eqs. 18-23), the
minimizer of the forgotten least squares plus e^{-delta t} eta ||Phi||^2: its
prior is centred at 0. Centred at Phi_0 instead, the minimizer of the same sum
with e^{-delta t} eta ||Phi - Phi_0||^2 is

    (e^{-delta t} eta I + U)^-1 (B + e^{-delta t} eta Phi_0),

and B + e^{-delta t} eta Phi_0 is what B becomes when it starts at eta Phi_0,
since B decays by the same e^{-delta h} as the prior term. So
:class:`PriorFiniteTimeEstimator` is FiniteTimeEstimator with B(0) = eta Phi_0
and the estimate Phi_0 at t = 0 in its initial state, the same kernel
afterwards. Its estimate is Phi_0 until data arrive and tends to the same
limit as the estimator without prior (the prior fades as e^{-delta t}). Its
information vector B is then not U Phi for exact data (it has the prior's
e^{-delta t} eta Phi_0), so a controller that reads the information
(Na2015, whose law needs B_c = U_c Phi_r) is given an estimator without it.

Layer: builders.
"""

from __future__ import annotations

import numpy as np

from drakeft.online.estimators import FiniteTimeEstimator

__all__ = ["PriorFiniteTimeEstimator", "with_prior"]


class PriorFiniteTimeEstimator(FiniteTimeEstimator):
    """FiniteTimeEstimator whose prior eta I is centred at ``initial_estimate``
    (see the module docstring); the other arguments are FiniteTimeEstimator's."""

    def __init__(self, num_parameters, num_outputs, *, initial_estimate, **kwargs):
        phi0 = np.asarray(initial_estimate, dtype=float)
        if phi0.shape != (num_parameters,) or not np.all(np.isfinite(phi0)):
            raise ValueError(
                f"initial_estimate must be finite with shape ({num_parameters},), "
                f"got shape {phi0.shape}"
            )
        self.initial_estimate = phi0.copy()
        super().__init__(num_parameters, num_outputs, **kwargs)

    def initial_state(self) -> np.ndarray:
        state = super().initial_state()
        p = self.num_parameters
        state[p * p : p * p + p] = self.initial_information * self.initial_estimate
        state[p * p + p + 2 :] = self.initial_estimate
        return state


def with_prior(estimator, initial_estimate):
    """``estimator`` (a FiniteTimeEstimator) as a PriorFiniteTimeEstimator
    with the same settings, started at ``initial_estimate``; ``estimator``
    itself when ``initial_estimate`` is None."""
    if initial_estimate is None:
        return estimator
    if type(estimator) is not FiniteTimeEstimator:
        raise TypeError(f"with_prior needs a FiniteTimeEstimator, got {estimator!r}")
    return PriorFiniteTimeEstimator(
        estimator.num_parameters,
        estimator.num_outputs,
        forgetting=estimator.forgetting,
        initial_information=estimator.initial_information,
        min_reciprocal_condition=estimator.min_reciprocal_condition,
        initial_estimate=initial_estimate,
    )
