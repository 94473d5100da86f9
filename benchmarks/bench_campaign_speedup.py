"""Speed-up of ``drakeft benchmark`` with 2 workers over 1 worker (issue 13).

Runs the same 20-cell grid (5 estimators x 2 sensor settings x 2 seeds, 3-s runs)
twice in one invocation, on a LocalCluster with 1 and then 2 worker processes,
into temporary folders, and prints both wall times (cluster start included) and
their ratio. Also checks that both runs gave the same rows (timing columns aside).

Run: python benchmarks/bench_campaign_speedup.py [--duration 3.0]
The machine should be otherwise idle: the ratio is only meaningful then.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
import time
from pathlib import Path

from drakeft.campaigns.config import parse_benchmark
from drakeft.campaigns.runner import read_results, run_benchmark

GRID = {
    "robots": ["baxter"],
    "estimators": {
        "gradient": {"kind": "gradient"},
        "rls": {"kind": "rls"},
        "drem": {"kind": "drem"},
        "composite": {"kind": "composite"},
        "concurrent": {"kind": "concurrent"},
    },
    "sensors": {"clean": {}, "noisy": {"torque_noise_sigma": 0.1}},
    "seeds": 2,
}


def _rows(path: Path):
    out = {}
    for r in read_results(path):
        out[r["cell"]] = {
            k: ("nan" if isinstance(v, float) and math.isnan(v) else v)
            for k, v in r.items()
            if k not in ("wall_time_s", "update_cost_us")
        }
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=3.0)
    args = parser.parse_args(argv)
    config = parse_benchmark({**GRID, "duration": args.duration})
    print(f"{os.cpu_count()} cores; load average {os.getloadavg()}")
    times = {}
    with tempfile.TemporaryDirectory() as tmp:
        for workers in (1, 2):
            out = Path(tmp) / f"w{workers}"
            t0 = time.perf_counter()
            summary = run_benchmark(config, out, workers=workers)
            times[workers] = time.perf_counter() - t0
            print(
                f"{workers} worker(s): {summary['run']} cells in "
                f"{times[workers]:.1f} s "
                f"({summary['failed']} failed)"
            )
        same = _rows(Path(tmp) / "w1" / "results.csv") == _rows(
            Path(tmp) / "w2" / "results.csv"
        )
    print(
        f"speed-up 2 vs 1 workers: {times[1] / times[2]:.2f}x; identical rows: {same}"
    )
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
