"""The payload's inertia prior (issue 23): a body within r of its centre of
mass (drakeft.payload.estimator.PayloadEstimator's ``prior_radius``).

Layer: numerics (numpy only).
"""

from __future__ import annotations

import numpy as np

__all__ = ["GATE", "INERTIA", "inertia_prior"]

#: The inertia coordinates of phi (I_o about the body origin: ixx, ixy, ixz,
#: iyy, iyz, izz), the only ones the inertia prior weighs.
INERTIA = np.arange(4, 10)
#: the inertia prior is on once the mass estimate is this many of its
#: standard deviations above 0 (without the gate the parallel-axis term of a
#: noisy small mass made Baxter track 2-3x worse after a pick-up)
GATE = 3.0


def inertia_prior(phi, radius: float) -> tuple[np.ndarray, float]:
    """(phi_0 (10,), sigma (kg m^2)): the prior of ``PayloadEstimator``'s
    ``prior_radius``. phi_0 keeps phi's mass m and first moment h = m c and
    puts about the centre of mass the inertia of a body of mass m within
    ``radius`` r of its centre of mass: the second moment Sigma_c = int (x -
    c)(x - c)^T dm has trace <= m r^2, so the inertia about the centre of
    mass, I_c = tr(Sigma_c) 1 - Sigma_c, has each principal moment in [0, m
    r^2]. The prior mean is the uniform cube inscribed in that ball (half
    side r / sqrt 3: Sigma_c = m r^2 / 9 1, I_c,0 = (2 m r^2 / 9) 1), and
    sigma = 2 m r^2 / 9 its standard deviation (100 %), the same for each of
    the six entries. Carried to the body origin by the parallel-axis term
    (|h|^2 1 - h h^T) / m. m <= 0 (a release, or the estimate's transient):
    I_c,0 = 0, sigma = 0 (the inertia is the point
    mass's)."""
    phi = np.asarray(phi, float)
    m, h = float(phi[0]), phi[1:4]
    out = phi.copy()
    if not m > 0:
        out[INERTIA] = 0.0
        return out, 0.0
    sigma = 2.0 * m * float(radius) ** 2 / 9.0
    I_o = sigma * np.eye(3) + (float(h @ h) * np.eye(3) - np.outer(h, h)) / m
    out[INERTIA] = I_o[[0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2]]
    return out, sigma
