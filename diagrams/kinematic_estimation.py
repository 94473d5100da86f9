"""Finite-time kinematic estimation of the Baxter DH lengths (paper Figs. 4-13).

Runs five simulations of the kinematic-estimation diagram with the paper's
setup (diagrams/kinematic_estimation.yaml): the FT estimator, the gradient
baseline, and the FT estimator with measurement noise sigma in {0.005, 0.01,
0.02}. Writes to --out: PNG figures (fig04..fig13), metrics.json, and the
config used (config.yaml). With --gradient-sweep it first runs the gradient
baseline over a gain grid and writes gradient_sweep.json (the YAML's
gradient_gain is the best of that sweep).

    python diagrams/kinematic_estimation.py --out results/kinematic [--duration 40]
"""

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump_typed

from drakeft.experiments.kinematic import (
    KinematicExperimentConfig,
    gradient_gain_sweep,
    load_kinematic_config,
    run_kinematic_experiments,
    write_kinematic_figures,
)
from drakeft.io import atomic_output_dir, write_json

HERE = Path(__file__).resolve().parent
DEFAULT_CONFIG = HERE / "kinematic_estimation.yaml"
#: Noise intensities of Figs. 8-13.
SIGMAS = (0.005, 0.01, 0.02)
#: Gains of the gradient-baseline sweep (s).
SWEEP_GAINS = (10, 30, 100, 300, 1e3, 3e3, 1e4, 3e4, 1e5, 3e5, 1e6, 3e6, 1e7)
#: Keys of each run entry in metrics.json (issue 4).
RUN_KEYS = (
    "final_abs_error",
    "time_to_1mm",
    "theorem1_bound",
    "wall_time_s",
    "sim_time_s",
)
DIAGNOSTIC_KEYS = (
    "max_abs_error_after_30s",
    "max_error_growth",
    "max_residual",
    "rejected_count",
    "theorem1_T_e",
    "theorem1_sigma",
    "speed_limit_time_s",
    "simulate_wall_time_s",
)


def run_configs(
    config: KinematicExperimentConfig,
) -> dict[str, KinematicExperimentConfig]:
    """The five runs of the figure group, derived from one config."""
    runs = {
        "ft": dataclasses.replace(config, estimator="ft", noise_sigma=0.0),
        "gradient": dataclasses.replace(config, estimator="gradient", noise_sigma=0.0),
    }
    for sigma in SIGMAS:
        runs[f"ft_sigma_{sigma:g}"] = dataclasses.replace(
            config, estimator="ft", noise_sigma=sigma
        )
    return runs


def metrics_of(results: dict[str, dict], total_wall: float) -> dict:
    first = next(iter(results.values()))
    runs, diagnostics = {}, {}
    for name, r in results.items():
        runs[name] = {k: r[k] for k in RUN_KEYS}
        c = r["config"]
        diagnostics[name] = {k: r[k] for k in DIAGNOSTIC_KEYS} | dict(
            estimator=c.estimator,
            gain=c.gain if c.estimator == "ft" else c.gradient_gain,
            noise_sigma=c.noise_sigma,
            noise_seed=c.noise_seed,
            noise_sample_period=c.noise_sample_period,
            final_error_norm=float(np.linalg.norm(r["final_abs_error"])),
        )
    return dict(
        parameter_names=first["parameter_names"],
        theta_true=first["theta_true"],
        runs=runs,
        diagnostics=diagnostics,
        notes=dict(
            theorem1_bound=(
                "||theta_tilde(0)|| / (Gamma sigma) + T_e, minimized over T_e on "
                "the log grid with sigma = min_{t >= T_e} lambda_min(D(t)); FT runs "
                "only (null for the gradient baseline)"
            ),
            time_to_1mm="first time ||theta_hat - theta|| < 1e-3 m (1 ms resolution)",
            noise="d = sigma w, w white Gaussian of variance 10^0.1 (1 dBW), "
            "drawn every noise_sample_period s by a Drake RandomSource seeded "
            "with noise_seed",
        ),
        total_wall_time_s=total_wall,
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument(
        "--duration", type=float, default=None, help="simulated seconds (default: YAML)"
    )
    parser.add_argument("--config", type=Path, default=DEFAULT_CONFIG)
    parser.add_argument(
        "--jobs", type=int, default=2, help="worker processes for the runs"
    )
    parser.add_argument(
        "--gradient-sweep",
        action="store_true",
        help="also sweep the gradient gain (writes gradient_sweep.json)",
    )
    args = parser.parse_args(argv)

    start = time.perf_counter()
    overrides = {} if args.duration is None else {"duration": args.duration}
    config = load_kinematic_config(args.config, overrides)
    with atomic_output_dir(args.out) as tmp:
        sweep = None
        if args.gradient_sweep:
            sweep = gradient_gain_sweep(config, SWEEP_GAINS, args.jobs)
            write_json(tmp / "gradient_sweep.json", sweep)
        results = run_kinematic_experiments(run_configs(config), args.jobs)
        write_kinematic_figures(results, tmp)
        (tmp / "config.yaml").write_text(yaml_dump_typed(config))
        metrics = metrics_of(results, time.perf_counter() - start)
        if sweep is not None:
            metrics["gradient_sweep"] = sweep
        write_json(tmp / "metrics.json", metrics)
    for name, r in metrics["runs"].items():
        print(
            f"{name:16s} max|err| {max(r['final_abs_error']):.2e} m  "
            f"t<1mm {r['time_to_1mm']}  bound {r['theorem1_bound']}  "
            f"wall {r['wall_time_s']:.1f} s",
            file=sys.stderr,
        )
    print(f"total {time.perf_counter() - start:.1f} s -> {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
