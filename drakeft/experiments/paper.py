"""The paper's two figure groups, as functions the diagram scripts and the CLI share.

- :func:`reproduce_kinematic`: Figs. 4-13, five runs of the kinematic-estimation
  diagram (FT, gradient, FT with noise sigma in {0.005, 0.01, 0.02}).
- :func:`reproduce_dynamic`: Figs. 16-25 and Table III, the dynamic-estimation
  diagram with the FT controller and its baselines.

Each writes its figures, logs (``logs.npz``), ``config.yaml`` and ``metrics.json``
into a folder it is given. Callers that want all-or-nothing output wrap it in
:func:`drakeft.io.atomic_output_dir`. The runs of both groups can share one
pool of processes (:class:`drakeft.experiments.pool.RunPool`, importable from
here too).
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump_typed

from drakeft.experiments.dynamic import (
    AdaptiveFiniteTime,
    DynamicExperimentConfig,
    Na2015,
    NoEstimator,
    Pid,
    SlotineLi,
    config_record,
    design_checks,
    labels,
    robot_of,
    run_dynamic_experiment,
    write_parameter_figure,
    write_parameter_rmse_figure,
    write_rmse_figure,
    write_robust_term_figure,
    write_table3,
    write_tracking_figures,
)
from drakeft.experiments.kinematic import (
    KinematicExperimentConfig,
    gradient_gain_sweep,
    run_kinematic_experiments,
    write_kinematic_figures,
)
from drakeft.experiments.pool import RunPool
from drakeft.io import write_json
from drakeft.progress import ProgressMonitor

__all__ = [
    "DYNAMIC_KEYS",
    "DYNAMIC_RUNS",
    "KINEMATIC_DIAGNOSTIC_KEYS",
    "KINEMATIC_RUN_KEYS",
    "SIGMAS",
    "SWEEP_GAINS",
    "RunPool",
    "dynamic_logs",
    "dynamic_run_configs",
    "kinematic_metrics",
    "kinematic_run_configs",
    "reproduce_dynamic",
    "reproduce_kinematic",
    "save_logs",
]

# ---------------------------------------------------------------------- kinematic

#: Noise intensities of Figs. 8-13.
SIGMAS = (0.005, 0.01, 0.02)
#: Gains of the gradient-baseline sweep (s).
SWEEP_GAINS = (10, 30, 100, 300, 1e3, 3e3, 1e4, 3e4, 1e5, 3e5, 1e6, 3e6, 1e7)
#: Keys of each run entry in metrics.json (issue 4).
KINEMATIC_RUN_KEYS = (
    "final_abs_error",
    "time_to_1mm",
    "theorem1_bound",
    "wall_time_s",
    "sim_time_s",
)
KINEMATIC_DIAGNOSTIC_KEYS = (
    "batch_ls_final_abs_error",
    "max_abs_error_after_30s",
    "max_error_growth",
    "max_residual",
    "rejected_count",
    "rejected_samples",
    "diverged",
    "theorem1_T_e",
    "theorem1_sigma",
    "speed_limit_time_s",
    "simulate_wall_time_s",
)


def kinematic_run_configs(
    config: KinematicExperimentConfig,
) -> dict[str, KinematicExperimentConfig]:
    """The runs of the figure group, derived from one config: the paper's five
    (ft, gradient, ft_sigma_S) and the position-level FT on each noise
    (position_sigma_S)."""
    runs = {
        "ft": dataclasses.replace(config, estimator="ft", noise_sigma=0.0),
        "gradient": dataclasses.replace(config, estimator="gradient", noise_sigma=0.0),
    }
    for sigma in SIGMAS:
        runs[f"ft_sigma_{sigma:g}"] = dataclasses.replace(
            config, estimator="ft", noise_sigma=sigma
        )
    # Issue 11: the position-level form of law (12) on the same noise (the
    # same noise_seed, so the same draws), shown next to the paper's form.
    for sigma in SIGMAS:
        runs[f"position_sigma_{sigma:g}"] = dataclasses.replace(
            config, estimator="position", noise_sigma=sigma
        )
    return runs


def kinematic_metrics(results: dict[str, dict], total_wall: float) -> dict:
    """metrics.json of the kinematic group (issue 4 layout plus diagnostics)."""
    first = next(iter(results.values()))
    runs, diagnostics = {}, {}
    for name, r in results.items():
        runs[name] = {k: r[k] for k in KINEMATIC_RUN_KEYS}
        c = r["config"]
        diagnostics[name] = {k: r[k] for k in KINEMATIC_DIAGNOSTIC_KEYS} | dict(
            estimator=c.estimator,
            gain=c.gradient_gain if c.estimator == "gradient" else c.gain,
            noise_sigma=c.noise_sigma,
            noise_seed=c.noise_seed,
            noise_sample_period=c.noise_sample_period,
            final_error_norm=float(np.linalg.norm(r["final_abs_error"])),
        )
        logs = r["logs"]
        peak = int(np.argmax(logs["excitation"]))
        diagnostics[name]["lambda_min_peak"] = float(logs["excitation"][peak])
        diagnostics[name]["lambda_min_peak_time_s"] = float(logs["t"][peak])
        if "disturbance" in logs:
            diagnostics[name]["max_abs_disturbance"] = float(
                np.abs(logs["disturbance"]).max()
            )
    return dict(
        robot=first["robot"],
        num_joints=first["num_joints"],
        # The identifiable kinematic combinations (Baxter: the six DH lengths).
        num_base=first["num_parameters"],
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


def save_logs(path: Path, logs_by_run: dict[str, dict[str, np.ndarray]]) -> None:
    arrays = {}
    for run, logs in logs_by_run.items():
        for key, value in logs.items():
            if value is not None:
                arrays[f"{run}/{key}"] = np.asarray(value)
    np.savez_compressed(path, **arrays)


def reproduce_kinematic(
    config: KinematicExperimentConfig,
    out_dir: str | Path,
    jobs: int = 2,
    gradient_sweep: bool = False,
    progress: bool | None = None,
    meshcat=None,
    results: dict | None = None,
    started: float | None = None,
) -> dict:
    """Runs Figs. 4-13 and writes figures, logs.npz, config.yaml, metrics.json.

    ``results``: the runs of :func:`kinematic_run_configs` already made (e.g.
    by a :class:`RunPool`); they are then not run again here. ``started``: the
    time.perf_counter() at which the group's runs began (default: now), for
    the group's wall time.
    """
    start = time.perf_counter() if started is None else started
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    sweep = None
    if gradient_sweep:
        sweep = gradient_gain_sweep(config, SWEEP_GAINS, jobs)
        write_json(out_dir / "gradient_sweep.json", sweep)
    show = sys.stderr.isatty() if progress is None else progress
    if results is None:
        results = run_kinematic_experiments(
            kinematic_run_configs(config), jobs, progress=show, meshcat=meshcat
        )
    figures = write_kinematic_figures(results, out_dir)
    (out_dir / "config.yaml").write_text(yaml_dump_typed(config))
    save_logs(out_dir / "logs.npz", {k: r["logs"] for k, r in results.items()})
    metrics = kinematic_metrics(results, time.perf_counter() - start)
    metrics["figures"] = [Path(f).name for f in figures]
    if sweep is not None:
        metrics["gradient_sweep"] = sweep
    write_json(out_dir / "metrics.json", metrics)
    return metrics


# ------------------------------------------------------------------------ dynamic

#: Runs of the dynamic group: name -> the run's config from the group's (FT)
#: config. The baselines run with their config's defaults; "ft_full" is the FT
#: run without model reduction, "ft_sign" the FT controller with the literal
#: sign robust term (chattering comparison).
DYNAMIC_RUNS = {
    "ft": lambda c: c,
    "slotine_li": lambda c: dataclasses.replace(
        c, controller=SlotineLi(), estimator=NoEstimator()
    ),
    "na2015": lambda c: dataclasses.replace(c, controller=Na2015()),
    "pid": lambda c: dataclasses.replace(c, controller=Pid(), estimator=NoEstimator()),
    "ft_full": lambda c: dataclasses.replace(c, model_reduction=False),
    "ft_sign": lambda c: dataclasses.replace(
        c, controller=dataclasses.replace(c.controller, robust_term="sign")
    ),
    # The robot's own control rates (issue 14): the paper's gains, with the
    # sample-rate-aware law; at 500 Hz it needs the URDF's inertia as M_hat
    # (without a prior it diverges: README "Rates").
    "ft_1khz": lambda c: dataclasses.replace(
        c,
        time_step=1e-3,
        controller=dataclasses.replace(
            c.controller, discretization="sample_rate_aware"
        ),
    ),
    "ft_500hz": lambda c: dataclasses.replace(
        c,
        time_step=2e-3,
        controller=dataclasses.replace(
            c.controller, discretization="sample_rate_aware", nominal_inertia="urdf"
        ),
    ),
}
#: Metrics copied per controller into metrics.json.
DYNAMIC_KEYS = (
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
    "rejected_samples",
    "sim_time_s",
    "diverged",
    "controller_update_s",
    "controller_regressor_s",
    "estimator_update_s",
    "estimator_regressor_s",
    "drake_overhead_s",
    "regressor_s",
)


def dynamic_logs(result) -> dict[str, np.ndarray]:
    return dict(
        t=result.t,
        q=result.q,
        v=result.v,
        q_desired=result.q_d,
        v_desired=result.v_d,
        t_tau=result.t_tau,
        tau=result.tau,
        phi_hat=result.phi_hat,
        qb=result.qb,
        excitation=result.excitation,
        phi_r=result.phi_r,
    )


def dynamic_run_configs(
    config: DynamicExperimentConfig, runs: list[str] | None = None
) -> dict[str, DynamicExperimentConfig]:
    """name -> config of the dynamic group's runs ("ft" first) from its FT config."""
    names = ["ft"] + [k for k in (runs or list(DYNAMIC_RUNS)) if k != "ft"]
    unknown = [k for k in names if k not in DYNAMIC_RUNS]
    if unknown:
        raise ValueError(f"unknown runs {unknown}; choose from {list(DYNAMIC_RUNS)}")
    if not isinstance(config.controller, AdaptiveFiniteTime) or not (
        config.model_reduction
    ):
        raise ValueError(
            "reproduce_dynamic runs the group from an FT config (controller: ft)"
        )
    return {name: DYNAMIC_RUNS[name](config) for name in names}


def reproduce_dynamic(
    config: DynamicExperimentConfig,
    out_dir: str | Path,
    runs: list[str] | None = None,
    progress: bool | None = None,
    meshcat=None,
    results: dict | None = None,
    started: float | None = None,
) -> dict:
    """Runs Figs. 16-25 / Table III; writes figures, tables, logs, metrics.json.

    Args:
        runs: subset of DYNAMIC_RUNS ("ft" is always run first).
        meshcat: shows the FT run live (and records it, for a static replay).
        results: the runs of :func:`dynamic_run_configs` already made (e.g. by
            a :class:`RunPool`); they are then not run again here.
        started: the time.perf_counter() at which the group's runs began
            (default: now), for the group's wall time.
    """
    start = time.perf_counter() if started is None else started
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    configs = dynamic_run_configs(config, runs)
    names = list(configs)
    show = sys.stderr.isatty() if progress is None else progress
    if results is None:
        results = {}
        for name, cfg in configs.items():
            monitor = ProgressMonitor(f"dynamic {name}", cfg.duration, force=show)
            # A monitor is a Python call after every step: attach it only when
            # it prints, so that timed runs do not pay for it.
            results[name] = run_dynamic_experiment(
                cfg,
                monitor=monitor.attach if show else None,
                meshcat=meshcat if name == "ft" else None,
            )
            monitor.finish()
    results = {k: results[k] for k in names}

    ft = results["ft"]
    robot = robot_of(config)
    base = robot.base
    metrics = {
        "robot": ft.metrics["robot"],
        "num_joints": int(robot.num_joints),
        "num_base": int(ft.phi_r.shape[0]),
        "num_alone": int(base.num_alone),
        "num_combined": int(base.num_combined),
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
            # None (a run that diverged before the tracking window) fails.
            "ft_tracking_below_slotine_li_and_pid": all(
                ft.metrics["tracking_rmse_overall"] is not None
                and results[k].metrics["tracking_rmse_overall"] is not None
                and ft.metrics["tracking_rmse_overall"]
                < results[k].metrics["tracking_rmse_overall"]
                for k in ("slotine_li", "pid")
                if k in results
            ),
            "ft_realtime_factor_at_least_3": ft.metrics["realtime_factor"] >= 3.0,
        },
        "config": config_record(config),
        "labels": {k: labels(base.num_standard)[k] for k in names},
        "controllers": {
            k: {key: r.metrics.get(key) for key in DYNAMIC_KEYS}
            for k, r in results.items()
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

    figures = write_tracking_figures(results, out_dir)
    figures.append(write_rmse_figure(results, out_dir))
    figures.append(write_parameter_figure(ft, out_dir))
    figures.append(write_parameter_rmse_figure(results, out_dir))
    robust = write_robust_term_figure(results, out_dir)
    if robust:
        figures.append(robust)
    write_table3(results, out_dir)
    (out_dir / "config.yaml").write_text(yaml_dump_typed(config))
    save_logs(out_dir / "logs.npz", {k: dynamic_logs(r) for k, r in results.items()})
    metrics["figures"] = [Path(f).name for f in figures]
    metrics["script_wall_time_s"] = time.perf_counter() - start
    write_json(out_dir / "metrics.json", metrics)
    return metrics
