"""``drakeft reproduce`` (every experiment of the paper) and ``drakeft run``
(one experiment from a YAML config).
"""

from __future__ import annotations

import sys
import time

import numpy as np
from pydrake.common.yaml import yaml_dump_typed

from drakeft.cli.meshcat import MeshcatOutput

#: Simulated seconds per run with --quick (kinematic, dynamic).
QUICK_DURATIONS = {"kinematic": 4.0, "dynamic": 2.0}


def reproduce(args) -> int:
    from drakeft.configs import load_paper_config
    from drakeft.experiments.paper import (
        RunPool,
        dynamic_run_configs,
        kinematic_run_configs,
        reproduce_dynamic,
        reproduce_kinematic,
    )
    from drakeft.io import atomic_output_dir, check_output_dir, write_json
    from drakeft.report import diverged_runs, write_report

    start = time.perf_counter()
    quick = args.quick
    kin = load_paper_config(
        "kinematic", **({"duration": QUICK_DURATIONS["kinematic"]} if quick else {})
    )
    dyn = load_paper_config(
        "dynamic", **({"duration": QUICK_DURATIONS["dynamic"]} if quick else {})
    )
    check_output_dir(args.out, args.force)
    view = MeshcatOutput(args.meshcat, args.html, args.out, args.force)
    with (
        view.output() as html_tmp,
        atomic_output_dir(args.out, args.force, command="reproduce") as tmp,
    ):
        if args.jobs > 1 and view.meshcat is None:
            # One pool for both groups: the dynamic FT run first (its realtime
            # factor is reported), then the kinematic runs, then the rest.
            dyn_runs = dynamic_run_configs(dyn)
            with RunPool(args.jobs) as pool:
                started = time.perf_counter()
                first = pool.submit({"ft": dyn_runs.pop("ft")}, "dynamic")
                kin_runs = pool.submit(kinematic_run_configs(kin), "kinematic")
                dyn_rest = pool.submit(dyn_runs, "dynamic")
                kinematic = reproduce_kinematic(
                    kin,
                    tmp / "kinematic",
                    results=pool.gather(kin_runs),
                    started=started,
                )
                dynamic = reproduce_dynamic(
                    dyn,
                    tmp / "dynamic",
                    results=pool.gather(first) | pool.gather(dyn_rest),
                    started=started,
                )
        else:
            kinematic = reproduce_kinematic(
                kin, tmp / "kinematic", jobs=args.jobs, meshcat=None
            )
            dynamic = reproduce_dynamic(dyn, tmp / "dynamic", meshcat=view.meshcat)
        wall = time.perf_counter() - start
        diverged = diverged_runs(kinematic, dynamic)
        write_report(tmp, kinematic, dynamic, wall, quick)
        write_json(
            tmp / "summary.json",
            dict(
                quick=quick,
                wall_time_s=wall,
                kinematic_wall_time_s=kinematic["total_wall_time_s"],
                dynamic_wall_time_s=dynamic["script_wall_time_s"],
                dynamic_ft_realtime_factor=dynamic["realtime_factor"],
                diverged=diverged,
            ),
        )
        view.save(html_tmp, tmp)
    view.report()
    if diverged:
        print(
            f"drakeft: {len(diverged)} run(s) diverged ({diverged[0]}); "
            f"results so far in {args.out}/report.md",
            file=sys.stderr,
        )
        return 3
    print(
        f"drakeft reproduce: wrote {args.out}/report.md in "
        f"{time.perf_counter() - start:.1f} s",
        file=sys.stderr,
    )
    return 0


def run_config(args) -> int:
    from drakeft.configs import load_config
    from drakeft.experiments.dynamic import run_dynamic_experiment
    from drakeft.experiments.kinematic import run_kinematic_experiment
    from drakeft.experiments.paper import dynamic_logs, save_logs
    from drakeft.experiments.seeds import (
        plot_bands,
        seed_config,
        seed_row,
        summarize,
        write_seeds_csv,
    )
    from drakeft.io import atomic_output_dir, check_output_dir, write_json
    from drakeft.progress import ProgressMonitor

    overrides = {} if args.duration is None else {"duration": args.duration}
    name, config = load_config(args.config, **overrides)
    if name == "payload":  # issue 23: its own loop (drakeft.payload.experiment)
        from drakeft.payload.experiment import write_payload_run

        return write_payload_run(config, args, args.config)
    check_output_dir(args.out, args.force)
    view = MeshcatOutput(args.meshcat, args.html, args.out, args.force)
    monitor = ProgressMonitor(f"{name} {args.config.name}", config.duration)
    attach = monitor.attach if monitor.enabled else None
    seeds = args.seeds or 1
    try:  # before the run: a sensor set the rule cannot serve is bad input
        chosen = _chosen_settings(name, config)
    except ValueError as e:
        from drakeft.configs import ConfigError

        raise ConfigError(args.config, None, str(e).splitlines()[0]) from None
    for line in chosen:
        print(f"drakeft run: {line}", file=sys.stderr)
    with (
        view.output() as html_tmp,
        atomic_output_dir(args.out, args.force, command="run") as tmp,
    ):
        (tmp / "config.yaml").write_text(yaml_dump_typed(config))
        rows, curves, per_seed, diverged = [], [], [], None
        for i in range(seeds):
            cfg = seed_config(name, config, i)
            if name == "kinematic":
                result = run_kinematic_experiment(
                    cfg, monitor=attach, meshcat=view.meshcat
                )
                monitor.finish()
                from drakeft.experiments.paper import kinematic_metrics

                metrics = kinematic_metrics({"run": result}, result["wall_time_s"])
                metrics["rejected_samples"] = result["rejected_samples"]
                metrics["batch_ls_final_abs_error"] = result["batch_ls_final_abs_error"]
                metrics["auto_settings"] = result["auto_settings"]
                metrics["unidentifiable"] = result["unidentifiable"]
                run_diverged = result["diverged"]
                logs = result["logs"]
                seen = [
                    k not in result["unidentifiable"] for k in result["parameter_names"]
                ]
                err = np.abs(logs["theta_hat"] - result["theta_true"])[:, seen]
                err = err.max(axis=1)
                curve = (logs["t_estimate"][::10], err[::10])
                row = seed_row(name, result, cfg.noise_seed)
            else:
                result = run_dynamic_experiment(
                    cfg, monitor=attach, meshcat=view.meshcat
                )
                monitor.finish()
                metrics = dict(result.metrics)
                metrics["base_names"] = list(result.base_names)
                metrics["phi_r"] = result.phi_r
                run_diverged = metrics.get("diverged")
                logs = dynamic_logs(result)
                curve = None
                if result.qb is not None:
                    rel = np.linalg.norm(result.qb - result.phi_r, axis=1)
                    curve = (result.t, rel / np.linalg.norm(result.phi_r))
                row = seed_row(name, metrics, cfg.sensors.seed)
            diverged = diverged or run_diverged
            if i == 0:
                first, first_logs = metrics, logs
            rows.append(row)
            curves.append(curve)
            per_seed.append(row["seed"])
        metrics = first
        save_logs(tmp / "logs.npz", {"run": first_logs})
        if args.seeds:
            write_seeds_csv(tmp / "seeds.csv", rows)
            metrics["seeds"] = per_seed
            metrics["summary"] = summarize(rows)
            if all(c is not None for c in curves):
                k = min(len(c[0]) for c in curves)
                ylabel = (
                    "max |theta_hat - theta| (m)"
                    if name == "kinematic"
                    else "||Q B_c - Phi_r|| / ||Phi_r||"
                )
                plot_bands(
                    tmp / "seeds.png",
                    curves[0][0][:k],
                    np.array([c[1][:k] for c in curves]),
                    ylabel,
                    f"{args.config.name}: {seeds} seeds",
                )
        metrics["experiment"] = name
        metrics["config_file"] = str(args.config)
        metrics["diverged"] = diverged
        write_json(tmp / "metrics.json", metrics)
        view.save(html_tmp, tmp)
    view.report()
    if diverged:
        print(
            f"drakeft: run diverged at t = {diverged['time']:.3g} s: "
            f"{diverged['reason']}; results so far in {args.out}",
            file=sys.stderr,
        )
        return 3
    print(f"drakeft run: wrote {args.out}", file=sys.stderr)
    return 0


def _chosen_settings(name: str, config) -> list[str]:
    """One line per setting drakeft chose for a field left unset, then the
    parameters the run cannot identify, and what becomes of the robot's
    Stribeck term (printed before the run)."""
    hidden = ()
    if name == "kinematic":
        from drakeft.experiments.kinematic.build import (
            kinematic_chain,
            resolve_estimator,
            unidentifiable,
        )

        chain = kinematic_chain(config.robot)
        resolved, auto = resolve_estimator(config, chain)
        hidden = unidentifiable(resolved.estimator, chain)
        estimator = resolved.estimator
    else:
        from drakeft.experiments.dynamic.auto import auto_settings
        from drakeft.experiments.dynamic.composite_settings import (
            composite_auto_settings,
        )
        from drakeft.experiments.dynamic.gains import gain_settings, robot_of
        from drakeft.experiments.dynamic.joint_model import stribeck_note

        auto = {
            **auto_settings(config),
            **composite_auto_settings(config),
            **gain_settings(config),
        }
    lines = [
        f"{field} = {chosen['value']} (unset; {chosen['reason']})"
        for field, chosen in auto.items()
    ]
    if name != "kinematic" and config.robot.stribeck is not None:
        lines.append(stribeck_note(config, robot_of(config)))
    if hidden:
        lines.append(
            f"estimator {estimator} cannot identify {', '.join(hidden)}; they are "
            "left out of final_abs_error (metrics.json: unidentifiable)"
        )
    return lines
