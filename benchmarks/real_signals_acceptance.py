"""Issue 20's acceptance grid: configs that declare only ``robot``,
``friction`` and ``sensors`` (30 s, the FT controller and estimator, every
other field at its default or chosen by drakeft.experiments.dynamic.auto).

Each cell is one ``drakeft run`` of a generated YAML (a subprocess, so a cell
is exactly what a user gets); its figures are read from its metrics.json:
``final_rel_error`` (the controller's inertial base parameters),
``estimator_final_rel_error`` (every estimator parameter, friction included),
``batch_ls_settled_rel_error`` (the settled batch least-squares floor of the
same run) and ``tracking_rmse_overall``. A cell passes when both errors are
within 1 % AND the estimator's error is within 2.5x its floor; where the floor
itself is above 1 %, the 1 % part is BLOCKED (no estimator on those samples
does better than their batch least squares, Gauss-Markov) and only the 2.5x
part is judged.

The grid is robots x encoder bits x torque noise x velocity source x seeds;
rows are appended to --out (JSON lines) as they finish, so a cut run keeps
its cells, and the table is printed at the end (and by --table FILE alone).

    OPENBLAS_NUM_THREADS=1 nice -n 5 python benchmarks/real_signals_acceptance.py \
        --workers 2 --robots baxter panda ur5 --bits 14 20 --sigmas 0.02 0.2 \
        --velocities own estimated --seeds 0 1 2 3 4 --out /tmp/rs_acceptance.jsonl
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _rows import run_grid  # noqa: E402

#: The friction of diagrams/real_signals_baxter.yaml (7 joints); UR5 (6 joints)
#: takes the first six.
VISCOUS = [1.0, 1.0, 0.5, 0.5, 0.2, 0.2, 0.05]
COULOMB = [0.5, 0.5, 0.3, 0.3, 0.1, 0.1, 0.05]
JOINTS = {"baxter": 7, "panda": 7, "ur5": 6}
TOLERANCE = 0.01
#: A cell's label (the keys of a row that name it).
LABEL_KEYS = ("robot", "bits", "sigma", "velocity", "seed")
FLOOR_FACTOR = 2.5


def encoder_resolution(bits: int) -> float:
    return 2.0 * math.pi / 2**bits


def cell_yaml(
    robot: str,
    bits: int,
    sigma: float,
    velocity: str,
    seed: int,
    estimator: dict | None = None,
    duration: float | None = None,
    sensors_extra: dict | None = None,
) -> str:
    """The YAML of one cell: robot, friction and sensors only (``estimator``:
    the DynamicFiniteTime fields a sweep sets; ``duration``: a shorter run;
    ``sensors_extra``: sensors fields a sweep sets, e.g. velocity_window)."""
    n = JOINTS[robot]
    sensors = {
        "encoder_resolution": encoder_resolution(bits),
        "torque_noise_sigma": sigma,
        "seed": seed,
    }
    if velocity == "estimated":
        sensors["velocity"] = "savitzky_golay"
    sensors.update(sensors_extra or {})
    lines = [
        "experiment: dynamic",
        f"robot: {{name: {robot}}}",
        f"friction: {{viscous: {VISCOUS[:n]}, coulomb: {COULOMB[:n]}, "
        "coulomb_velocity: 0.05}",
        "sensors: " + json.dumps(sensors),
    ]
    if estimator:
        lines.append("estimator: !DynamicFiniteTime " + json.dumps(estimator))
    if duration is not None:
        lines.append(f"duration: {duration}")
    return "\n".join(lines) + "\n"


KEYS = (
    "final_rel_error",
    "estimator_final_rel_error",
    "batch_ls_settled_rel_error",
    "online_to_batch_ls_settled_ratio",
    "tracking_rmse_overall",
    "auto_settings",
    "status",
)


def run_cell(text: str, label: dict) -> dict:
    """Runs ``drakeft run`` on ``text``; label + the metrics of KEYS + wall."""
    with tempfile.TemporaryDirectory(prefix="rs_cell_") as tmp:
        path = Path(tmp) / "cell.yaml"
        path.write_text(text)
        out = Path(tmp) / "out"
        env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
        start = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, "-m", "drakeft.cli", "run", str(path), "--out", str(out)],
            capture_output=True,
            text=True,
            env=env,
        )
        wall = time.perf_counter() - start
        row = dict(label, returncode=proc.returncode, wall_s=wall)
        metrics = out / "metrics.json"
        if metrics.exists():
            m = json.loads(metrics.read_text())
            row.update({k: m.get(k) for k in KEYS})
        else:
            row["stderr"] = proc.stderr.strip().splitlines()[-1:] or [""]
    row["load"] = os.getloadavg()[0]
    return row


def verdict(row: dict) -> str:
    """PASS, FAIL, or BLOCKED-1% (floor above 1 %; the 2.5x part still judged)."""
    e, f = row.get("final_rel_error"), row.get("estimator_final_rel_error")
    floor = row.get("batch_ls_settled_rel_error")
    if e is None or f is None or floor is None or not all(map(math.isfinite, (e, f))):
        return "FAIL (no result)"
    within_floor = f <= FLOOR_FACTOR * floor
    if floor > TOLERANCE:
        return "BLOCKED-1% " + ("(2.5x ok)" if within_floor else "(2.5x FAIL)")
    return "PASS" if max(e, f) <= TOLERANCE and within_floor else "FAIL"


def table(rows: list) -> str:
    head = (
        "| robot | enc bits | torque sigma (N m) | velocity | seed | inertial err | "
        "all-param err | floor | all / floor | tracking RMSE (rad) | verdict | "
        "wall (s) | load |"
    )
    out = [head, "|" + "---|" * 13]
    key = ("robot", "bits", "sigma", "velocity", "seed")
    for r in sorted(rows, key=lambda r: tuple(str(r.get(k)) for k in key)):

        def g(k, fmt=".2e", r=r):
            x = r.get(k)
            return "-" if x is None else format(x, fmt)

        out.append(
            f"| {r['robot']} | {r['bits']} | {r['sigma']:g} | {r['velocity']} | "
            f"{r['seed']} | {g('final_rel_error')} | "
            f"{g('estimator_final_rel_error')} | {g('batch_ls_settled_rel_error')} | "
            f"{g('online_to_batch_ls_settled_ratio', '.2f')} | "
            f"{g('tracking_rmse_overall')} | {verdict(r)} | {r['wall_s']:.0f} | "
            f"{r['load']:.1f} |"
        )
    return "\n".join(out)


def _chosen(row: dict) -> str:
    """The rule's window and start time of a row (auto_settings)."""
    auto = row.get("auto_settings") or {}
    out = []
    for key, name, scale, unit in (
        ("sensors.velocity_window", "window", 1e3, " ms"),
        ("estimator.start_time", "t_s", 1.0, " s"),
        ("estimator.forgetting", "delta", 1.0, ""),
    ):
        if key in auto:
            out.append(f"{name} {auto[key]['value'] * scale:.3g}{unit}")
    return ", ".join(out)


def seed_of(row: dict) -> int:
    return row["seed"]


def summary(rows: list) -> str:
    """One line per cell (robot x sensor set): the maxima over its seeds and
    the worst verdict."""
    head = (
        "| robot | enc bits | torque sigma (N m) | velocity | seeds | inertial err "
        "(max) | all-param err (max) | floor (max) | all / floor (max) | tracking "
        "RMSE (max, rad) | chosen | verdict | load |"
    )
    out = [head, "|" + "---|" * 13]
    groups: dict = {}
    for r in rows:
        key = (r["robot"], r["bits"], r["sigma"], r["velocity"])
        groups.setdefault(key, []).append(r)
    order = (
        "FAIL (no result)",
        "FAIL",
        "BLOCKED-1% (2.5x FAIL)",
        "BLOCKED-1% (2.5x ok)",
        "PASS",
    )
    for key in sorted(groups, key=lambda k: tuple(map(str, k))):
        rs = groups[key]

        def mx(k, fmt=".2e", rs=rs):
            xs = [r[k] for r in rs if r.get(k) is not None]
            return format(max(xs), fmt) if xs else "-"

        verdicts = [verdict(r) for r in rs]
        worst = next((v for v in order if v in verdicts), "FAIL (unknown verdict)")
        loads = [r["load"] for r in rs]
        robot, bits, sigma, vel = key
        out.append(
            f"| {robot} | {bits} | {sigma:g} | {vel} | "
            f"{','.join(str(r['seed']) for r in sorted(rs, key=seed_of))} | "
            f"{mx('final_rel_error')} | {mx('estimator_final_rel_error')} | "
            f"{mx('batch_ls_settled_rel_error')} | "
            f"{mx('online_to_batch_ls_settled_ratio', '.2f')} | "
            f"{mx('tracking_rmse_overall')} | {_chosen(rs[0])} | {worst} "
            f"({verdicts.count('PASS')}/{len(rs)} PASS) | "
            f"{min(loads):.1f}-{max(loads):.1f} |"
        )
    return "\n".join(out)


def read_rows(path) -> list:
    p = Path(path)
    if not p.exists():
        return []
    return [json.loads(line) for line in p.read_text().splitlines() if line.strip()]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=["baxter", "panda", "ur5"])
    parser.add_argument("--bits", nargs="+", type=int, default=[14, 20])
    parser.add_argument("--sigmas", nargs="+", type=float, default=[0.02, 0.2])
    parser.add_argument(
        "--velocities",
        nargs="+",
        default=["own", "estimated"],
        choices=["own", "estimated"],
    )
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
    parser.add_argument(
        "--cells",
        nargs="+",
        default=None,
        metavar="BITS:SIGMA:VELOCITY",
        help="sensor sets instead of the product of --bits, --sigmas and "
        "--velocities, e.g. 20:0.02:own 14:0.2:estimated",
    )
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="rs_acceptance.jsonl")
    parser.add_argument(
        "--table", action="store_true", help="print the table of --out and exit"
    )
    parser.add_argument(
        "--summary",
        action="store_true",
        help="print one line per cell (maxima over the seeds) of --out and exit",
    )
    args = parser.parse_args(argv)
    if args.table:
        print(table(read_rows(args.out)))
        return 0
    if args.summary:
        print(summary(read_rows(args.out)))
        return 0
    done = {
        (r["robot"], r["bits"], r["sigma"], r["velocity"], r["seed"])
        for r in read_rows(args.out)
    }
    if args.cells:
        sets = []
        for text in args.cells:
            bits, sigma, vel = text.split(":")
            sets.append((int(bits), float(sigma), vel))
    else:
        sets = [
            (bits, sigma, vel)
            for bits in args.bits
            for sigma in args.sigmas
            for vel in args.velocities
        ]
    cells = [
        (robot, bits, sigma, vel, seed)
        for seed in args.seeds
        for robot in args.robots
        for bits, sigma, vel in sets
        if (robot, bits, sigma, vel, seed) not in done
    ]

    def one(c):
        robot, bits, sigma, vel, seed = c
        label = dict(robot=robot, bits=bits, sigma=sigma, velocity=vel, seed=seed)
        return run_cell(cell_yaml(robot, bits, sigma, vel, seed), label)

    run_grid(one, cells, args.out, args.workers, LABEL_KEYS)
    print(table(read_rows(args.out)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
