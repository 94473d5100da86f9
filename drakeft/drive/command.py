"""``drakeft drive`` and ``drakeft sim-driver``: the subcommands' parsers and
handlers (registered by drakeft.cli).

drakeft drive CONFIG --lcm URL --out DIR [--force] [--channels PREFIX]
    [--duration S] [--watchdog S] [--start-timeout S] [--gravity robot|command]
    [--path fused|diagram]
    [--blend S] [--torque-rate NMS]
drakeft sim-driver --robot panda --lcm URL [CONFIG] [--duration S]
    [--drop-status P] [--delay-ms D] [--jitter-ms J] [--stall-at T]
    [--expire-sec S] [--remove-gravity-compensation] [--seed N]

Exit status of drive: 0 the duration was reached; 2 bad input (config, flag,
--out, URL, robot, a status of the wrong size or none within --start-timeout;
nothing was commanded); 3 stopped by the watchdog, the limit guard or the
divergence monitor; 130 / 143 / 129 Ctrl-C, SIGTERM, SIGHUP. In every case
after the first command, a final command (zero torque above gravity) is sent
and DIR holds log.npz and metrics.json.
"""

from __future__ import annotations

import gc
import re
import signal
import sys
from pathlib import Path

from drakeft.arguments import nonnegative, positive_seconds, probability

__all__ = ["COMMANDS", "add_parser", "main", "open_lcm"]

#: The subcommands this module handles.
COMMANDS = ("drive", "sim-driver")
#: The protocols the sim-driver simulates (its Drake blocks are the Panda's).
SIMULATED = ("panda",)

_UDPM = re.compile(
    r"udpm://(\d{1,3})\.(\d{1,3})\.(\d{1,3})\.(\d{1,3}):(\d{1,5})(\?ttl=\d+)?"
)


class _BadInput(ValueError):
    pass


def open_lcm(url: str):
    """A DrakeLcm on ``url`` (memq:// or udpm://GROUP:PORT[?ttl=N]), or
    _BadInput. DrakeLcm itself accepts an unknown provider with a message on
    stderr and no error, so the URL is checked here first."""
    from pydrake.lcm import DrakeLcm

    ok = url == "memq://"
    m = _UDPM.fullmatch(url)
    if m:
        octets = [int(x) for x in m.groups()[:4]]
        port = int(m.group(5))
        ok = 224 <= octets[0] <= 239 and max(octets) <= 255 and 0 < port < 65536
    if not ok:
        raise _BadInput(
            f"--lcm {url!r}: expected memq:// or udpm://GROUP:PORT[?ttl=N] with a "
            "multicast GROUP (224.0.0.0-239.255.255.255)"
        )
    try:
        return DrakeLcm(url)
    except RuntimeError as e:
        raise _BadInput(f"--lcm {url!r}: {str(e).splitlines()[0]}") from None


def add_parser(sub) -> None:
    """Adds ``drive`` and ``sim-driver`` to an argparse subparsers object."""
    drive = sub.add_parser(
        "drive", help="run a config's estimator and controller on an LCM robot driver"
    )
    drive.add_argument("config", type=Path, help="a dynamic experiment config")
    drive.add_argument("--lcm", required=True, help="LCM URL (udpm://... or memq://)")
    drive.add_argument("--out", type=Path, required=True, help="output folder")
    drive.add_argument("--force", action="store_true", help="replace --out")
    drive.add_argument(
        "--channels", default=None, help="channel prefix (default: PANDA)"
    )
    drive.add_argument(
        "--duration", type=positive_seconds, default=None, help="robot seconds to drive"
    )
    drive.add_argument(
        "--watchdog",
        type=positive_seconds,
        default=None,
        help="stop after this long without a new status (default 10 periods)",
    )
    drive.add_argument(
        "--start-timeout",
        type=positive_seconds,
        default=5.0,
        help="seconds to wait for the first status (default 5)",
    )
    drive.add_argument(
        "--gravity",
        choices=("robot", "command"),
        default="robot",
        help="robot: libfranka adds gravity, drakeft subtracts its model's "
        "(the driver's default); command: the command carries gravity (a "
        "driver run with --remove_gravity_compensation)",
    )
    drive.add_argument(
        "--blend", type=nonnegative, default=2.0, help="reference blend (s)"
    )
    drive.add_argument(
        "--path",
        choices=("fused", "diagram"),
        default="fused",
        help="fused (default): the blocks' plain laws on preallocated buffers, "
        "bitwise the diagram's (drakeft.drive.fused; the diagram where a config "
        "is not covered, said in one line); diagram: Drake's Simulator",
    )
    drive.add_argument(
        "--torque-rate",
        type=positive_seconds,
        default=None,
        help="torque-rate limit, N m/s (default: libfranka's 1000)",
    )
    drive.set_defaults(handler=main)
    sim = sub.add_parser(
        "sim-driver", help="a simulated robot driver on LCM (drake-franka-driver)"
    )
    sim.add_argument("config", type=Path, nargs="?", default=None)
    sim.add_argument("--robot", required=True, help="the robot (panda)")
    sim.add_argument("--lcm", required=True, help="LCM URL")
    sim.add_argument("--channels", default=None, help="channel prefix")
    sim.add_argument("--duration", type=positive_seconds, default=None)
    sim.add_argument("--drop-status", type=probability, default=0.0)
    sim.add_argument("--delay-ms", type=nonnegative, default=0.0)
    sim.add_argument("--jitter-ms", type=nonnegative, default=0.0)
    sim.add_argument("--stall-at", type=nonnegative, default=None)
    sim.add_argument("--expire-sec", type=positive_seconds, default=0.1)
    sim.add_argument("--remove-gravity-compensation", action="store_true")
    sim.add_argument("--seed", type=int, default=0)
    sim.set_defaults(handler=main)


class _StopFlag:
    """SIGINT, SIGTERM and SIGHUP only record themselves: the loop then sends
    the final command and saves the log before exiting 128 + signum."""

    def __init__(self):
        self.signum: int | None = None
        self._previous = {}

    def __enter__(self):
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            self._previous[sig] = signal.signal(sig, self._record)
        return self

    def _record(self, signum, frame):
        self.signum = signum

    def __exit__(self, *exc):
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        return False


def _load(path: Path):
    from drakeft.configs import ConfigError, load_config

    try:
        name, config = load_config(path)
    except ConfigError as e:
        raise _BadInput(f"bad config: {e}") from None
    if name != "dynamic":
        raise _BadInput(f"bad config: {path}: a {name} experiment, drive needs dynamic")
    return config


def main(args) -> int:
    """Runs ``drakeft drive`` or ``drakeft sim-driver`` (see the module doc)."""
    prog = f"drakeft {args.command}"
    try:
        if args.command == "drive":
            return _drive(args, prog)
        return _sim_driver(args, prog)
    except _BadInput as e:
        print(f"{prog}: {e}", file=sys.stderr)
        return 2


def _drive(args, prog: str) -> int:

    from drakeft.drive.loop import Drive, DriveError, check_drivable
    from drakeft.io import (
        OutputError,
        Terminated,
        check_output_dir,
        install_signal_handlers,
        restore_signal_handlers,
    )

    config = _load(args.config)
    try:
        check_drivable(config)
    except DriveError as e:
        raise _BadInput(f"bad config {args.config}: {e}") from None
    try:
        check_output_dir(args.out, args.force)
    except OutputError as e:
        raise _BadInput(f"--out: {e}") from None
    lcm = open_lcm(args.lcm)
    previous = install_signal_handlers()
    try:
        drive = Drive(
            config,
            lcm,
            prefix=args.channels,
            gravity=args.gravity,
            watchdog=args.watchdog,
            blend=args.blend,
            torque_rate=args.torque_rate,
            duration=args.duration,
            path=args.path,
        )
    except DriveError as e:
        raise _BadInput(str(e)) from None
    except ValueError as e:
        raise _BadInput(f"bad config {args.config}: {str(e).splitlines()[0]}") from None
    except Terminated as e:
        what = "interrupted" if e.signum == signal.SIGINT else f"terminated ({e})"
        print(
            f"{prog}: {what} before the first command; nothing was written",
            file=sys.stderr,
        )
        return 128 + e.signum
    finally:
        restore_signal_handlers(previous)
    # Every default drakeft chose for an unset field, as drakeft run prints
    # them, on stdout: stderr keeps its one line per outcome (bad input, stop).
    for field, chosen in drive.auto_settings.items():
        print(f"{prog}: {field} = {chosen['value']:.4g} (unset; {chosen['reason']})")
    if drive.path_note is not None:
        print(f"{prog}: {drive.path_note}")
    if drive.gains.source != "config":
        print(f"{prog}: K1, K2, adaptation_gain unset: {drive.gains.note}")
    sys.stdout.flush()
    # No garbage-collector pause inside the loop (a full collection over the
    # heap of pydrake and numba takes tens to hundreds of milliseconds, longer
    # than the watchdog): collect and freeze before the first status is taken,
    # so that nothing but the loop runs between the first answer and the
    # second. Nothing the loop allocates per status is cyclic, so reference
    # counting frees it.
    gc.collect()
    gc.freeze()
    gc.disable()
    try:
        return _drive_loop(args, prog, drive, lcm)
    finally:
        gc.enable()
        gc.unfreeze()


def _drive_loop(args, prog: str, drive, lcm) -> int:
    """From the first status to the log: the loop, the final command, the
    output folder and the exit status."""
    import numpy as np

    from drakeft.drive.loop import DriveError
    from drakeft.io import OutputError, atomic_output_dir, write_json

    with _StopFlag() as flag:
        try:
            status = drive.wait_for_status(
                args.start_timeout, stop=lambda: flag.signum is not None
            )
            if status is None:
                name = signal.Signals(flag.signum).name
                print(
                    f"{prog}: {name} before the first command; nothing was written",
                    file=sys.stderr,
                )
                return 128 + flag.signum
            drive.start(status)  # checks it; its answer is the first command
        except DriveError as e:
            raise _BadInput(str(e)) from None
        crashed = None
        try:
            while not drive.done:
                if flag.signum is not None:
                    drive.stop("signal", signal.Signals(flag.signum).name)
                    break
                lcm.HandleSubscriptions(1)
                drive.poll()
        except Exception as e:  # a bug: still stop the arm and keep the log
            drive.stop("error", f"{type(e).__name__}: {e}")
            crashed = e
        drive.finish()
        try:
            with atomic_output_dir(args.out, args.force, command="drive") as tmp:
                np.savez(tmp / "log.npz", **drive.log_arrays())
                metrics = drive.metrics()
                metrics["config_file"] = str(args.config)
                write_json(tmp / "metrics.json", metrics)
        except OutputError as e:
            raise _BadInput(f"--out: {e}") from None
        if crashed is not None:
            raise crashed
        signum = flag.signum
    by = drive.stopped_by
    err = metrics.get("final_rel_error")
    summary = (
        f"{drive.commands} commands, {metrics['dropped']} dropped, "
        f"{metrics['stale']} stale"
        + (f", final relative error {err:.3g}" if err is not None else "")
    )
    if by == "signal":
        print(f"{prog}: {drive.stop_reason}: final command sent; {summary}; log in "
              f"{args.out}", file=sys.stderr)  # fmt: skip
        return 128 + signum
    if by is not None:
        print(f"{prog}: stopped by the {by}: {drive.stop_reason}; final command sent; "
              f"log in {args.out}", file=sys.stderr)  # fmt: skip
        return 3
    print(f"{prog}: {summary}; wrote {args.out}", file=sys.stderr)
    return 0


def _sim_driver(args, prog: str) -> int:
    from drakeft.drive.protocol import protocol_for_robot
    from drakeft.drive.sim_driver import Faults, SimDriver

    try:
        protocol = protocol_for_robot(args.robot)
    except KeyError as e:
        raise _BadInput(f"--robot: {e.args[0]}") from None
    if protocol.name not in SIMULATED:
        raise _BadInput(
            f"--robot {args.robot}: the sim-driver simulates {', '.join(SIMULATED)} "
            f"only (drakeft has no {protocol.name} model offline)"
        )
    config = None
    if args.config is not None:
        config = _load(args.config)
        if config.robot.name != args.robot:
            raise _BadInput(
                f"bad config {args.config}: robot {config.robot.name!r}, "
                f"--robot {args.robot!r}"
            )
    lcm = open_lcm(args.lcm)
    faults = Faults(
        drop_status=args.drop_status,
        delay_ms=args.delay_ms,
        jitter_ms=args.jitter_ms,
        stall_at=args.stall_at,
        seed=args.seed,
    )
    try:
        driver = SimDriver(
            lcm,
            args.robot,
            config,
            prefix=args.channels,
            faults=faults,
            expire_sec=args.expire_sec,
            remove_gravity_compensation=args.remove_gravity_compensation,
        )
    except ValueError as e:
        raise _BadInput(f"bad config {args.config}: {str(e).splitlines()[0]}") from None
    with _StopFlag() as flag:
        driver.run(args.duration, stop=lambda: flag.signum is not None)
    summary = (
        f"{driver.context.get_time():.3f} s simulated, {driver.published} status "
        f"published, {driver.dropped} dropped, {driver.commands_received} commands, "
        f"{driver.expired} expired, {driver.overruns} overruns; "
        + ("holding" if driver.holding else "commanded")
        + " at the end"
    )
    print(f"{prog}: {summary}", file=sys.stderr)
    return 128 + flag.signum if flag.signum is not None else 0
