"""The mapping between a robot driver's LCM messages and drakeft's signals.

One class per driver protocol, with the same small interface, so that another
arm is one more file registered in :data:`PROTOCOLS` (the iiwa through
drake-iiwa-driver, ``lcmt_iiwa_status`` / ``lcmt_iiwa_command`` at 200 Hz, is
drakeft.drive.iiwa):

    name, robots, num_joints, period, default_prefix
    channels(prefix) -> (status channel, command channel)
    decode_status(bytes) -> Status;  encode_status(...) -> bytes  (sim-driver)
    encode_command(utime, torque, position) -> bytes (position: the answered
        status's q, which the iiwa's command carries);  decode_command(bytes)
    start_guard: seconds of status before the first command (iiwa 0.25)
    command_receiver(), status_sender(): Drake's blocks for the sim-driver

The Panda follows RobotLocomotion/drake-franka-driver (franka_driver.cc), the
driver Drake's ``lcmt_panda_*`` messages are made for:

- channels ``PANDA_STATUS`` and ``PANDA_COMMAND`` (its flag defaults), 1 kHz
  (libfranka's control rate);
- status ``utime`` is the driver's system clock (us) when it publishes, and
  ``robot_utime`` the robot's own clock (ms x 1000): drakeft orders samples by
  ``robot_utime`` (monotonic, one period apart) and echoes ``utime`` in the
  command it answers with;
- in torque mode the driver takes a command only with ``control_mode_expected
  == CONTROL_MODE_TORQUE``, no positions or velocities and ``num_joint_torque
  == 7``, and drops it once ``|now - command.utime| > expire_sec`` (0.1 s by
  default, 0.05 s in its README), holding the arm with gravity compensation and
  joint damping. Echoing the status's ``utime`` makes that expiry the age of
  the status the command answers;
- libfranka adds its own gravity compensation to every torque it is sent; with
  ``--remove_gravity_compensation`` the driver first subtracts its model's
  gravity from the command. So a command carries gravity only for a driver run
  with that flag (drakeft drive ``--gravity command``); otherwise drakeft
  subtracts its model's gravity itself (``--gravity robot``, the default).

Layer: numerics (the lcmt_* message classes of the drake wheel; no systems).
"""

from __future__ import annotations

import struct

import numpy as np

from drakeft.drive.iiwa import IiwaProtocol
from drakeft.drive.messages import Command, LcmProtocol, Status

__all__ = [
    "Command",
    "IiwaProtocol",
    "PROTOCOLS",
    "PandaProtocol",
    "Status",
    "protocol_for_robot",
]


class PandaProtocol(LcmProtocol):
    """Franka Panda through drake-franka-driver (torque mode)."""

    name = "panda"
    #: drakeft robots (drakeft.robots.ROBOTS names) this driver drives.
    robots = ("panda",)
    num_joints = 7
    #: Status period of the driver (s).
    period = 1e-3
    default_prefix = "PANDA"
    #: Joint damping of the driver's hold (N m s/rad), drake-franka-driver's
    #: SetGainsForJointStiffnessErrorToTorque kd.
    hold_damping = (37.5, 50.0, 37.5, 25.0, 5.0, 3.75, 2.5)
    #: No command guard after the first status (the iiwa driver has one).
    start_guard = 0.0
    #: libfranka's torque-rate limit (N m/s per joint).
    torque_rate_limit = 1000.0

    def __init__(self):
        from drake import lcmt_panda_command, lcmt_panda_status

        self._status_type = lcmt_panda_status
        self._command_type = lcmt_panda_command
        self._torque_mode = lcmt_panda_status.CONTROL_MODE_TORQUE
        self._command = lcmt_panda_command()
        self._command.num_joint_position = 0
        self._command.num_joint_velocity = 0
        self._command.num_joint_torque = self.num_joints
        self._command.control_mode_expected = self._torque_mode
        # The torque-mode command's bytes, packed in one call (what
        # lcmt_panda_command.encode writes, field by field, through a BytesIO:
        # a fifth of the drive's own Python time per status).
        n = self.num_joints
        self._command_struct = struct.Struct(f">8sqiii{n}db")
        self._fingerprint = lcmt_panda_command._get_packed_fingerprint()

    def decode_status(self, data: bytes) -> Status:
        """Raises ValueError on a message that does not decode."""
        msg = self._status_type.decode(data)
        return Status(
            int(msg.robot_utime),
            int(msg.utime),
            np.array(msg.joint_position, dtype=float),
            np.array(msg.joint_velocity, dtype=float),
            np.array(msg.joint_torque, dtype=float),
        )

    def encode_command(self, utime: int, torque, position=None) -> bytes:
        """A torque-mode lcmt_panda_command (torque in N m; ``position``, the
        answered status's q, is not sent in torque mode)."""
        return self._command_struct.pack(
            self._fingerprint,
            int(utime),
            0,  # num_joint_position
            0,  # num_joint_velocity
            self.num_joints,
            *np.asarray(torque, dtype=float).tolist(),
            self._torque_mode,
        )

    def decode_command(self, data: bytes) -> Command:
        msg = self._command_type.decode(data)
        valid = (
            msg.control_mode_expected == self._torque_mode
            and msg.num_joint_position == 0
            and msg.num_joint_velocity == 0
            and msg.num_joint_torque == self.num_joints
        )
        torque = np.array(msg.joint_torque, dtype=float) if valid else None
        return Command(int(msg.utime), torque, bool(valid))

    def status_message(self, msg, utime: int, stamp_us: int) -> bytes:
        """Encodes a PandaStatusSender output with the driver's stamps."""
        msg.utime = int(utime)
        msg.robot_utime = int(stamp_us)
        return msg.encode()

    def command_receiver(self):
        """Drake's PandaCommandReceiver in torque mode."""
        from pydrake.manipulation import PandaCommandReceiver, PandaControlMode

        return PandaCommandReceiver(self.num_joints, PandaControlMode.kTorque)

    def status_sender(self):
        from pydrake.manipulation import PandaStatusSender

        return PandaStatusSender(self.num_joints)

    def command_message(self, data: bytes):
        """The decoded message object (for PandaCommandReceiver's input)."""
        return self._command_type.decode(data)

    def zero_command_message(self):
        """A valid torque-mode command of zero torque (the receiver's input
        while the driver holds)."""
        msg = self._command_type()
        msg.num_joint_position = 0
        msg.num_joint_velocity = 0
        msg.num_joint_torque = self.num_joints
        msg.joint_torque = [0.0] * self.num_joints
        msg.control_mode_expected = self._torque_mode
        return msg


#: Driver protocols by name: one file each.
PROTOCOLS = {"panda": PandaProtocol, "iiwa": IiwaProtocol}


def protocol_for_robot(robot: str):
    """The protocol (an instance) that drives the drakeft robot ``robot`` (a
    protocol's robot name, or that name + "_" + anything: an identified model
    of the arm), or raises KeyError naming the robots that have one."""
    for cls in PROTOCOLS.values():
        # "panda" or a model of that arm named after it ("panda_identified",
        # the identified_robot.yaml of drakeft identify).
        if any(robot == r or robot.startswith(f"{r}_") for r in cls.robots):
            return cls()
    known = sorted(r for cls in PROTOCOLS.values() for r in cls.robots)
    raise KeyError(
        f"no LCM driver protocol for robot {robot!r} (drivable: {', '.join(known)})"
    )
