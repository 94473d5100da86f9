"""The iiwa protocol (drake-iiwa-driver's lcmt_iiwa_status / lcmt_iiwa_command
at 200 Hz), one more file: its bytes against Drake's IiwaCommandSender, and the
drive answering an iiwa status stream over memq:// with a 7-joint arm's model
(drakeft has no iiwa model offline: the Panda's stands in)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("drake")

from drive_loops import PANDA_CONFIG, load_text, published_bytes  # noqa: E402
from pydrake.lcm import DrakeLcm  # noqa: E402

from drakeft import cli  # noqa: E402

#: The Panda's model stands in for a 7-joint arm at the iiwa's 200 Hz.
ARM_AT_200_HZ = PANDA_CONFIG.replace("time_step: 0.001", "time_step: 0.005")


def test_command_bytes_equal_drakes_iiwa_command_sender():
    from pydrake.manipulation import IiwaCommandSender, IiwaControlMode

    from drakeft.drive.iiwa import IiwaProtocol

    dut = IiwaProtocol()
    q, tau = np.linspace(-1.0, 1.0, 7), np.linspace(-3.0, 3.0, 7)
    got = [
        published_bytes(
            IiwaCommandSender(control_mode=IiwaControlMode.kPositionAndTorque),
            dut.command_type,
            {"position": q, "torque": tau, "time": [0.123455]},
        )
    ]
    assert got[0] == dut.encode_command(123455, tau, q)
    command = dut.decode_command(got[0])
    assert command.valid and command.utime == 123455
    np.testing.assert_array_equal(command.torque, tau)


def test_drive_answers_an_iiwa_stream_after_the_start_guard(tmp_path):
    """Statuses every 5 ms of a held arm: nothing is commanded within the
    driver's 0.25-s start guard; then one command per status, echoing its
    utime, holding its measured position, within the effort limits; a
    repeated status is rejected and counted."""
    from drakeft.drive.iiwa import IiwaProtocol
    from drakeft.drive.loop import Drive

    config = load_text(tmp_path, ARM_AT_200_HZ, "arm.yaml")
    protocol = IiwaProtocol()
    lcm = DrakeLcm("memq://")
    clock = [0.0]
    dut = Drive(config, lcm, protocol=protocol, clock=lambda: clock[0])
    assert (dut.status_channel, dut.command_channel) == ("IIWA_STATUS", "IIWA_COMMAND")
    model = dut.robot.model
    q = np.asarray(model.q_ready, float)
    context = model.plant.CreateDefaultContext()
    model.plant.SetPositions(context, q)
    tau_g = -model.plant.CalcGravityGeneralizedForces(context)
    commands = []
    lcm.Subscribe(dut.command_channel, commands.append)
    stamp = [1_000_000]

    def publish():
        lcm.Publish(
            dut.status_channel,
            protocol.encode_status(stamp[0], q, np.zeros(7), tau_g),
        )
        stamp[0] += 5000
        clock[0] += 5e-3
        return False

    first = stamp[0]
    status = dut.wait_for_status(2.0, stop=publish)
    lcm.HandleSubscriptions(0)
    assert commands == []
    assert status.stamp_us - first >= 250_000
    dut.start(status)
    for _ in range(40):
        publish()
        lcm.HandleSubscriptions(0)
        dut.poll()
    lcm.HandleSubscriptions(0)
    assert dut.stopped_by is None, dut.stop_reason
    assert len(commands) == dut.commands == 41
    last = protocol.command_type.decode(commands[-1])
    assert last.utime == stamp[0] - 5000
    np.testing.assert_array_equal(last.joint_position, q)
    assert np.all(np.abs(last.joint_torque) <= model.effort_limit)
    lcm.Publish(
        dut.status_channel,
        protocol.encode_status(stamp[0] - 5000, q, np.zeros(7), tau_g),
    )
    lcm.HandleSubscriptions(0)
    dut.poll()
    assert dut.stamps.stale == 1 and dut.commands == 41


def test_sim_driver_refuses_the_iiwa(capsys):
    assert cli.main(["sim-driver", "--robot", "iiwa", "--lcm", "memq://"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "simulates panda only" in err
