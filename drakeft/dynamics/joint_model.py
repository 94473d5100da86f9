"""JointModel: which joint terms (friction, offset, armature) the model appends.

Layer: numerics (numpy only). The compiled columns are drakeft.kernels.joint_terms.
"""

from __future__ import annotations

import numpy as np

__all__ = ["JOINT_PARAMETER_LABELS", "JointModel"]


class JointModel:
    """Which joint terms the model appends to the inertial regressor.

    Per joint i the torque gains (sign convention: the parameters of a passive,
    dissipative joint are >= 0)

        tau_i += f_v,i v_i + f_c,i phi(v_i) + f_o,i + I_a,i vdot_i,

    phi(v) = tanh(v / coulomb_velocity) (the plant's smooth Coulomb term of
    drakeft.systems.friction.CoulombFriction), or sign(v) for coulomb_velocity = 0.
    I_a is the reflected rotor inertia (kg m^2) that Drake adds to the diagonal of
    the mass matrix (rotor_inertia * gear_ratio^2). Columns come in blocks of N,
    in the order viscous, Coulomb, offset, armature, after the 10 N inertial ones.

    Args:
        viscous, coulomb, offset, armature: include the term.
        coulomb_velocity: v_s (rad/s or m/s), >= 0.
    """

    def __init__(
        self,
        *,
        viscous: bool = False,
        coulomb: bool = False,
        offset: bool = False,
        armature: bool = False,
        coulomb_velocity: float = 0.0,
    ):
        vs = float(coulomb_velocity)
        if not (np.isfinite(vs) and vs >= 0.0):
            raise ValueError(f"coulomb_velocity must be finite and >= 0, got {vs!r}")
        self.viscous = bool(viscous)
        self.coulomb = bool(coulomb)
        self.offset = bool(offset)
        self.armature = bool(armature)
        self.coulomb_velocity = vs

    @property
    def terms(self) -> tuple[str, ...]:
        """Enabled terms among ("viscous", "coulomb", "offset", "armature")."""
        return tuple(
            t for t in ("viscous", "coulomb", "offset", "armature") if getattr(self, t)
        )

    def flags(self) -> np.ndarray:
        return np.array(
            [self.viscous, self.coulomb, self.offset, self.armature, 0.0], float
        ) + np.array([0, 0, 0, 0, self.coulomb_velocity])

    def __repr__(self) -> str:
        return (
            f"JointModel(terms={self.terms}, coulomb_velocity={self.coulomb_velocity})"
        )


#: Parameter-name prefixes of the joint terms.
JOINT_PARAMETER_LABELS = {
    "viscous": "fv",
    "coulomb": "fc",
    "offset": "fo",
    "armature": "Ia",
}
