"""Dynamic estimation and adaptive control of the Baxter arm (Figs. 16-25, Table III).

Runs the paper's setup (Section V-B; diagrams/dynamic_estimation.yaml) with the
FT controller and estimator, the adaptive law after [26], the Slotine-Li
gradient law, a PID controller, the FT law without model reduction (70
parameters), and the FT law with the literal sign robust term (chattering
comparison). Writes to --out:

- fig16..fig22_tracking_joint*.png, fig23_tracking_rmse.png,
  fig24_parameters.png, fig25_parameter_rmse.png, robust_term_chattering.png;
- table3.md, table3.csv (every base parameter: real, FT, adaptive, Slotine-Li);
- metrics.json.

    python diagrams/dynamic_estimation.py --out results/dynamic [--duration 30]
"""

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

from drakeft.experiments.dynamic import (
    LABELS,
    design_checks,
    load_dynamic_config,
    run_dynamic_experiment,
    write_parameter_figure,
    write_parameter_rmse_figure,
    write_rmse_figure,
    write_robust_term_figure,
    write_table3,
    write_tracking_figures,
)
from drakeft.io import atomic_output_dir, write_json
from drakeft.progress import ProgressMonitor

HERE = Path(__file__).resolve().parent
DEFAULT_CONFIG = HERE / "dynamic_estimation.yaml"

#: Runs: name -> overrides of the loaded config.
RUNS = {
    "ft": {},
    "slotine_li": {"controller": "slotine_li"},
    "na2015": {"controller": "na2015"},
    "pid": {"controller": "pid"},
    "ft_full": {"controller": "ft_full"},
    "ft_sign": {"robust_term": "sign"},
}
#: Metrics copied per controller into metrics.json.
_KEYS = (
    "tracking_rmse",
    "tracking_rmse_overall",
    "tracking_start_s",
    "max_abs_tracking_error",
    "final_param_error",
    "final_rel_error",
    "num_outside_tolerance",
    "time_to_rel_error_5pct",
    "time_to_rel_error_1pct",
    "final_qb_rel_error",
    "wall_time_s",
    "realtime_factor",
    "torque_tv_per_s",
    "torque_tv_per_s_per_joint",
    "saturation_clips",
    "saturation_clips_per_joint",
    "max_abs_torque",
    "estimator_holds",
    "controller_update_s",
    "controller_regressor_s",
    "estimator_update_s",
    "estimator_regressor_s",
    "drake_overhead_s",
    "regressor_s",
)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        help="simulated time per run (s); default from the config",
    )
    parser.add_argument("--config", type=Path, default=DEFAULT_CONFIG)
    parser.add_argument(
        "--runs",
        nargs="*",
        default=list(RUNS),
        help=f"subset of {list(RUNS)} (ft is always run)",
    )
    args = parser.parse_args(argv)
    overrides = {} if args.duration is None else {"duration": args.duration}
    config = load_dynamic_config(args.config, **overrides)
    names = ["ft"] + [k for k in args.runs if k != "ft"]
    unknown = [k for k in names if k not in RUNS]
    if unknown:
        parser.error(f"unknown runs {unknown}; choose from {list(RUNS)}")

    t_start = time.perf_counter()
    results = {}
    for name in names:
        cfg = dataclasses.replace(config, **RUNS[name])
        monitor = ProgressMonitor(name, cfg.duration)
        # A monitor is a Python call after every step: attach it only when it
        # prints (a terminal), so that timed runs do not pay for it.
        results[name] = run_dynamic_experiment(
            cfg, monitor=monitor.attach if monitor.enabled else None
        )
        monitor.finish()
        m = results[name].metrics
        print(
            f"{name:10s} tracking RMSE {m['tracking_rmse_overall']}, rel. param "
            f"error {m['final_rel_error']}, wall {m['wall_time_s']:.1f} s "
            f"({m['realtime_factor']:.1f}x realtime)",
            file=sys.stderr,
        )

    ft = results["ft"]
    metrics = {
        "num_base": int(ft.phi_r.shape[0]),
        "base_names": list(ft.base_names),
        "phi_r": ft.phi_r.tolist(),
        "duration_s": config.duration,
        "realtime_factor": ft.metrics["realtime_factor"],
        "ft_timing_breakdown_s": {
            "wall": ft.metrics["wall_time_s"],
            "regressor (controller + estimator)": ft.metrics["regressor_s"],
            "controller update excl. regressor": ft.metrics["controller_update_s"]
            - ft.metrics["controller_regressor_s"],
            "estimator update excl. regressor": ft.metrics["estimator_update_s"]
            - ft.metrics["estimator_regressor_s"],
            "drake (integrator, plant, loggers, event dispatch)": ft.metrics[
                "drake_overhead_s"
            ],
        },
        "acceptance": {
            "ft_all_base_within_tolerance": ft.metrics["num_outside_tolerance"] == 0,
            "ft_tracking_below_slotine_li_and_pid": all(
                ft.metrics["tracking_rmse_overall"]
                < results[k].metrics["tracking_rmse_overall"]
                for k in ("slotine_li", "pid")
                if k in results
            ),
            "ft_realtime_factor_at_least_3": ft.metrics["realtime_factor"] >= 3.0,
        },
        "config": dataclasses.asdict(config),
        "labels": {k: LABELS[k] for k in names},
        "controllers": {
            k: {key: r.metrics.get(key) for key in _KEYS} for k, r in results.items()
        },
    }
    metrics["design_checks"] = design_checks(config)
    per_joint = {}
    for k in ("slotine_li", "pid", "na2015"):
        if k in results:
            a = np.asarray(ft.metrics["tracking_rmse"])
            b = np.asarray(results[k].metrics["tracking_rmse"])
            per_joint[k] = [int(j + 1) for j in np.flatnonzero(a >= b)]
    metrics["joints_where_ft_tracking_not_lower"] = per_joint

    with atomic_output_dir(args.out) as tmp:
        figures = write_tracking_figures(results, tmp)
        figures.append(write_rmse_figure(results, tmp))
        figures.append(write_parameter_figure(ft, tmp))
        figures.append(write_parameter_rmse_figure(results, tmp))
        robust = write_robust_term_figure(results, tmp)
        if robust:
            figures.append(robust)
        write_table3(results, tmp)
        metrics["figures"] = figures
        metrics["script_wall_time_s"] = time.perf_counter() - t_start
        write_json(tmp / "metrics.json", metrics)
    print(f"wrote {args.out} in {time.perf_counter() - t_start:.1f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
