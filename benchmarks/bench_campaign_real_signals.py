"""Per-cell cost of diagrams/benchmark_real_signals.yaml, and the projected wall
time of the whole campaign on W workers (issue 20, item 4: 180 cells on 2
workers within 30 minutes).

Runs a sample of the grid's cells one after the other in this process (seeds
``--seeds``, default the first; every robot, sensor set and estimator), and
reports each cell's CPU time (time.process_time: what the cell costs a worker,
whatever the other processes on the machine do) and wall time, their medians,
the load average before and after, and the projection

    projected wall = (number of cells) x (median CPU time per cell) / W

with W the worker count (one single-threaded worker per core; the Dask
scheduler's own cost is a few ms per cell). It also prints each sampled cell's
errors (inertial, all-parameter, the settled batch floor and their ratio), so
the run doubles as a reduced campaign.

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_campaign_real_signals.py
    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_campaign_real_signals.py \\
        --grid diagrams/benchmark_real_signals.yaml --seeds 0 --workers 2
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--grid", default=str(ROOT / "diagrams" / "benchmark_real_signals.yaml")
    )
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--budget-min", type=float, default=30.0)
    parser.add_argument("--duration", type=float, default=None)
    parser.add_argument(
        "--out", default=None, help="folder for report.md of the sampled cells"
    )
    args = parser.parse_args(argv)

    from drakeft.campaigns.cell import run_cell
    from drakeft.campaigns.config import expand_cells, load_benchmark

    config = load_benchmark(args.grid)
    total = len(expand_cells(config))
    if args.duration is not None:
        config = dataclasses.replace(config, duration=args.duration)
    sample = [c for c in expand_cells(config) if c.seed in args.seeds]
    load0 = os.getloadavg()
    print(
        f"{len(sample)} of {total} cells, {config.duration:g} s each; load "
        f"average {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}",
        flush=True,
    )
    print(
        "| robot | sensors | estimator | seed | inertial | all | floor | all / floor "
        "| t 1 % (s) | CPU (s) | wall (s) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    cpu, wall, failed, rows = [], [], 0, []
    for cell in sample:
        t0, c0 = time.perf_counter(), time.process_time()
        row, _ = run_cell(cell)
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - t0)
        failed += bool(row["error"])
        rows.append({**row, "cell": cell.key})
        print(
            f"| {cell.robot} | {cell.sensors} | {cell.estimator} | {cell.seed} "
            f"| {row['final_rel_error']:.3g} | {row['estimator_final_rel_error']:.3g} "
            f"| {row['batch_ls_settled_rel_error']:.3g} | {row['floor_ratio']:.3g} "
            f"| {row['time_to_rel_error_1pct']:.3g} | {cpu[-1]:.2f} | {wall[-1]:.2f} |"
            + (f" {row['error']}" if row["error"] else ""),
            flush=True,
        )
    load1 = os.getloadavg()
    if args.out:
        from drakeft.campaigns.report import write_report

        Path(args.out).mkdir(parents=True, exist_ok=True)
        print(f"wrote {write_report(config, rows, args.out)}")
    med_cpu, med_wall = statistics.median(cpu), statistics.median(wall)
    projected = total * med_cpu / args.workers / 60.0
    print(
        f"\nper cell: CPU median {med_cpu:.2f} s (min {min(cpu):.2f}, max "
        f"{max(cpu):.2f}); wall median {med_wall:.2f} s; load average "
        f"{load0[0]:.2f} -> {load1[0]:.2f}; {failed} failed"
    )
    print(
        f"projected: {total} cells x {med_cpu:.2f} s / {args.workers} workers = "
        f"{projected:.1f} min (budget {args.budget_min:g} min): "
        + ("fits" if projected <= args.budget_min else "DOES NOT FIT")
    )
    return 0 if projected <= args.budget_min and not failed else 1


if __name__ == "__main__":
    sys.exit(main())
