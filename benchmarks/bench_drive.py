"""Status-to-command latency of ``drakeft drive`` on the Panda LCM protocol (issue 22).

Two modes:

- ``udpm`` (default where multicast works): the acceptance setup, two
  processes over ``udpm://`` on loopback: ``drakeft sim-driver`` stepping the
  plant in real time at 1 kHz and ``drakeft drive`` answering each status;
  the figures are the drive's metrics.json.
- ``memq``: one process, the sim-driver and the drive stepped alternately on a
  ``memq://`` DrakeLcm (no transport, no real-time pacing): the drive's own
  cost per status, beside two yardsticks measured in the same run: the
  floor (a do-nothing drive: decode the status, encode and publish a zero
  command, the same latency window) and one Python LeafSystem callback (a
  one-period AdvanceTo of a diagram with one periodic update in Python plus
  one Eval of a Python output port). The drive's p50 is reported as these
  ratios, which a loaded machine moves far less than the microseconds.

Latency is measured by the drive from the moment its LCM handler took the
status to the moment the command was published (time.perf_counter); "late"
means later than one period (1 ms). Dropped: periods missing between the robot
stamps of the statuses answered; stale: older or repeated stamps rejected. The
machine's load average is recorded before and after: on a shared machine the
high percentiles measure preemption as much as the code.

Run: python benchmarks/bench_drive.py [--mode udpm|memq] [--duration 30]
     [--config FILE] [--json FILE]
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CONFIG = """\
robot:
  name: panda
controller: !AdaptiveFiniteTime {}
estimator: !DynamicFiniteTime
  regressor: filtered
  filter_time_constant: 0.02
duration: 30.0
time_step: 0.001
"""

KEYS = (
    "latency_us",
    "late_fraction",
    "dropped",
    "stale",
    "superseded",
    "status_age_us",
)


class _Relay:
    """The sim-driver on its own memq:// DrakeLcm, the drive on another, the
    messages carried between them here: the sim-driver's step dispatches its
    LCM handlers (so on one shared DrakeLcm the drive's handler ran inside
    the driver's step and the plant's integration was counted in the
    drive's latency, about 0.5 ms of it)."""

    def __init__(self, config, protocol):
        from pydrake.lcm import DrakeLcm

        from drakeft.drive.sim_driver import SimDriver

        self.driver_lcm = DrakeLcm("memq://")
        self.lcm = DrakeLcm("memq://")
        self.now = [0.0]
        self.status, self.command = protocol.channels()
        self.driver = SimDriver(
            self.driver_lcm,
            config.robot.name,
            config,
            clock_us=lambda: round(self.now[0] * 1e6),
        )
        self._statuses = []
        self.driver_lcm.Subscribe(self.status, self._statuses.append)
        self.lcm.Subscribe(
            self.command, lambda data: self.driver_lcm.Publish(self.command, data)
        )

    def step(self) -> None:
        """One driver tick, then its status handed to the drive's handler."""
        self.driver.step()
        self.now[0] += self.driver.period
        self.driver_lcm.HandleSubscriptions(0)
        for data in self._statuses:
            self.lcm.Publish(self.status, data)
        self._statuses.clear()
        self.lcm.HandleSubscriptions(0)


def _memq(config_path: Path, duration: float, path: str = "fused") -> dict:
    from drakeft.configs import load_config
    from drakeft.drive.loop import Drive
    from drakeft.drive.protocol import protocol_for_robot

    config = load_config(config_path)[1]
    relay = _Relay(config, protocol_for_robot(config.robot.name))
    drive = Drive(
        config, relay.lcm, clock=lambda: relay.now[0], duration=duration, path=path
    )
    if drive.path != path:
        print(f"--path {path}: {drive.path_note}")
    relay.step()  # the status at t = 0
    gc.collect()
    gc.freeze()
    gc.disable()  # as drakeft drive does
    try:
        drive.start(drive.pending_status())
        relay.lcm.HandleSubscriptions(0)  # the command to the driver
        while not drive.done:
            relay.step()
            drive.poll()
            relay.lcm.HandleSubscriptions(0)
    finally:
        gc.enable()
        gc.unfreeze()
    metrics = drive.metrics()
    metrics["path"] = drive.path
    return metrics


def _floor(config_path: Path, steps: int = 5000) -> dict:
    """The do-nothing drive, on the same relay: the status decoded in the LCM
    handler (the drive's latency starts there), then a zero torque command
    encoded and published; latency percentiles (us)."""
    import numpy as np

    from drakeft.configs import load_config
    from drakeft.drive.protocol import protocol_for_robot

    config = load_config(config_path)[1]
    protocol = protocol_for_robot(config.robot.name)
    relay = _Relay(config, protocol)
    pending = []

    def on_status(data):
        pending.append((protocol.decode_status(data), time.perf_counter()))

    relay.lcm.Subscribe(relay.status, on_status)
    zero = np.zeros(protocol.num_joints)
    latency = []
    gc.collect()
    gc.disable()
    try:
        for _ in range(steps):
            relay.step()
            status, received = pending.pop()
            relay.lcm.Publish(
                relay.command, protocol.encode_command(status.utime, zero, status.q)
            )
            latency.append(time.perf_counter() - received)
            relay.lcm.HandleSubscriptions(0)
    finally:
        gc.enable()
    return _percentiles(latency)


def _callback(steps: int = 5000) -> dict:
    """One Python LeafSystem callback: the per-step time (us) of a one-period
    AdvanceTo of a diagram holding one LeafSystem whose periodic discrete
    update (7 states) is Python, plus one Eval of its Python output port."""
    import numpy as np
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import BasicVector, LeafSystem

    class One(LeafSystem):
        def __init__(self):
            super().__init__()
            state = self.DeclareDiscreteState(7)
            self.DeclarePeriodicDiscreteUpdateEvent(1e-3, 0.0, self._update)
            self.DeclareVectorOutputPort("y", 7, self._calc, {self.xd_ticket()})
            self._state = state

        def _update(self, context, discrete_state):
            x = context.get_discrete_state_vector().get_value()
            discrete_state.get_mutable_vector().set_value(x + 1.0)

        def _calc(self, context, output: BasicVector):
            output.SetFromVector(context.get_discrete_state_vector().get_value())

    system = One()
    simulator = Simulator(system)
    context = simulator.get_mutable_context()
    port = system.get_output_port()
    simulator.Initialize()
    times = []
    gc.collect()
    gc.disable()
    try:
        for k in range(steps):
            t0 = time.perf_counter()
            simulator.AdvanceTo((k + 1) * 1e-3)
            np.asarray(port.Eval(context))
            times.append(time.perf_counter() - t0)
    finally:
        gc.enable()
    return _percentiles(times)


def _percentiles(seconds) -> dict:
    import numpy as np

    us = np.array(seconds, float) * 1e6
    return {
        "p50": float(np.percentile(us, 50)),
        "p99": float(np.percentile(us, 99)),
        "max": float(us.max()),
    }


def _udpm(
    config_path: Path, duration: float, url: str, faults=(), path: str = "fused"
) -> dict:
    cmd = [sys.executable, "-m", "drakeft.cli"]
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "drive"
        sim = subprocess.Popen(
            [
                *cmd,
                "sim-driver",
                "--robot",
                "panda",
                "--lcm",
                url,
                str(config_path),
                *faults,
            ],
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            drive = subprocess.run(
                [*cmd, "drive", str(config_path), "--lcm", url, "--out", str(out),
                 "--duration", str(duration), "--start-timeout", "120",
                 "--path", path],
                stderr=subprocess.PIPE,
                text=True,
            )  # fmt: skip
        finally:
            sim.terminate()
            _, sim_err = sim.communicate(timeout=60)
        print(drive.stderr.strip())
        print(sim_err.strip())
        if not (out / "metrics.json").exists():
            raise SystemExit(
                f"drakeft drive wrote no metrics (exit {drive.returncode})"
            )
        metrics = json.loads((out / "metrics.json").read_text())
        metrics["exit_status"] = drive.returncode
        metrics["path"] = path
        metrics["sim_driver"] = sim_err.strip().splitlines()[-1] if sim_err else ""
        return metrics


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mode", choices=("udpm", "memq"), default="udpm")
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--config", type=Path, default=None)
    parser.add_argument("--url", default="udpm://239.255.76.67:7667?ttl=0")
    parser.add_argument("--json", help="write the results here")
    parser.add_argument(
        "--drop-status", type=float, default=0.0, help="sim-driver fault (udpm)"
    )
    parser.add_argument(
        "--jitter-ms", type=float, default=0.0, help="sim-driver fault (udpm)"
    )
    parser.add_argument(
        "--path",
        choices=("fused", "diagram", "both"),
        default=None,
        help="the drive's path (default: both in memq mode, fused in udpm)",
    )
    args = parser.parse_args(argv)
    if args.path is None:
        args.path = "both" if args.mode == "memq" else "fused"
    paths = ("fused", "diagram") if args.path == "both" else (args.path,)
    with tempfile.TemporaryDirectory() as tmp:
        config = args.config
        if config is None:
            config = Path(tmp) / "panda.yaml"
            config.write_text(CONFIG)
        load_before = os.getloadavg()
        t0 = time.perf_counter()
        runs = {}
        if args.mode == "memq":
            for path in paths:
                runs[path] = _memq(config, args.duration, path)
            floor = _floor(config)
            callback = _callback()
        else:
            faults = (
                "--drop-status", str(args.drop_status),
                "--jitter-ms", str(args.jitter_ms),
            )  # fmt: skip
            for path in paths:
                runs[path] = _udpm(config, args.duration, args.url, faults, path)
        wall = time.perf_counter() - t0
        load_after = os.getloadavg()
    per_path = {path: _summary(args.mode, m) for path, m in runs.items()}
    results = dict(per_path[paths[0]])
    results.update(
        path=paths[0],
        wall_time_s=wall,
        load_average_before=load_before,
        load_average_after=load_after,
        cpus=os.cpu_count(),
    )
    if len(paths) > 1:
        results["paths"] = per_path
    for path, r in per_path.items():
        _print(f"{args.mode} --path {path}", r, load_before, load_after)
    if args.mode == "memq":
        for r in per_path.values():
            p50 = r["latency_us"]["p50"]
            r.update(
                ratio_to_floor=p50 / floor["p50"],
                ratio_to_callback=p50 / callback["p50"],
            )
        results.update(
            floor_latency_us=floor,
            callback_us=callback,
            ratio_to_floor=per_path[paths[0]]["ratio_to_floor"],
            ratio_to_callback=per_path[paths[0]]["ratio_to_callback"],
        )
        print(
            f"yardsticks: floor (decode + publish) p50 {floor['p50']:.0f} us; "
            f"one Python LeafSystem callback p50 {callback['p50']:.0f} us"
        )
        for path, r in per_path.items():
            print(
                f"  --path {path}: p50 = {r['ratio_to_floor']:.1f} x floor = "
                f"{r['ratio_to_callback']:.1f} x callback"
            )
        if len(paths) > 1:
            a, b = (per_path[p]["latency_us"] for p in paths)
            results["fused_over_diagram"] = {k: a[k] / b[k] for k in ("p50", "p99")}
            print(
                f"  fused / diagram: p50 {a['p50'] / b['p50']:.2f}, "
                f"p99 {a['p99'] / b['p99']:.2f}"
            )
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    return 0


def _summary(mode: str, metrics: dict) -> dict:
    results = {k: metrics.get(k) for k in KEYS}
    results.update(
        mode=mode,
        duration_s=metrics.get("duration_s"),
        commands=metrics.get("commands"),
        stopped_by=metrics.get("stopped_by"),
        stop_reason=metrics.get("stop_reason"),
        final_rel_error=metrics.get("final_rel_error"),
        path=metrics.get("path"),
    )
    return results


def _print(label: str, results: dict, load_before, load_after) -> None:
    lat = {
        k: (v if v is not None else float("nan"))
        for k, v in (results["latency_us"] or {}).items()
    }
    print(
        f"{label}: {results['commands']} answers over {results['duration_s']} s; "
        f"latency us p50 {lat['p50']:.0f} p99 {lat['p99']:.0f} p99.9 "
        f"{lat['p999']:.0f} max {lat['max']:.0f}; late {results['late_fraction']}, "
        f"dropped {results['dropped']}, stale {results['stale']}; status age us "
        f"p99 {(results['status_age_us'] or {}).get('p99', float('nan')):.0f}; "
        f"final rel error {results['final_rel_error']}; stopped by "
        f"{results['stopped_by']}; load {load_before[0]:.2f} -> {load_after[0]:.2f}"
    )


if __name__ == "__main__":
    raise SystemExit(main())
