"""drakeft drive and drakeft sim-driver (issue 22): the LCM Panda loop, its
safety guards and its bad-input checks.

The closed loops run in one process on a memq:// DrakeLcm, stepped
deterministically (one sim-driver period, then the drive's answer) on a fake
clock, so they do not depend on the machine's load. The two-process tests over
udpm:// are skipped, with the reason printed, where multicast does not work.
No latency figure is asserted (benchmarks/bench_drive.py measures them).
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("drake")

from drive_loops import (  # noqa: E402
    PANDA_CONFIG,
    load_text,
    make_loop,
    published_bytes,
    run_loop,
    start_loop,
    step_loop,
)
from pydrake.lcm import DrakeLcm  # noqa: E402

from drakeft import cli  # noqa: E402
from drakeft.drive.safety import divergence  # noqa: E402

UDPM = "udpm://239.255.76.67:{port}?ttl=0"


@pytest.fixture(scope="module")
def config_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("drive") / "panda.yaml"
    path.write_text(PANDA_CONFIG)
    return path


@pytest.fixture(scope="module")
def config(config_file):
    from drakeft.configs import load_config

    return load_config(config_file)[1]


def one_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


# ----------------------------------------------------------------- the loop


def test_memq_loop_converges_and_logs(config, tmp_path):
    """The in-process memq:// variant of the loop: one command per status, the
    estimate converges, the log is readable by drakeft identify's reader."""
    from drakeft.logs import read_npz

    lcm, clock, driver, dut = run_loop(config, 4.0)
    assert dut.stopped_by is None and not dut.done
    m = dut.metrics()
    assert m["commands"] == 4001
    assert m["dropped"] == 0 and m["stale"] == 0
    assert m["final_rel_error"] < 0.05, m["final_rel_error"]
    # The drive's delay-derated gains (damping / 3.2, Gamma_d 0.24) track
    # looser than drakeft run's: 0.024 rad measured over 2-4 s (0.008 over a
    # 30-s run); the reference itself moves by radians.
    assert m["tracking_rmse_overall"] < 0.05
    assert driver.commands_received >= 4000 and driver.expired == 0
    assert not driver.holding
    path = tmp_path / "log.npz"
    np.savez(path, **dut.log_arrays())
    log = read_npz(path)
    assert log.q.shape == (4001, 7) and log.v is not None
    assert np.allclose(np.diff(log.t), 1e-3)
    assert len(log.joint_names) == 7
    data = np.load(path)
    assert data["estimate"].shape[1] == 43 and "tau_cmd" in data.files


def test_reference_blends_from_the_measured_pose(config):
    lcm, clock, driver, dut = make_loop(
        config, driver_options=dict(q0=np.array([0.1, -0.5, 0.2, -2.0, 0.1, 1.8, 0.3]))
    )
    start_loop(lcm, clock, driver, dut)
    q0 = dut.q0
    qd, vd, ad = dut.reference(0.0)
    np.testing.assert_allclose(qd, q0, atol=1e-12)
    exc = dut.excitation.evaluate(0.0)
    np.testing.assert_allclose(vd, exc[1], atol=1e-12)
    np.testing.assert_allclose(ad, exc[2], atol=1e-12)
    qd2 = dut.reference(dut.blend)[0]
    np.testing.assert_allclose(qd2, dut.excitation.evaluate(dut.blend)[0], atol=1e-12)
    # Small steps everywhere: continuous.
    t = np.linspace(0, dut.blend, 2001)
    q = np.array([dut.reference(x)[0] for x in t])
    assert np.abs(np.diff(q, axis=0)).max() < 5e-3


def test_drops_and_jitter_counted_and_the_estimate_converges(config):
    """Issue 22's fault case: 5 % of the status dropped plus 2 ms of jitter
    (1 to 3 periods of loop delay, out-of-order arrivals: stale stamps), with
    the default config: the drive's delay-derated gains (drakeft.drive.gains)
    keep the loop stable and the estimate converges; the drops are counted."""
    from drakeft.drive.sim_driver import Faults

    lcm, clock, driver, dut = run_loop(
        config, 5.0, faults=Faults(drop_status=0.05, jitter_ms=2.0, seed=1)
    )
    m = dut.metrics()
    assert m["gains"]["source"] == "drive-rule"
    assert m["stopped_by"] is None, m["stop_reason"]
    assert driver.dropped > 150
    assert m["stale"] > 100 and m["dropped"] >= driver.dropped
    assert m["final_rel_error"] < 0.05, m["final_rel_error"]


def test_gravity_modes_match_the_drivers_flag(config):
    """The torque the arm gets (the status's measured torque, one period
    later) is the drive's torque, gravity included, for both matching pairs
    of --gravity and the driver's --remove_gravity_compensation; a mismatched
    pair is off by the gravity torque."""
    gap = {}
    for gravity, remove in (("robot", False), ("command", True), ("command", False)):
        lcm, clock, driver, dut = run_loop(
            config,
            0.2,
            drive_options=dict(gravity=gravity),
            driver_options=dict(remove_gravity_compensation=remove),
        )
        tau_cmd, tau_arm = np.array(dut.log.tau_cmd), np.array(dut.log.tau)
        # The status of t_k reports the torque applied over [t_k-1, t_k],
        # the answer to the status of t_k-2 (the driver's one-period delay).
        gap[gravity, remove] = np.abs(tau_arm[2:] - tau_cmd[:-2]).max()
    # libfranka adds gravity at the pose when the command is applied, one
    # period after the pose drakeft subtracted it at: g(q_k+1) - g(q_k).
    assert gap["robot", False] < 0.1
    assert gap["command", True] < 1e-6
    assert gap["command", False] > 1.0  # g(q) of the shoulder: tens of N m


def test_sim_driver_friction_and_sensors_from_the_config(tmp_path):
    """The sim-driver's plant has the config's friction and armature and its
    status goes through the config's sensors (17-bit encoders, torque noise);
    the drive's estimator (joint-term columns too) still converges."""
    config = load_text(
        tmp_path,
        PANDA_CONFIG.replace(
            "!AdaptiveFiniteTime {}",
            "!AdaptiveFiniteTime\n  discretization: sample_rate_aware\n"
            "  nominal_inertia: urdf",
        )
        + "friction:\n  viscous: [0.5, 0.5, 0.5, 0.5, 0.2, 0.2, 0.05]\n"
        "  coulomb: [0.3, 0.3, 0.3, 0.3, 0.1, 0.1, 0.05]\n"
        "  coulomb_velocity: 0.05\n"
        "sensors:\n  encoder_resolution: 4.7936899621426287e-05\n"
        "  torque_noise_sigma: 0.05\n  seed: 0\n",
        "real.yaml",
    )
    lcm, clock, driver, dut = run_loop(config, 3.0)
    q = np.array(dut.log.q)
    steps = q / 4.7936899621426287e-05
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)
    assert "coulomb_friction" in [s.get_name() for s in driver.diagram.GetSystems()]
    m = dut.metrics()
    assert m["stopped_by"] is None
    assert dut.estimator_phi_r.size > dut.phi_r.size  # friction columns
    # 3 s is short for 62 parameters (0.13 measured; 10 s of a slower-forgetting
    # estimator: 9e-4, README).
    assert m["final_rel_error"] < 0.25, m["final_rel_error"]


def test_sim_driver_plant_has_the_robot_configs_coulomb_friction(config):
    """A robot config's coulomb_friction (an identified_robot.yaml's) is in the
    sim-driver's plant, as in drakeft run's; the config's friction.coulomb wins."""
    import dataclasses

    from pydrake.lcm import DrakeLcm

    from drakeft.drive.sim_driver import SimDriver

    fc = [0.3, 0.2, 0.1, 0.1, 0.05, 0.05, 0.02]
    robot = dataclasses.replace(config.robot, coulomb_friction=list(fc))
    mine = dataclasses.replace(config, robot=robot)
    driver = SimDriver(DrakeLcm("memq://"), "panda", mine)
    friction = driver.diagram.GetSubsystemByName("coulomb_friction")
    np.testing.assert_array_equal(friction.coulomb, fc)
    assert "coulomb_friction" not in [
        s.get_name()
        for s in SimDriver(DrakeLcm("memq://"), "panda", config).diagram.GetSystems()
    ]


def test_sim_driver_plant_has_the_robot_configs_stribeck_term(config):
    """A robot config's Stribeck term (an identified_robot.yaml's) is in the
    sim-driver's friction block, as in drakeft run's."""
    import dataclasses

    from pydrake.lcm import DrakeLcm

    from drakeft.drive.sim_driver import SimDriver
    from drakeft.robots import robot_config

    fs = [0.2, 0.1, 0.1, 0.05, 0.05, 0.02, 0.01]
    term = robot_config(
        {
            "name": "panda",
            "stribeck": {
                "excess_coulomb": fs,
                "velocity": 0.05,
                "coulomb_velocity": 0.01,
            },
        }
    ).stribeck
    robot = dataclasses.replace(config.robot, stribeck=term)
    driver = SimDriver(
        DrakeLcm("memq://"), "panda", dataclasses.replace(config, robot=robot)
    )
    friction = driver.diagram.GetSubsystemByName("coulomb_friction")
    got_fs, v_s, v_c = friction.stribeck
    np.testing.assert_array_equal(got_fs, fs)
    assert (v_s, v_c) == (0.05, 0.01)


def test_kernels_warm_before_the_first_command(config):
    """The first answer does not compile anything (a numba compile is
    seconds; the bound is loose on purpose: no latency is asserted)."""
    lcm, clock, driver, dut = run_loop(config, 0.01)
    assert dut.log.latency[0] < 1.0


def test_drops_counted_and_the_estimate_still_converges(config):
    from drakeft.drive.sim_driver import Faults

    lcm, clock, driver, dut = run_loop(
        config, 4.0, faults=Faults(drop_status=0.05, seed=3)
    )
    m = dut.metrics()
    assert m["stopped_by"] is None
    assert driver.dropped > 100
    assert m["dropped"] == driver.dropped
    assert m["final_rel_error"] < 0.05, m["final_rel_error"]


# ----------------------------------------------------------------- safety


def test_watchdog_stops_when_the_status_stops(config):
    from drakeft.drive.sim_driver import Faults

    lcm, clock, driver, dut = run_loop(
        config, 1.0, faults=Faults(stall_at=0.3), drive_options=dict(watchdog=0.01)
    )
    assert dut.stopped_by == "watchdog"
    assert 0.3 < clock.t <= 0.3 + 0.01 + 3e-3
    assert "watchdog" in dut.stop_reason
    # The log so far is kept.
    assert dut.log_arrays()["t"][-1] == pytest.approx(0.299, abs=2e-3)
    dut.finish()  # the final zero command goes out
    driver.lcm.HandleSubscriptions(0)


def test_watchdog_default_is_ten_periods(config):
    lcm, clock, driver, dut = make_loop(config)
    assert dut.watchdog.timeout == pytest.approx(10 * 1e-3)


def test_stale_and_repeated_stamps_are_rejected_and_counted(config):
    lcm, clock, driver, dut = make_loop(config)
    seen = []
    lcm.Subscribe(dut.status_channel, seen.append)
    start_loop(lcm, clock, driver, dut)
    step_loop(lcm, clock, driver, dut, 0.05)
    commands, t_diagram = dut.commands, dut.stepper.time
    estimate = dut.estimate().copy()
    lcm.Publish(dut.status_channel, seen[-1])  # repeated
    lcm.Publish(dut.status_channel, seen[-5])  # older
    lcm.HandleSubscriptions(0)
    dut.poll(clock.t)
    assert dut.stamps.stale == 2
    # Nothing was stepped or commanded on them: the estimator never saw them.
    assert dut.commands == commands
    assert dut.stepper.time == t_diagram
    np.testing.assert_array_equal(dut.estimate(), estimate)
    step_loop(lcm, clock, driver, dut, 0.01)
    assert dut.commands == commands + 10


def test_torque_is_clipped_and_rate_limited(config):
    from drakeft.drive.safety import TorqueShaper

    dut = TorqueShaper([10.0, 5.0], rate_limit=1000.0, time_step=1e-3)
    out = dut(np.array([100.0, -3.0]))
    np.testing.assert_allclose(out, [1.0, -1.0])
    for _ in range(20):
        out = dut(np.array([100.0, -3.0]))
    np.testing.assert_allclose(out, [10.0, -3.0])
    assert dut.clipped == 21 and dut.rate_limited >= 9
    # In the loop: every command within the effort limits and the rate.
    lcm, clock, driver, loop = run_loop(
        config, 0.3, drive_options=dict(torque_rate=200.0)
    )
    tau = np.array(loop.log.tau_cmd)
    effort = loop.robot.model.effort_limit
    assert np.all(np.abs(tau) <= effort + 1e-12)
    assert np.abs(np.diff(tau, axis=0)).max() <= 200.0 * 1e-3 + 1e-9
    assert loop.shaper.rate_limited > 0


def test_limit_guard_stops_the_drive(config):
    from drakeft.drive.safety import LimitGuard

    dut = LimitGuard([-1.0, -1.0], [1.0, 1.0], [2.0, 2.0])
    assert dut.check(np.zeros(2), np.zeros(2)) is None
    assert "joint 2 position" in dut.check(np.array([0.0, 1.5]), np.zeros(2))
    assert "joint 1 velocity" in dut.check(np.zeros(2), np.array([-3.0, 0.0]))
    # In the loop: a velocity limit below the excitation's stops it.
    lcm, clock, driver, loop = make_loop(config)
    loop.limits.velocity[:] = 0.05
    start_loop(lcm, clock, driver, loop)
    step_loop(lcm, clock, driver, loop, 3.0)
    assert loop.stopped_by == "limit"
    assert "velocity" in loop.stop_reason
    # The guard holds copies: the shared (cached) robot model keeps its limits.
    assert np.all(loop.robot.model.velocity_limit > 1.0)


def test_divergence_monitor_stops_the_drive(config):
    lcm, clock, driver, dut = make_loop(config)
    start_loop(lcm, clock, driver, dut)
    step_loop(lcm, clock, driver, dut, 0.02)
    # A non-finite measurement is the monitor's first check.
    bounds = dut._divergence_tracking, dut._divergence_torque
    z = np.zeros(7)
    assert divergence(z, z, z, z, *bounds) is None
    reason = divergence(np.full(7, np.nan), z, z, z, *bounds)
    assert "not finite" in reason
    big = np.zeros(7)
    big[2] = 1e6
    assert "tau_3" in divergence(z, z, z, big, *bounds)


def test_sim_driver_expires_the_command_and_holds(config):
    """The drive stops answering (killed): the sim-driver drops the command
    after expire_sec and holds the arm (gravity compensation + damping)."""
    lcm, clock, driver, dut = run_loop(
        config, 0.5, driver_options=dict(expire_sec=0.05)
    )
    assert not driver.holding and driver.expired == 0
    for _ in range(300):  # the drive is gone
        driver.step()
        clock.t += driver.period
    assert driver.expired == 1 and driver.holding
    v = driver.state()[7:]
    assert np.abs(v).max() < 0.05, v


def test_command_bytes_equal_drakes_panda_command_sender():
    """drakeft's per-status mapping encodes exactly what Drake's
    PandaCommandSender (torque mode) publishes for the same utime."""
    from pydrake.manipulation import PandaCommandSender, PandaControlMode

    from drakeft.drive.protocol import PandaProtocol

    dut = PandaProtocol()
    tau = np.linspace(-3.0, 3.0, 7)
    got = [
        published_bytes(
            PandaCommandSender(7, PandaControlMode.kTorque),
            dut.command_type,
            {"torque": tau},
            time=0.123456,
        )
    ]
    assert got[0] == dut.encode_command(123456, tau)
    command = dut.decode_command(got[0])
    assert command.valid and command.utime == 123456
    np.testing.assert_array_equal(command.torque, tau)


def test_invalid_commands_are_ignored_by_the_sim_driver(config):
    from drakeft.drive.protocol import PandaProtocol

    lcm, clock, driver, dut = make_loop(config)
    driver.start()
    msg = PandaProtocol().command_message(
        PandaProtocol().encode_command(0, np.zeros(7))
    )
    msg.control_mode_expected = 0  # not torque mode
    lcm.Publish(driver.command_channel, msg.encode())
    driver.step()
    assert driver.commands_invalid == 1 and driver.holding


# ------------------------------------------------- bad input: one line, exit 2


def test_unknown_robot_for_the_protocol(tmp_path, capsys):
    assert cli.main(["sim-driver", "--robot", "baxter", "--lcm", "memq://"]) == 2
    line = one_line(capsys.readouterr().err)
    assert "--robot" in line and "baxter" in line
    config = tmp_path / "baxter.yaml"
    config.write_text(PANDA_CONFIG.replace("panda", "baxter"))
    out = tmp_path / "out"
    code = cli.main(["drive", str(config), "--lcm", "memq://", "--out", str(out)])
    assert code == 2
    line = one_line(capsys.readouterr().err)
    assert str(config) in line and "baxter" in line
    assert not out.exists()


def test_bad_url(config_file, tmp_path, capsys):
    out = tmp_path / "out"
    for url in ("bogus://x", "udpm://10.0.0.1:7667", "udpm://239.255.76.67"):
        code = cli.main(["drive", str(config_file), "--lcm", url, "--out", str(out)])
        assert code == 2
        line = one_line(capsys.readouterr().err)
        assert "--lcm" in line and url in line
    assert cli.main(["sim-driver", "--robot", "panda", "--lcm", "bogus://"]) == 2
    assert "--lcm" in one_line(capsys.readouterr().err)
    assert not out.exists()


def test_config_that_needs_the_exact_acceleration(tmp_path, capsys):
    config = tmp_path / "accel.yaml"
    config.write_text(PANDA_CONFIG.replace("regressor: filtered", "regressor: fused"))
    out = tmp_path / "out"
    code = cli.main(["drive", str(config), "--lcm", "memq://", "--out", str(out)])
    assert code == 2
    line = one_line(capsys.readouterr().err)
    assert "estimator.regressor" in line and "acceleration" in line
    assert not out.exists()


def test_control_period_other_than_the_drivers(tmp_path, capsys):
    config = tmp_path / "fast.yaml"
    config.write_text(PANDA_CONFIG.replace("time_step: 0.001", "time_step: 0.0005"))
    code = cli.main(
        ["drive", str(config), "--lcm", "memq://", "--out", str(tmp_path / "o")]
    )
    assert code == 2
    assert "time_step" in one_line(capsys.readouterr().err)


def test_no_status_within_the_start_timeout(config_file, tmp_path, capsys):
    """memq:// of its own: no driver; nothing is commanded or written."""
    out = tmp_path / "out"
    code = cli.main(
        [
            "drive",
            str(config_file),
            "--lcm",
            "memq://",
            "--out",
            str(out),
            "--start-timeout",
            "0.3",
        ]
    )
    assert code == 2
    line = one_line(capsys.readouterr().err)
    assert "start timeout" in line and "PANDA_STATUS" in line
    assert not out.exists()


def test_signal_before_the_first_status_writes_nothing(config_file, tmp_path):
    out = tmp_path / "out"
    drive = _spawn(
        ["drive", str(config_file), "--lcm", "memq://", "--out", str(out),
         "--start-timeout", "120"]
    )  # fmt: skip
    time.sleep(8.0)  # building, or already waiting for a status
    drive.send_signal(signal.SIGTERM)
    _, err = drive.communicate(timeout=120)
    assert drive.returncode == 143, err
    assert "before the first command" in one_line(err)
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if "partial" in p.name]


def test_existing_user_folder_is_not_replaced(config_file, tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_bytes(b"my notes\n")
    code = cli.main(["drive", str(config_file), "--lcm", "memq://", "--out", str(out)])
    assert code == 2
    assert "--out" in one_line(capsys.readouterr().err)
    assert (out / "notes.txt").read_bytes() == b"my notes\n"


def test_joint_count_mismatch_commands_nothing(config):
    """A 6-joint status: DriveError before any command is published."""
    from drakeft.drive.loop import Drive, DriveError

    lcm = DrakeLcm("memq://")
    dut = Drive(config, lcm)
    commands = []
    lcm.Subscribe(dut.command_channel, commands.append)
    msg = dut.protocol.status_type()
    msg.num_joints = 6
    for name in (
        "joint_position",
        "joint_position_desired",
        "joint_velocity",
        "joint_velocity_desired",
        "joint_acceleration_desired",
        "joint_torque",
        "joint_torque_desired",
        "joint_torque_external",
    ):
        setattr(msg, name, [0.0] * 6)

    def publish():  # the driver streams while the drive waits
        lcm.Publish(dut.status_channel, msg.encode())
        return False

    with pytest.raises(DriveError, match="6 joint positions"):
        dut.wait_for_status(1.0, stop=publish)
    lcm.HandleSubscriptions(0)
    assert commands == [] and dut.commands == 0


def test_the_first_status_is_live_not_a_backlog(config):
    """Statuses queued before the drive waits are discarded; the first one
    taken follows another by one period (the stream as it runs)."""
    lcm, clock, driver, dut = make_loop(config)
    for _ in range(30):  # a backlog: the driver ran before the drive waited
        driver.step()
        clock.t += driver.period

    def tick():
        driver.step()
        clock.t += driver.period
        return False

    status = dut.wait_for_status(1.0, stop=tick)
    assert status.stamp_us >= 31_000


# ------------------------------------------------- two processes over udpm://


def _multicast_reason() -> str | None:
    """None if two DrakeLcm udpm:// instances exchange messages here."""
    try:
        url = UDPM.format(port=7693)
        a, b = DrakeLcm(url), DrakeLcm(url)
    except RuntimeError as e:
        return f"udpm:// unavailable: {e}"
    got = []
    b.Subscribe("DRAKEFT_PROBE", got.append)
    for _ in range(20):
        a.Publish("DRAKEFT_PROBE", b"x")
        b.HandleSubscriptions(10)
        if got:
            return None
    return "udpm:// multicast over loopback delivered no message"


@pytest.fixture(scope="module")
def multicast():
    reason = _multicast_reason()
    if reason is not None:
        print(f"skipping the two-process drive tests: {reason}")
        pytest.skip(reason)


def _spawn(args, **kw):
    env = dict(os.environ)
    return subprocess.Popen(
        [sys.executable, "-m", "drakeft.cli", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        **kw,
    )


@contextlib.contextmanager
def _sim_driver_and_drive(url, config_file, out, watchdog, sim=(), drive=()):
    """(sim, drive): ``drakeft sim-driver`` and ``drakeft drive`` (120-s start
    timeout, 60-s duration) on ``url``, spawned; killed (if still running) and
    reaped on leaving."""
    procs = (
        _spawn(["sim-driver", "--robot", "panda", "--lcm", url, str(config_file),
                *sim]),
        _spawn(["drive", str(config_file), "--lcm", url, "--out", str(out),
                "--start-timeout", "120", "--watchdog", str(watchdog),
                "--duration", "60", *drive]),
    )  # fmt: skip
    try:
        yield procs
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
            p.wait()


def test_two_process_watchdog_when_the_sim_driver_is_killed(
    multicast, config_file, tmp_path
):
    url = UDPM.format(port=7694)
    out = tmp_path / "run"
    with _sim_driver_and_drive(
        url, config_file, out, 0.2, drive=("--torque-rate", "100")
    ) as (sim, drive):
        # Killed as soon as the drive commands: on a loaded machine the loop
        # may not stay within the limits for long (README).
        _wait_for_commands(url, drive, settle=0.0)
        sim.kill()
        sim.wait()
        _, err = drive.communicate(timeout=60)
    line = one_line(err)
    assert drive.returncode == 3, err
    assert "watchdog" in line and str(out) in line
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["stopped_by"] == "watchdog"
    assert set(metrics["latency_us"]) == {"p50", "p99", "p999", "max"}
    assert (out / "log.npz").exists()


def _wait_for_commands(url, drive, timeout=120.0, settle=0.2):
    """Blocks until a command is seen on PANDA_COMMAND (the drive is live);
    (lcm, the commands received), the subscription still open."""
    lcm = DrakeLcm(url)
    got = []
    lcm.Subscribe("PANDA_COMMAND", got.append)
    deadline = time.monotonic() + timeout
    while not got and time.monotonic() < deadline and drive.poll() is None:
        lcm.HandleSubscriptions(50)
    assert got, f"the drive sent no command: {drive.communicate()[1]}"
    # Let it run a little.
    t_end = time.monotonic() + settle
    while time.monotonic() < t_end:
        lcm.HandleSubscriptions(10)
    return lcm, got


@pytest.mark.parametrize(
    "sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130), (signal.SIGHUP, 129)]
)
def test_two_process_signal_sends_zero_torque_and_saves(
    multicast, config_file, tmp_path, sig, code
):
    url = UDPM.format(port=7700 + code % 10)
    out = tmp_path / "run"
    with _sim_driver_and_drive(url, config_file, out, 5) as (sim, drive):
        lcm, got = _wait_for_commands(url, drive, settle=0.0)
        drive.send_signal(sig)
        end = time.monotonic() + 30
        while drive.poll() is None and time.monotonic() < end:
            lcm.HandleSubscriptions(10)
        _, err = drive.communicate(timeout=60)
        lcm.HandleSubscriptions(100)
    assert drive.returncode == code, err
    line = one_line(err)
    assert "final command sent" in line
    from drakeft.drive.protocol import PandaProtocol

    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["final_command"] == [0.0] * 7
    # It went out on the channel (udpm:// may lose a datagram: the last few).
    tail = [PandaProtocol().decode_command(d) for d in got[-3:]]
    assert any(c.valid and np.all(c.torque == 0.0) for c in tail)
    assert metrics["stopped_by"] == "signal"
    assert (out / "log.npz").exists()


def test_two_process_killed_drive_the_sim_driver_expires_and_holds(
    multicast, config_file, tmp_path
):
    url = UDPM.format(port=7697)
    with _sim_driver_and_drive(
        url, config_file, tmp_path / "run", 5, sim=("--expire-sec", "0.05")
    ) as (sim, drive):
        _wait_for_commands(url, drive)
        drive.kill()
        drive.wait()
        time.sleep(0.5)
        sim.send_signal(signal.SIGINT)
        _, err = sim.communicate(timeout=60)
    assert sim.returncode == 130, err
    line = one_line(err)
    # The command expired (also any answer later than 50 ms on this loaded
    # machine) and the arm is held (gravity compensation + damping).
    assert " 0 expired" not in line and "holding at the end" in line, line


def test_panda_command_bytes_are_the_lcm_type_encoding():
    # The one-call struct packing of encode_command against the generated
    # lcmt_panda_command.encode, on random torques and stamps.
    from drake import lcmt_panda_command, lcmt_panda_status

    from drakeft.drive.protocol import PandaProtocol

    dut = PandaProtocol()
    rng = np.random.default_rng(3)
    for _ in range(20):
        tau = rng.normal(scale=50.0, size=7)
        utime = int(rng.integers(0, 2**62))
        msg = lcmt_panda_command()
        msg.utime = utime
        msg.num_joint_position = 0
        msg.num_joint_velocity = 0
        msg.num_joint_torque = 7
        msg.joint_torque = list(tau)
        msg.control_mode_expected = lcmt_panda_status.CONTROL_MODE_TORQUE
        assert dut.encode_command(utime, tau) == msg.encode()
        assert dut.encode_command(utime, list(tau)) == msg.encode()
