"""Projections of a payload's 10 parameters onto the pseudo-inertia cone
{P >= 0} (physically consistent estimates; issue 23): the Frobenius one and
the one in the metric of the estimator's information (compiled in
drakeft.kernels.payload_projection; the numpy reference here).

Layer: numerics (numpy and drakeft.online; no systems).
"""

from __future__ import annotations

import numpy as np

from drakeft.kernels.payload_projection import weighted_projection_kernel
from drakeft.online.natural import phi_from_pseudo_inertia, pseudo_inertia

__all__ = [
    "project_to_cone",
    "project_to_cone_weighted",
    "weighted_projection",
    "weighted_projection_reference",
]


def project_to_cone(phi) -> tuple[np.ndarray, bool]:
    """(phi on {P >= 0}, whether it moved): the negative eigenvalues of the
    pseudo-inertia set to 0 (the nearest P >= 0 in the Frobenius norm)."""
    P = pseudo_inertia(phi)
    w, V = np.linalg.eigh(P)
    if w[0] >= 0.0:
        return np.asarray(phi, float), False
    return phi_from_pseudo_inertia((V * np.maximum(w, 0.0)) @ V.T), True


_TRIL = np.tril_indices(4)


def project_to_cone_weighted(
    phi, W, iterations: int = 8, start=None
) -> tuple[np.ndarray, bool]:
    """See :func:`weighted_projection`; returns (x, moved)."""
    x, moved, _ = weighted_projection(phi, W, iterations, start)
    return x, moved


def weighted_projection(phi, W, iterations: int = 8, start=None):
    """``weighted_projection_reference`` compiled
    (drakeft.kernels.payload_projection; equal to ~1e-13,
    tests/payload/test_inertia_prior.py): (x, moved, L or None)."""
    phi = np.ascontiguousarray(phi, float)
    W = np.ascontiguousarray(W, float)
    use = start is not None
    L0 = np.ascontiguousarray(start, float) if use else _NO_START
    x, moved, L = weighted_projection_kernel(phi, W, int(iterations), L0, use)
    return x, bool(moved), (L if moved else None)


_NO_START = np.zeros((4, 4))


def weighted_projection_reference(phi, W, iterations: int = 8, start=None):
    """(phi on {P >= 0}, whether it moved): the nearest point in the metric of
    W (10 x 10, symmetric positive semidefinite: the FT information U),

        min (x - phi)^T W (x - phi)  subject to  P(x) >= 0,

    the maximum-likelihood consistent estimate when phi's error is Gaussian
    with information W: it moves phi along its poorly informed directions and
    keeps the well informed ones (the Frobenius projection ``project_to_cone``
    does not). Solved over P = L L^T (L lower triangular, 10 entries: every
    iterate is on the cone) by damped Gauss-Newton from the Frobenius
    projection (its zero eigenvalues lifted to 1e-6 x the largest), keeping an
    iterate only when it lowers the cost. ``start``: a lower-triangular L0 to
    start from instead when its cost is lower (the previous sample's: warm
    start). Returns (x, moved, L) with L the factor reached (None if not
    moved). The cost reached, against Drake's
    SDP solution (tests/payload/test_experiment.py), on random hard instances
    (phi far off the cone): within 1 % with 30 iterations, up to 1.9x with the
    default 8 (the online loop's; numpy ~0.7 ms per projected sample, the kernel
    adds ~10-20 us to the update: benchmarks/payload_step.py; the Frobenius
    projection's cost is 1.5-4.5x). It is never worse than the start."""
    phi = np.asarray(phi, float)
    P = pseudo_inertia(phi)
    w, V = np.linalg.eigh(P)
    if w[0] >= 0.0:
        return phi, False, None
    top = max(float(w[-1]), 1e-12)
    P0 = (V * np.maximum(w, 1e-6 * top)) @ V.T
    L = np.linalg.cholesky(P0)
    W = 0.5 * (np.asarray(W, float) + np.asarray(W, float).T)
    W = W + 1e-12 * max(1.0, float(np.trace(W))) * np.eye(10)

    def residual(L):
        return phi_from_pseudo_inertia(L @ L.T) - phi

    r = residual(L)
    cost = float(r @ W @ r)
    if start is not None:
        r0 = residual(start)
        c0 = float(r0 @ W @ r0)
        if c0 < cost:
            L, r, cost = np.array(start, float), r0, c0
    mu = 1e-6 * float(np.trace(W))
    E = np.zeros((10, 4, 4))
    E[np.arange(10), _TRIL[0], _TRIL[1]] = 1.0
    for _ in range(iterations):
        dP = E @ L.T
        dP = dP + np.swapaxes(dP, -1, -2)
        J = phi_from_pseudo_inertia(dP).T  # (10 params, 10 entries of L)
        A = J.T @ W @ J
        g = J.T @ W @ r
        step = np.linalg.solve(A + mu * np.eye(10), -g)
        L_new = L.copy()
        L_new[_TRIL] += step
        r_new = residual(L_new)
        c_new = float(r_new @ W @ r_new)
        if c_new < cost:
            L, r, cost, mu = L_new, r_new, c_new, mu * 0.3
        else:
            mu *= 10.0
    return phi_from_pseudo_inertia(L @ L.T), True, L
