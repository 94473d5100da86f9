"""Is the rule's choice near the best? (issue 20, item 1)

For each arm and each noise level, one setting of
drakeft.experiments.dynamic.auto is multiplied by a factor while the others
are left to the rule (``forgetting``, ``initial_information``,
``filter_time_constant``, ``start_time`` or ``sensors.velocity_window``, the
last two on the estimated-velocity levels; the rule's initial_information depends on the
filter time constant through the filter's gain, so a set l moves it: that is
the rule at that l).
Factor 1 is the rule itself (nothing set). Each cell is a 30-s ``drakeft run``
of a config declaring only ``robot``, ``friction`` and ``sensors``
(benchmarks/real_signals_acceptance.py), FT controller and estimator.

The figure of merit is ``estimator_final_rel_error`` (every estimator
parameter, friction included); the rule is "near" when its error is within
NEAR x the best of its sweep. Rows are appended to --out (JSON lines); the
summary is printed at the end (and by --table alone).

    OPENBLAS_NUM_THREADS=1 nice -n 5 python benchmarks/auto_settings_sweep.py \
        --workers 2 --out /tmp/auto_sweep.jsonl
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _rows import run_grid  # noqa: E402
from real_signals_acceptance import cell_yaml, read_rows, run_cell  # noqa: E402

#: The noise levels: (encoder bits, torque sigma N m, velocity source); the
#: grid's two corners.
LEVELS = {
    "low": (20, 0.02, "own"),
    "high": (14, 0.2, "estimated"),
    "fine-estimated": (20, 0.02, "estimated"),
}
FACTORS = {
    "forgetting": (0.25, 4.0),
    "filter_time_constant": (0.5, 2.0),
    "initial_information": (0.1, 10.0),
    # sensors.velocity_window (an even number of periods nearest factor x the
    # rule's) and estimator.start_time: the estimated-velocity levels only
    "velocity_window": (0.33, 0.5, 2.0),
    "start_time": (0.5, 2.0),
}
#: The control period of the cells (s), for an even window.
TIME_STEP = 5e-4


def swept_value(setting: str, factor: float, value: float) -> float:
    """factor x the rule's value; a window rounded to 2m >= 2 periods."""
    if setting != "velocity_window":
        return factor * value
    m = max(1, round(factor * value / (2 * TIME_STEP)))
    return 2 * m * TIME_STEP


NEAR = 1.3


def rule_values(robot: str, level: str) -> dict:
    """{field: value} the rule chooses for the cell (in-process)."""
    from drakeft.configs import load_config
    from drakeft.experiments.dynamic.auto import auto_settings

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "cell.yaml"
        path.write_text(cell_yaml(robot, *LEVELS[level], seed=0))
        _, config = load_config(str(path))
    return {k.split(".", 1)[1]: v["value"] for k, v in auto_settings(config).items()}


def value_of(row: dict, setting: str) -> float:
    v = row["value"]
    return v.get(setting, float("nan")) if isinstance(v, dict) else v


def summary(rows: list) -> str:
    out = [
        "| robot | noise | setting | factor | value | all-param err | floor | "
        "err / best of sweep | load |",
        "|" + "---|" * 9,
    ]
    verdicts = []
    groups: dict = {}
    for r in rows:
        groups.setdefault((r["robot"], r["level"]), []).append(r)
    for (robot, level), rs in sorted(groups.items()):
        for setting in FACTORS:
            sweep = [r for r in rs if r["setting"] in (setting, "rule")]
            if len(sweep) < 2:
                continue
            errs = [
                r["estimator_final_rel_error"]
                for r in sweep
                if r.get("estimator_final_rel_error") is not None
            ]
            if not errs:
                continue
            best = min(errs)
            for r in sorted(sweep, key=lambda r: r["factor"]):
                e = r.get("estimator_final_rel_error")
                out.append(
                    f"| {robot} | {level} | {setting} | {r['factor']:g} | "
                    f"{value_of(r, setting):.3g} | "
                    + ("-" if e is None else f"{e:.2e}")
                    + f" | {r.get('batch_ls_settled_rel_error') or float('nan'):.2e} | "
                    + ("-" if e is None else f"{e / best:.2f}")
                    + f" | {r['load']:.1f} |"
                )
            rule = [r for r in sweep if r["setting"] == "rule"]
            if (
                rule
                and rule[0].get("estimator_final_rel_error") is not None
                and (len(sweep) > 1)
            ):
                ratio = rule[0]["estimator_final_rel_error"] / best
                verdicts.append(
                    f"{robot} {level} {setting}: rule / best = {ratio:.2f} "
                    + ("(near)" if ratio <= NEAR else "(NOT near)")
                )
    return "\n".join(out + [""] + verdicts)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=["baxter", "panda", "ur5"])
    parser.add_argument("--levels", nargs="+", default=list(LEVELS))
    parser.add_argument("--settings", nargs="+", default=list(FACTORS))
    parser.add_argument(
        "--factors", nargs="+", type=float, default=None, help="instead of FACTORS"
    )
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="auto_sweep.jsonl")
    parser.add_argument("--table", action="store_true")
    args = parser.parse_args(argv)
    if args.table:
        print(summary(read_rows(args.out)))
        return 0
    done = {
        (r["robot"], r["level"], r["setting"], r["factor"]) for r in read_rows(args.out)
    }
    cells = []
    for robot in args.robots:
        for level in args.levels:
            rule = rule_values(robot, level)
            if (robot, level, "rule", 1.0) not in done:
                cells.append((robot, level, "rule", 1.0, rule, None))
    for setting in args.settings:  # every arm's rule first, then each setting
        for factor in args.factors or FACTORS[setting]:
            for robot in args.robots:
                for level in args.levels:
                    if (robot, level, setting, factor) in done:
                        continue
                    rule = rule_values(robot, level)
                    if setting not in rule or (
                        setting == "start_time" and rule[setting] == 0.0
                    ):
                        continue  # the robot's velocity: no window, start 0
                    value = swept_value(setting, factor, rule[setting])
                    cells.append(
                        (robot, level, setting, factor, value, {setting: value})
                    )

    def one(c):
        robot, level, setting, factor, value, est = c
        bits, sigma, vel = LEVELS[level]
        label = dict(
            robot=robot,
            level=level,
            setting=setting,
            factor=factor,
            value=value,
            bits=bits,
            sigma=sigma,
            velocity=vel,
            seed=0,
        )
        extra = None
        if est and "velocity_window" in est:
            est, extra = None, est
        text = cell_yaml(robot, bits, sigma, vel, 0, estimator=est, sensors_extra=extra)
        return run_cell(text, label)

    run_grid(
        one, cells, args.out, args.workers, ("robot", "level", "setting", "factor")
    )
    print(summary(read_rows(args.out)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
