"""The bitwise guard of a refactor: are two `drakeft reproduce` outputs the same?

Compares every array of every ``logs.npz`` under two output folders with
``np.array_equal`` (NaN equal to NaN, shapes and keys too), and every value of every
``metrics.json`` except the wall-time fields, which differ from run to run. Prints
each difference and ``N arrays compared, M differences``; exits 1 on any
difference, 0 otherwise.

Run at two commits, then compare (OpenBLAS single-threaded, so a BLAS reduction
order cannot differ):

    OPENBLAS_NUM_THREADS=1 drakeft reproduce --quick --out A   # at the old commit
    OPENBLAS_NUM_THREADS=1 drakeft reproduce --quick --out B   # at the new one
    python benchmarks/compare_reproductions.py A B
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

#: metrics.json keys that hold wall times (or a verdict on one): not results.
TIMING_KEYS = {
    "controller_regressor_s",
    "controller_update_s",
    "drake_overhead_s",
    "estimator_regressor_s",
    "estimator_update_s",
    "ft_realtime_factor_at_least_3",
    "ft_timing_breakdown_s",
    "realtime_factor",
    "regressor_s",
    "script_wall_time_s",
    "simulate_wall_time_s",
    "total_wall_time_s",
    "wall",
    "wall_time_s",
}


def without_timings(value):
    """``value`` (parsed JSON) with every TIMING_KEYS entry dropped, at any depth."""
    if isinstance(value, dict):
        return {k: without_timings(v) for k, v in value.items() if k not in TIMING_KEYS}
    if isinstance(value, list):
        return [without_timings(v) for v in value]
    return value


def json_differences(a, b, path: str = "") -> list[str]:
    """The paths at which two parsed JSON values differ, with both values."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for key in sorted(set(a) | set(b), key=str):
            out += json_differences(a.get(key), b.get(key), f"{path}/{key}")
        return out
    if a != b:
        return [f"{path or '/'}: {str(a)[:60]} != {str(b)[:60]}"]
    return []


def compare(old: Path, new: Path) -> tuple[int, list[str]]:
    """(arrays compared, differences) between two reproduce output folders."""
    differences, arrays = [], 0
    for fa in sorted(old.rglob("*.npz")):
        rel = fa.relative_to(old)
        fb = new / rel
        if not fb.is_file():
            differences.append(f"{rel}: missing in {new}")
            continue
        with (
            np.load(fa, allow_pickle=False) as za,
            np.load(fb, allow_pickle=False) as zb,
        ):
            for key in sorted(set(za.files) ^ set(zb.files)):
                differences.append(f"{rel}: key {key} in one output only")
            for key in sorted(set(za.files) & set(zb.files)):
                arrays += 1
                x, y = za[key], zb[key]
                if x.shape != y.shape or not np.array_equal(x, y, equal_nan=True):
                    differences.append(f"{rel}: {key} differs")
    for fa in sorted(old.rglob("metrics.json")):
        rel = fa.relative_to(old)
        fb = new / rel
        if not fb.is_file():
            differences.append(f"{rel}: missing in {new}")
            continue
        a = without_timings(json.loads(fa.read_text()))
        b = without_timings(json.loads(fb.read_text()))
        differences += [f"{rel}: {d}" for d in json_differences(a, b)]
    return arrays, differences


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old", type=Path, help="a drakeft reproduce --out folder")
    parser.add_argument("new", type=Path, help="another one, to compare with OLD")
    args = parser.parse_args(argv)
    for folder in (args.old, args.new):
        if not folder.is_dir():
            print(f"compare_reproductions: {folder}: not a folder", file=sys.stderr)
            return 2
    arrays, differences = compare(args.old, args.new)
    for line in differences:
        print(line)
    print(f"{arrays} arrays compared, {len(differences)} differences")
    return 1 if differences else 0


if __name__ == "__main__":
    sys.exit(main())
