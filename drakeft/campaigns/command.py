"""``drakeft benchmark BENCH.yaml --out DIR [--workers N | --scheduler ADDRESS]
[--resume] [--force]``: the subcommand's parser and handler (registered by
drakeft.cli).

Exit status: 0 success; 2 a bad grid or flag, Dask distributed not installed, an
--out that the campaign may not write (see drakeft.campaigns.runner), an existing
results.csv without --resume, a results.csv or a line of it that drakeft did not
write, or DIR in use by another campaign; 1 an unreachable scheduler; 130 Ctrl-C,
143 SIGTERM, 129 SIGHUP (the finished cells stay in results.csv).
"""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

__all__ = ["add_parser", "main"]

#: What to install when Dask distributed is missing.
DASK_EXTRA = "pip install 'drakeft[dask]'"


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
        "--resume",
        action="store_true",
        help="skip the cells of the grid already in results.csv (same parameters)",
    )
    bench.add_argument(
        "--force",
        action="store_true",
        help="write into --out even if drakeft did not write it (replaces the "
        "benchmark's files there), or start an existing campaign over",
    )
    bench.set_defaults(handler=main)
    return bench


def _stopped(signum: int) -> str:
    if signum == signal.SIGINT:
        return "interrupted"
    return f"terminated ({signal.Signals(signum).name})"


def main(args) -> int:
    """Runs the benchmark; every error is one line on stderr (see the module
    docstring for the exit status)."""
    from drakeft.campaigns.config import BenchmarkConfigError, load_benchmark
    from drakeft.campaigns.runner import (
        BenchmarkError,
        BenchmarkInterrupted,
        BenchmarkRefused,
        run_benchmark,
    )
    from drakeft.io import OutputError, Terminated

    # Off a live progress line (a terminal) before a final message.
    nl = "\n" if getattr(sys.stderr, "isatty", lambda: False)() else ""
    try:
        try:
            config = load_benchmark(args.config)
        except BenchmarkConfigError as e:
            print(f"drakeft benchmark: bad grid {args.config}: {e}", file=sys.stderr)
            return 2
        if args.workers is not None and args.workers < 1:
            print(
                f"drakeft benchmark: --workers must be >= 1, got {args.workers}",
                file=sys.stderr,
            )
            return 2
        try:
            import distributed  # noqa: F401
        except ImportError:
            print(
                "drakeft benchmark: needs Dask distributed, which is not installed: "
                f"{DASK_EXTRA}",
                file=sys.stderr,
            )
            return 2
        summary = run_benchmark(
            config,
            args.out,
            workers=args.workers,
            scheduler=args.scheduler,
            resume=args.resume,
            force=args.force,
        )
    except OutputError as e:
        print(f"drakeft benchmark: --out: {e}", file=sys.stderr)
        return 2
    except BenchmarkRefused as e:
        print(f"drakeft benchmark: {e}", file=sys.stderr)
        return 2
    except BenchmarkError as e:
        print(f"drakeft benchmark: {e}", file=sys.stderr)
        return 1
    except BenchmarkInterrupted as e:
        if e.results is None:
            kept = "no cell had finished; nothing was written"
        elif e.finished is None:
            kept = f"{e.results} keeps every row it held (continue with --resume)"
        else:
            kept = (
                f"the {e.finished} finished cells of this grid are in {e.results} "
                "(continue with --resume)"
            )
        print(f"{nl}drakeft benchmark: {_stopped(e.signum)}; {kept}", file=sys.stderr)
        return 128 + e.signum
    except KeyboardInterrupt as e:  # before the campaign started
        signum = e.signum if isinstance(e, Terminated) else signal.SIGINT
        print(
            f"{nl}drakeft benchmark: {_stopped(signum)}; nothing was written",
            file=sys.stderr,
        )
        return 128 + signum
    print(
        f"drakeft benchmark: {summary['run']} cells run, {summary['skipped']} "
        f"skipped, {summary['failed']} failed, in {summary['wall_time_s']:.1f} s; "
        f"wrote {args.out}/results.csv and {args.out}/report.md",
        file=sys.stderr,
    )
    return 0
