"""The finite-time estimator's kernels (Section III-B, eqs. (13), (17)-(23)).

Layer: kernels (numpy, numba and math only). drakeft.online.estimators.
FiniteTimeEstimator steps ``ft_step``; the fused paper block
drakeft.systems.dynamic_estimator.DynamicFiniteTimeEstimator calls ``ft_update``.
"""

from __future__ import annotations

from numba import njit

from drakeft.kernels.linalg import (
    accumulate_information,
    all_finite,
    cholesky,
    cholesky_solve,
)

__all__ = ["estimator_update", "ft_step", "ft_update", "information_step_kernel"]


@njit(cache=True)
def information_step_kernel(U, B, S, tau, decay, h, shift, L, out):  # pragma: no cover
    """In place: U <- decay U + h S^T S, B <- decay B + h S^T tau; then
    out = (U + shift I)^-1 B by Cholesky (L is workspace). Returns
    (min diag L / max diag L)^2, or -1 if U + shift I is not positive definite."""
    accumulate_information(U, B, S, tau, decay, h)
    rcond = cholesky(U, L, shift)
    if rcond < 0.0:
        return rcond
    cholesky_solve(L, B, out)
    return rcond


@njit(cache=True)
def estimator_update(info, S, tau, decay_step, h, eta, p, L, qb):  # pragma: no cover
    """One update of the state vector info = [vec(U); B; held; decay] in place;
    writes Q B_c into ``qb`` if the solve succeeds. Returns the diagonal ratio of
    the Cholesky factor (-1: not PD, -2: non-finite data)."""
    finite = all_finite(tau) and all_finite(S)
    m = p * p + p
    decay = info[m + 1] * decay_step
    U = info[: p * p].reshape((p, p))
    B = info[p * p : m]
    held = info[m]
    if finite:
        rcond = information_step_kernel(U, B, S, tau, decay_step, h, decay * eta, L, qb)
    else:
        for k in range(m):
            info[k] *= decay_step
        rcond = -2.0
        held += 1.0
    if rcond < 0.0 and finite:
        held += 1.0
    info[m] = held
    info[m + 1] = decay
    return rcond


@njit(cache=True)
def ft_update(
    info, S, y, decay_step, h, eta, rcond_min, L, solution, estimate
):  # pragma: no cover
    """One sample of the FT estimator, in place: (13) on info = [vec(U) (row-major);
    B; held count; e^{-delta t}], then the solve of (18)-(19) into the workspace
    ``solution`` (P,), copied into ``estimate`` (P,) if it is finite and its
    Cholesky diagonal ratio squared is >= rcond_min; otherwise the estimate is held
    and the sample counted in info's held entry. decay_step = e^{-delta h},
    eta of Q0 = eta I, L (P, P) workspace.

    Returns True if the estimate was updated. The kernel of both
    FiniteTimeEstimator and drakeft.systems.dynamic_estimator's fused block."""
    p = solution.shape[0]
    rcond = estimator_update(info, S, y, decay_step, h, eta, p, L, solution)
    finite = all_finite(solution)
    if rcond >= rcond_min and finite:
        for j in range(p):
            estimate[j] = solution[j]
        return True
    if rcond >= 0.0:
        info[p * p + p] += 1.0  # ill-conditioned: keep the previous estimate, count it
    return False


@njit(cache=True)
def ft_step(
    state, S, y, decay_step, h, eta, rcond_min, L, solution
):  # pragma: no cover
    """FiniteTimeEstimator.step on state = [vec(U); B; held; decay; estimate].

    Returns True if the estimate was updated."""
    m = solution.shape[0] * (solution.shape[0] + 1)
    return ft_update(
        state[: m + 2], S, y, decay_step, h, eta, rcond_min, L, solution, state[m + 2 :]
    )
