"""The robust term tau_r of eq. (27) and its forms.

Layer: online. Imports numpy and math only.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["ROBUST_TERMS", "check_robust", "robust_term"]

#: The forms of the robust term (see robust_term).
ROBUST_TERMS = ("sign", "boundary_layer", "none")


def check_robust(robust: str) -> None:
    """ValueError unless ``robust`` is one of ROBUST_TERMS."""
    if robust not in ROBUST_TERMS:
        raise ValueError(f"robust term must be one of {ROBUST_TERMS}, got {robust!r}")


def robust_term(e_s, K2, form: str, boundary_layer: float = 0.0) -> np.ndarray:
    """The robust term tau_r of eq. (27) (N m).

    - ``"sign"``: the literal tau_r = -K2 e_s/||e_s|| (0 at e_s = 0).
    - ``"boundary_layer"``: tau_r = -K2 e_s / max(||e_s||, epsilon), equal to the
      literal term outside the layer ||e_s|| <= epsilon and linear (a damping of
      K2/epsilon) inside it, so a sampled loop does not chatter. epsilon is
      ``boundary_layer`` (rad/s); see drakeft.experiments.dynamic for how it is
      sized from the control period.
    - ``"none"``: tau_r = 0.
    """
    if form == "none":
        return np.zeros_like(e_s)
    norm = math.sqrt(float(e_s @ e_s))
    if form == "sign":
        return -K2 * e_s / norm if norm > 0.0 else np.zeros_like(e_s)
    if form == "boundary_layer":
        return -K2 * e_s / max(norm, boundary_layer)
    raise ValueError(f"robust term must be one of {ROBUST_TERMS}, got {form!r}")
