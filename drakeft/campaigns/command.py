"""``drakeft benchmark BENCH.yaml --out DIR [--workers N | --scheduler ADDRESS]
[--resume]``: the subcommand's parser and handler (registered by drakeft.cli)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["add_parser", "main"]


def add_parser(sub) -> argparse.ArgumentParser:
    """Adds the ``benchmark`` subcommand to an argparse subparsers object."""
    bench = sub.add_parser(
        "benchmark", help="run a grid of online-estimator runs on Dask (BENCH.yaml)"
    )
    bench.add_argument("config", type=Path, help="the grid (see drakeft.campaigns)")
    bench.add_argument("--out", type=Path, required=True, help="output folder")
    where = bench.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=int,
        default=None,
        help="worker processes of the local cluster (default: one per core)",
    )
    where.add_argument(
        "--scheduler", default=None, help="address of an existing Dask scheduler"
    )
    bench.add_argument(
        "--resume", action="store_true", help="skip the cells already in results.csv"
    )
    bench.set_defaults(handler=main)
    return bench


def main(args) -> int:
    """Runs the benchmark; one-line errors: bad grid or an existing results.csv
    without --resume (exit 2), unreachable scheduler (exit 1), Ctrl-C (130)."""
    from drakeft.campaigns.config import BenchmarkConfigError, load_benchmark
    from drakeft.campaigns.runner import BenchmarkError, run_benchmark

    try:
        config = load_benchmark(args.config)
    except BenchmarkConfigError as e:
        print(f"drakeft benchmark: bad grid {args.config}: {e}", file=sys.stderr)
        return 2
    if (args.out / "results.csv").exists() and not args.resume:
        print(
            f"drakeft benchmark: {args.out / 'results.csv'} exists: pass --resume, "
            "or another --out",
            file=sys.stderr,
        )
        return 2
    if args.workers is not None and args.workers < 1:
        print(
            f"drakeft benchmark: --workers must be >= 1, got {args.workers}",
            file=sys.stderr,
        )
        return 2
    try:
        summary = run_benchmark(
            config,
            args.out,
            workers=args.workers,
            scheduler=args.scheduler,
            resume=args.resume,
        )
    except BenchmarkError as e:
        print(f"drakeft benchmark: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(
            f"\ndrakeft benchmark: interrupted; the finished cells are in "
            f"{args.out}/results.csv (continue with --resume)",
            file=sys.stderr,
        )
        return 130
    print(
        f"drakeft benchmark: {summary['run']} cells run, {summary['skipped']} "
        f"skipped, {summary['failed']} failed, in {summary['wall_time_s']:.1f} s; "
        f"wrote {args.out}/results.csv and {args.out}/report.md",
        file=sys.stderr,
    )
    return 0
