"""The KUKA iiwa through drake-iiwa-driver: ``lcmt_iiwa_status`` and
``lcmt_iiwa_command`` at 200 Hz, the second protocol of
:data:`drakeft.drive.protocol.PROTOCOLS` (same interface as PandaProtocol).

From RobotLocomotion/drake-iiwa-driver (kuka-driver/kuka_driver.cc):

- channels ``IIWA_STATUS`` and ``IIWA_COMMAND``, period 5 ms (kTimeStep);
- the status has one stamp, ``utime``: the robot's FRI timestamp converted to
  the host's clock by a time-sync filter (-1 until it has 200 measurements);
  drakeft orders statuses by it and echoes it in the command;
- ``joint_velocity_estimated`` is the driver's 40-Hz low-pass of position
  differences; ``joint_torque_measured`` the robot's measured torque;
- a command carries ``joint_position`` (always read: num_joints >= 7) and,
  for torque, ``num_torques`` = 7 and ``joint_torque``; drakeft sends the
  measured position of the status it answers (FRI's torque mode holds the
  commanded position) with its torque: Drake's IiwaCommandSender in
  kPositionAndTorque mode, byte for byte (tests/drive/test_iiwa.py);
- the driver aborts on a command received within ``--start_command_guard``
  (0.25 s) of its first status: :attr:`IiwaProtocol.start_guard`, which
  ``Drive.wait_for_status`` waits out before the first command;
- FRI compensates gravity itself: the drive's ``--gravity robot``.

drakeft has no iiwa model offline (drakeft.robots holds none and Drake's
models are fetched on demand), so there is no iiwa sim-driver; the protocol is
tested over memq:// with a 7-joint arm's model (tests/drive/test_iiwa.py).

Layer: numerics (the lcmt_* message classes of the drake wheel; no systems).
"""

from __future__ import annotations

import numpy as np

from drakeft.drive.messages import Command, LcmProtocol, Status

__all__ = ["IiwaProtocol"]


class IiwaProtocol(LcmProtocol):
    """KUKA LBR iiwa through drake-iiwa-driver (position + torque commands)."""

    name = "iiwa"
    #: drakeft robots (drakeft.robots.ROBOTS names) this driver drives.
    robots = ("iiwa",)
    num_joints = 7
    #: Status period of the driver (s): FRI at 200 Hz.
    period = 5e-3
    default_prefix = "IIWA"
    #: The driver's start guard (s): no command this soon after its first
    #: status (it aborts otherwise).
    start_guard = 0.25
    #: Joint damping of a simulated hold (N m s/rad); not the driver's (FRI
    #: holds the commanded position itself).
    hold_damping = (10.0, 10.0, 10.0, 10.0, 2.0, 2.0, 1.0)
    #: Torque-rate limit drakeft applies (N m/s per joint); FRI has its own
    #: torque monitoring, no documented rate: the Panda's libfranka figure.
    torque_rate_limit = 1000.0

    def __init__(self):
        from drake import lcmt_iiwa_command, lcmt_iiwa_status

        self._status_type = lcmt_iiwa_status
        self._command_type = lcmt_iiwa_command
        self._command = lcmt_iiwa_command()
        self._command.num_joints = self.num_joints
        self._command.num_torques = self.num_joints

    def decode_status(self, data: bytes) -> Status:
        """Raises ValueError on a message that does not decode."""
        msg = self._status_type.decode(data)
        return Status(
            int(msg.utime),
            int(msg.utime),
            np.array(msg.joint_position_measured, dtype=float),
            np.array(msg.joint_velocity_estimated, dtype=float),
            np.array(msg.joint_torque_measured, dtype=float),
        )

    def encode_command(self, utime: int, torque, position=None) -> bytes:
        """An lcmt_iiwa_command: the position to hold (the answered status's
        measured q; zeros before a status) and the torque (N m)."""
        msg = self._command
        msg.utime = int(utime)
        q = np.zeros(self.num_joints) if position is None else position
        msg.joint_position = [float(x) for x in q]
        msg.joint_torque = [float(x) for x in torque]
        return msg.encode()

    def decode_command(self, data: bytes) -> Command:
        msg = self._command_type.decode(data)
        valid = (
            msg.utime != -1
            and msg.num_joints == self.num_joints
            and msg.num_torques == self.num_joints
        )
        torque = np.array(msg.joint_torque, dtype=float) if valid else None
        return Command(int(msg.utime), torque, bool(valid))

    def encode_status(self, utime: int, q, v, tau) -> bytes:
        """An lcmt_iiwa_status as the driver publishes it (the commanded,
        ipo and external fields zero); for tests and stand-ins."""
        msg = self._status_type()
        n = self.num_joints
        msg.utime = int(utime)
        msg.num_joints = n
        msg.joint_position_measured = [float(x) for x in q]
        msg.joint_velocity_estimated = [float(x) for x in v]
        msg.joint_torque_measured = [float(x) for x in tau]
        for name in (
            "joint_position_commanded",
            "joint_position_ipo",
            "joint_torque_commanded",
            "joint_torque_external",
        ):
            setattr(msg, name, [0.0] * n)
        return msg.encode()
