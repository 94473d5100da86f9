"""The decoded messages every driver protocol maps to: :class:`Status` and
:class:`Command`, and :class:`LcmProtocol`, what every protocol shares
(drakeft.drive.protocol, drakeft.drive.iiwa).

Layer: numerics.
"""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["Command", "LcmProtocol", "Status"]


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


class LcmProtocol:
    """What every driver protocol shares: its LCM message types (set by the
    subclass as ``_status_type`` and ``_command_type``) and its channels
    ``{prefix}_STATUS`` and ``{prefix}_COMMAND``."""

    default_prefix = ""

    @property
    def status_type(self):
        return self._status_type

    @property
    def command_type(self):
        return self._command_type

    def channels(self, prefix: str | None = None) -> tuple[str, str]:
        """(status channel, command channel) for ``prefix`` (default:
        the protocol's ``default_prefix``)."""
        p = prefix or self.default_prefix
        return f"{p}_STATUS", f"{p}_COMMAND"
