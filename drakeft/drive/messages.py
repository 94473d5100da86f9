"""The decoded messages every driver protocol maps to: :class:`Status` and
:class:`Command` (drakeft.drive.protocol, drakeft.drive.iiwa).

Layer: numerics.
"""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["Command", "Status"]


@dataclasses.dataclass(frozen=True)
class Status:
    """One status message: robot stamp (us), driver utime (us), q (rad),
    v (rad/s) and measured joint torque (N m)."""

    stamp_us: int
    utime: int
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray


@dataclasses.dataclass(frozen=True)
class Command:
    """One torque command: utime (us) and joint torques (N m); ``valid`` is
    False when the message is not a torque command of the right size."""

    utime: int
    torque: np.ndarray
    valid: bool
