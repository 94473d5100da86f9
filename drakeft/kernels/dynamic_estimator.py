"""The compiled update of drakeft.systems.dynamic_estimator.DynamicFiniteTimeEstimator:
the regressor, the step of (13), the solve of (18)-(19) and the hold logic, in one
kernel on the block's state groups.

Layer: kernels (numpy, numba and math only).
"""

from __future__ import annotations

import numba
import numpy as np

from drakeft.kernels.finite_time import ft_update
from drakeft.kernels.slotine_li import ne_core as slotine_li_kernel

__all__ = ["estimator_sample"]


@numba.njit(cache=True)
def estimator_sample(
    x, vdot, tau, consts, cols, C, W, YW, S_full, S, L, solution, info, qb
):  # pragma: no cover
    """One update of DynamicFiniteTimeEstimator in place on its state: the
    regressor S_k = S(q_k, qdot_k, qddot_k)[:, cols] (eq. 6), then the step of (13),
    the solve of (18)-(19) and the hold logic (drakeft.online.estimators.ft_update).

    x = [q; qdot]; consts = (e^{-delta h}, h, eta, min_reciprocal_condition);
    C, W, YW are InertialRegressor.chain (the ChainModel), S_full (N, 10N), S (N, P),
    L (P, P) and ``solution`` (P,) workspaces. info is the state group [vec(U_c);
    B_c; held; e^{-delta t}], qb the Q B_c group: written only if the solve is
    accepted (otherwise the previous Q B_c is held and counted). Returns True if
    Q B_c was updated.
    """
    n = tau.shape[0]
    p = cols.shape[0]
    if slotine_li_kernel(x[:n], x[n:], x[n:], vdot, C, S_full, W, YW) == 0:
        for i in range(n):
            for j in range(p):
                S[i, j] = S_full[i, cols[j]]
    else:
        S[:, :] = np.nan  # ft_update skips the sample and counts it
    return ft_update(
        info, S, tau, consts[0], consts[1], consts[2], consts[3], L, solution, qb
    )
