"""A payload's 10 inertial parameters and the vendors' form (mass, centre of
mass in the flange frame, 3 x 3 inertia about the centre of mass), with the
physical-set check of a declared payload (issue 23).

Layer: numerics (numpy and drakeft.online; no systems).
"""

from __future__ import annotations

import math

import numpy as np

from drakeft.online.natural import phi_from_pseudo_inertia, pseudo_inertia

__all__ = [
    "check_payload",
    "inertia_matrix",
    "numbers",
    "payload_from_parameters",
    "payload_parameters",
]


def numbers(key: str, value, n: int) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{key} must be {n} numbers, got {value!r}") from None
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{key} must be {n} finite numbers, got {value!r}")
    return arr


def inertia_matrix(six) -> np.ndarray:
    """The symmetric 3 x 3 inertia (kg m^2) from its six entries in Drake's
    order (ixx, iyy, izz, ixy, ixz, iyz)."""
    ixx, iyy, izz, ixy, ixz, iyz = (float(x) for x in six)
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def check_payload(mass, com, inertia, where: str = "payload"):
    """(mass, com (3,), I_c (3, 3)) after checks; ValueError naming the key.

    mass (kg) >= 0 (0: no payload), com (m, flange frame), inertia [ixx, iyy,
    izz, ixy, ixz, iyz] (kg m^2) about the centre of mass in the flange frame:
    zero for a point mass, else its principal moments >= 0 with the triangle
    inequalities I_j + I_k >= I_l (the physical set)."""
    try:
        m = float(mass)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: mass must be a number, got {mass!r}") from None
    if not math.isfinite(m) or m < 0:
        raise ValueError(f"{where}: mass must be finite and >= 0 kg, got {mass!r}")
    c = numbers(f"{where}: com", com, 3)
    I = inertia_matrix(numbers(f"{where}: inertia", inertia, 6))
    moments = np.linalg.eigvalsh(I)
    tol = 1e-12 * max(1.0, float(np.abs(moments).max()))
    if moments[0] < -tol or moments.sum() - 2.0 * moments[-1] < -tol:
        raise ValueError(
            f"{where}: inertia {np.asarray(inertia, float).tolist()} is outside the "
            "physical set (principal moments must be >= 0 and satisfy "
            "I1 + I2 >= I3)"
        )
    if m == 0.0 and np.any(I != 0.0):
        raise ValueError(f"{where}: inertia must be 0 when mass is 0 (a release)")
    return m, c, I


def _T(X_BF) -> np.ndarray:
    R, p = X_BF
    T = np.eye(4)
    T[:3, :3] = np.asarray(R, float)
    T[:3, 3] = np.asarray(p, float)
    return T


def payload_parameters(mass, com, inertia_c, X_BF) -> np.ndarray:
    """phi_p (10) in the last link's frame B from (mass, com_F, I_c (3, 3) in F)
    and X_BF = (R_BF (3, 3), p_BF (3,)), via P_B = T_BF P_F T_BF^T."""
    m = float(mass)
    c = np.asarray(com, float)
    I_c = np.asarray(inertia_c, float)
    S_c = 0.5 * np.trace(I_c) * np.eye(3) - I_c
    P_F = np.zeros((4, 4))
    P_F[:3, :3] = S_c + m * np.outer(c, c)
    P_F[:3, 3] = P_F[3, :3] = m * c
    P_F[3, 3] = m
    T = _T(X_BF)
    return phi_from_pseudo_inertia(T @ P_F @ T.T)


def payload_from_parameters(phi_p, X_BF) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass (kg), com in F (m), I_c (3, 3) about the centre of mass in F,
    kg m^2) from phi_p in B; com and I_c are NaN when the mass is not > 0."""
    Tinv = np.linalg.inv(_T(X_BF))
    P_F = Tinv @ pseudo_inertia(np.asarray(phi_p, float)) @ Tinv.T
    m = float(P_F[3, 3])
    if not m > 0:
        return m, np.full(3, np.nan), np.full((3, 3), np.nan)
    c = P_F[:3, 3] / m
    S_c = P_F[:3, :3] - m * np.outer(c, c)
    return m, c, np.trace(S_c) * np.eye(3) - S_c
