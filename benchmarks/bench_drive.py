"""Status-to-command latency of ``drakeft drive`` on the Panda LCM protocol (issue 22).

Two modes:

- ``udpm`` (default where multicast works): the acceptance setup, two
  processes over ``udpm://`` on loopback: ``drakeft sim-driver`` stepping the
  plant in real time at 1 kHz and ``drakeft drive`` answering each status;
  the figures are the drive's metrics.json.
- ``memq``: one process, the sim-driver and the drive stepped alternately on a
  ``memq://`` DrakeLcm (no transport, no real-time pacing): the drive's own
  cost per status.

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


def _memq(config_path: Path, duration: float) -> dict:
    from pydrake.lcm import DrakeLcm

    from drakeft.configs import load_config
    from drakeft.drive.loop import Drive
    from drakeft.drive.sim_driver import SimDriver

    config = load_config(config_path)[1]
    lcm = DrakeLcm("memq://")
    now = [0.0]
    driver = SimDriver(lcm, "panda", config, clock_us=lambda: round(now[0] * 1e6))
    drive = Drive(config, lcm, clock=lambda: now[0], duration=duration)
    driver.step()  # publishes the status at t = 0
    now[0] += driver.period
    lcm.HandleSubscriptions(0)
    gc.collect()
    gc.freeze()
    gc.disable()  # as drakeft drive does
    try:
        drive.start(drive.pending_status())
        while not drive.done:
            driver.step()
            now[0] += driver.period
            lcm.HandleSubscriptions(0)
            drive.poll()
    finally:
        gc.enable()
        gc.unfreeze()
    return drive.metrics()


def _udpm(config_path: Path, duration: float, url: str, faults=()) -> dict:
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
                 "--duration", str(duration), "--start-timeout", "120"],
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
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        config = args.config
        if config is None:
            config = Path(tmp) / "panda.yaml"
            config.write_text(CONFIG)
        load_before = os.getloadavg()
        t0 = time.perf_counter()
        if args.mode == "memq":
            metrics = _memq(config, args.duration)
        else:
            faults = (
                "--drop-status", str(args.drop_status),
                "--jitter-ms", str(args.jitter_ms),
            )  # fmt: skip
            metrics = _udpm(config, args.duration, args.url, faults)
        wall = time.perf_counter() - t0
        load_after = os.getloadavg()
    results = {k: metrics.get(k) for k in KEYS}
    results.update(
        mode=args.mode,
        duration_s=metrics.get("duration_s"),
        commands=metrics.get("commands"),
        stopped_by=metrics.get("stopped_by"),
        stop_reason=metrics.get("stop_reason"),
        final_rel_error=metrics.get("final_rel_error"),
        wall_time_s=wall,
        load_average_before=load_before,
        load_average_after=load_after,
        cpus=os.cpu_count(),
    )
    lat = {
        k: (v if v is not None else float("nan"))
        for k, v in (results["latency_us"] or {}).items()
    }
    print(
        f"{args.mode}: {results['commands']} answers over {results['duration_s']} s; "
        f"latency us p50 {lat['p50']:.0f} p99 {lat['p99']:.0f} p99.9 "
        f"{lat['p999']:.0f} max {lat['max']:.0f}; late {results['late_fraction']}, "
        f"dropped {results['dropped']}, stale {results['stale']}; status age us "
        f"p99 {(results['status_age_us'] or {}).get('p99', float('nan')):.0f}; "
        f"final rel error {results['final_rel_error']}; stopped by "
        f"{results['stopped_by']}; load {load_before[0]:.2f} -> {load_after[0]:.2f}"
    )
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
