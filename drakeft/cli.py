"""The ``drakeft`` command: reproduce the paper, run one experiment, describe the model.

drakeft reproduce [--out DIR] [--force] [--quick] [--jobs N] [--meshcat] [--html FILE]
drakeft run CONFIG.yaml [--out DIR] [--force] [--duration S] [--seeds N]
            [--meshcat] [--html FILE]
drakeft model [--robot NAME|FILE.yaml|FILE.urdf]
drakeft design-excitation --robot NAME|FILE.yaml --out FILE.yaml [--force]
            [--time-step S] ...
drakeft benchmark BENCH.yaml --out DIR [--force] [--workers N | --scheduler ADDRESS]
            [--resume]
drakeft identify LOG --robot NAME|ROBOT.yaml --out DIR [--force] [--method ...]
    (see drakeft.identification.command)
drakeft drive / sim-driver (see drakeft.drive.command)

Every file or folder a command writes follows one discipline (drakeft.io): an
output folder is replaced only if drakeft wrote it (its manifest), a single file
(--html, design-excitation --out) only with --force; both are checked before the
work starts and written atomically, and no signal leaves half-written results.
No output is, or replaces a folder holding, one of the command's inputs (even
with --force).

Exit status: 0 success; 2 bad config, bad flag, bad log or robot, or an output
that drakeft will not replace; 3 a run diverged (results so far are written,
metrics.json says when and why); 130 Ctrl-C, 143 SIGTERM, 129 SIGHUP (nothing is
written). drakeft benchmark: 2 bad grid, a foreign or damaged results.csv, an
existing results.csv without --resume, or a campaign already running on --out;
1 an unreachable scheduler; 130/143/129 on a signal (the finished cells stay in
results.csv; continue with --resume).
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump_typed

from drakeft.arguments import int_at_least, positive_int, positive_seconds


def _print_model(robot: str | None = None) -> int:
    """Prints the Baxter summary (with the paper's DH table), or that of ``robot``
    (a registered name, a RobotConfig YAML or a URDF file)."""
    if robot is not None:
        from drakeft.robots import RobotError

        try:
            return _print_robot(robot)
        except RobotError as e:
            print(f"drakeft: bad robot: {e}", file=sys.stderr)
            return 2
    from drakeft import models
    from drakeft.kinematics import BAXTER_DH, PAPER_TABLE_II_THETA
    from drakeft.robots import load_robot

    robot = load_robot("baxter")
    plant = robot.plant
    context = plant.CreateDefaultContext()
    print("Baxter left arm  (models/baxter_left_arm.urdf)")
    print(
        f"  {'joint':<8} {'lower':>8} {'upper':>8} {'vel':>6} {'effort':>7}"
        "  rad, rad/s, N m"
    )
    for k, name in enumerate(models.BAXTER_JOINTS):
        j = plant.GetJointByName(name)
        act = plant.get_joint_actuator(plant.GetJointActuatorIndices()[k])
        print(
            f"  {name:<8} {j.position_lower_limits()[0]:8.4f} "
            f"{j.position_upper_limits()[0]:8.4f} {j.velocity_upper_limits()[0]:6.2f} "
            f"{act.effort_limit():7.1f}"
        )
    print("\nDH table (modified DH, paper Table II), DH frame 0 = dh_frame_0")
    print(f"  {'i':>2} {'alpha_{i-1}':>11} {'a_{i-1}':>9} {'d_i':>9} {'offset':>8}")
    c = BAXTER_DH
    for i in range(c.num_joints):
        print(
            f"  {i + 1:>2} {c.alpha[i]:11.5f} {c.a[i]:9.6f} {c.d[i]:9.6f} "
            f"{c.theta_offset[i]:8.5f}"
        )
    print("  unknown lengths theta (model vs paper):")
    for name, mine, paper in zip(
        c.parameter_names, c.theta, PAPER_TABLE_II_THETA, strict=True
    ):
        print(f"    {name:<3} {mine:9.6f} m   paper {paper:9.5f} m")
    q = np.zeros(7)
    print(f"  FK at q = 0: p_0E = {np.array2string(c.position(q), precision=6)} m")
    print("\nLinks (mass kg, COM in body frame m)")
    total = 0.0
    for name in [
        "left_upper_shoulder",
        "left_lower_shoulder",
        "left_upper_elbow",
        "left_lower_elbow",
        "left_upper_forearm",
        "left_lower_forearm",
        "left_wrist",
        "left_hand",
    ]:
        M = plant.GetBodyByName(name).CalcSpatialInertiaInBodyFrame(context)
        total += M.get_mass()
        print(
            f"  {name:<20} {M.get_mass():8.5f}  "
            f"{np.array2string(M.get_com(), precision=5)}"
        )
    print(f"  total moving mass {total:.5f} kg")
    regressor, base = robot.regressor, robot.base
    print(
        f"\nInertial parameters: {regressor.num_parameters} standard -> "
        f"{base.num_base} "
        f"base ({base.num_alone} alone + {base.num_combined} combinations)"
    )
    return 0


def _print_robot(spec: str) -> int:
    from drakeft.robots import ROBOTS, load_robot

    model = load_robot(spec)
    entry = ROBOTS.get(spec)
    print(f"{model.name}: {entry.description if entry else model.config.urdf}")
    print(f"  urdf {model.config.urdf}")
    print(
        f"  base {model.base_frame} (welded to the world), end effector "
        f"{model.end_effector}, {model.num_joints} joints"
    )
    width = max(len(n) for n in model.joint_names)
    print(
        f"  {'joint':<{width}} {'type':<9} {'lower':>8} {'upper':>8} {'vel':>6} "
        f"{'effort':>7} {'ready':>8}  rad, rad/s, N m (m, m/s, N if prismatic)"
    )
    for k, joint in enumerate(model.regressor.joints):
        print(
            f"  {joint.name():<{width}} {joint.type_name():<9} "
            f"{model.position_lower[k]:8.4f} {model.position_upper[k]:8.4f} "
            f"{model.velocity_limit[k]:6.3g} {model.effort_limit[k]:7.1f} "
            f"{model.q_ready[k]:8.4f}"
        )
    print("\nLinks (mass kg, COM in body frame m; welded bodies lumped in)")
    width = max(len(n) for n in model.link_names)
    total = 0.0
    for k, (name, lumped) in enumerate(
        zip(model.link_names, model.regressor.lumped_body_names, strict=True)
    ):
        m = model.phi[10 * k]
        com = model.phi[10 * k + 1 : 10 * k + 4] / m if m > 0 else np.zeros(3)
        total += m
        extra = f"  (+ {', '.join(lumped[1:])})" if len(lumped) > 1 else ""
        print(f"  {name:<{width}} {m:9.5f}  {np.array2string(com, precision=5)}{extra}")
    print(f"  total moving mass {total:.5f} kg")
    base = model.base
    print(
        f"\nInertial parameters: {model.regressor.num_parameters} standard -> "
        f"{base.num_base} base ({base.num_alone} alone + {base.num_combined} "
        f"combinations); {base.unidentifiable_indices.size} unidentifiable, "
        f"{base.dependent_indices.size} regrouped"
    )
    if model.notes:
        print("\nNotes (how the plant departs from the URDF):")
        for note in model.notes:
            print(f"  - {note}")
    return 0


def _design_excitation(args) -> int:
    """Designs a Fourier excitation for any robot (drakeft.excitation) and writes
    it, with its condition number and closed-loop spectral radius, as YAML.

    --out follows drakeft.io's file rules (an existing file only with --force,
    no folder, /proc, /sys or path under a file), checked before the search and
    written atomically."""
    from drakeft.excitation import check_time_step, design_excitation, minimum_samples
    from drakeft.io import OutputError, atomic_output_file, check_output_file
    from drakeft.robots import RobotError, load_robot

    def fail(message: str) -> int:
        print(f"drakeft: design-excitation: {message}", file=sys.stderr)
        return 2

    try:
        model = load_robot(args.robot)
        check_output_file(args.out, args.force, "--out")
    except (OutputError, RobotError) as e:
        return fail(str(e).splitlines()[0])
    if args.samples < minimum_samples(model):
        return fail(
            f"--samples {args.samples}: expected >= {minimum_samples(model)} for "
            f"{model.name} ({model.base.num_base} base parameters, "
            f"{model.num_joints} joints)"
        )
    try:
        check_time_step(model, args.time_step)
    except ValueError as e:
        return fail(f"--time-step {args.time_step:g}: {e}")
    try:
        design = design_excitation(
            model,
            time_step=args.time_step,
            period=args.period,
            num_harmonics=args.harmonics,
            num_random=args.random,
            num_refine=args.refine,
            num_samples=args.samples,
            seed=args.seed,
        )
        with atomic_output_file(args.out, args.force, "--out") as tmp:
            design.save(tmp)
    except (OutputError, RobotError, ValueError, RuntimeError) as e:
        return fail(str(e).splitlines()[0])
    d = design
    print(
        f"{model.name}: cond(S_r stacked) = {d.cond_fine:.4g} (2000 samples), "
        f"closed-loop spectral radius {d.closed_loop_spectral_radius:.6g} at h = "
        f"{d.time_step:g} s (default gains, Gamma_d = "
        f"{d.gains.adaptation_gain:.4g}), max h lambda_max(M^-1 K) = "
        f"{d.max_damping_step_ratio:.3g}, min axis distance "
        f"{d.min_axis_distance:.3g}; {d.evaluations} candidates in "
        f"{d.wall_time:.1f} s",
        file=sys.stderr,
    )
    np.set_printoptions(precision=3, suppress=True)
    print(f"  q range  {d.q_min}\n           {d.q_max}", file=sys.stderr)
    print(f"  max |qdot|/limit {d.velocity_fraction}", file=sys.stderr)
    print(f"  max |tau|/limit  {d.effort_fraction}", file=sys.stderr)
    print(f"drakeft design-excitation: wrote {args.out}", file=sys.stderr)
    return 0


#: Simulated seconds per run with --quick (kinematic, dynamic).
QUICK_DURATIONS = {"kinematic": 4.0, "dynamic": 2.0}


class _Meshcat:
    """Starts Meshcat on localhost when asked, and saves a static replay.

    ``--html`` follows drakeft.io's file rules, checked here, before any
    simulation: an existing file is replaced only with ``--force``; a folder,
    a path under a file, /proc, /sys or /dev are refused. A file inside
    ``--out`` is written into the output folder (and listed in its manifest).
    """

    def __init__(self, live: bool, html: Path | None, out: Path, force: bool):
        from drakeft.io import OutputError, check_output_file

        self.meshcat = None
        self.html = html
        self.force = force
        self.inside = None  # the replay's path inside --out, if it is there
        if html is not None:
            try:
                target = Path(html).expanduser().resolve()
                out_dir = Path(out).expanduser().resolve()
            except (OSError, RuntimeError):
                target = out_dir = None  # check_output_file says why
            if target is not None and target == out_dir:
                raise OutputError(f"--html {html} is the --out folder; name a file")
            if target is not None and out_dir in target.parents:
                self.inside = target.relative_to(out_dir)
            else:
                check_output_file(html, force, "--html")
        if live or html is not None:
            from pydrake.geometry import StartMeshcat

            self.meshcat = StartMeshcat()
            if live:
                print(f"Meshcat: {self.meshcat.web_url()}", file=sys.stderr)
            if html is not None:
                self.meshcat.StartRecording()

    def output(self):
        """A context for the replay file outside --out: yields its temporary
        path, renamed into place when the block ends without an error (enter
        it before the output folder's block, so that it ends after it)."""
        import contextlib

        from drakeft.io import atomic_output_file

        if self.html is None or self.inside is not None:
            return contextlib.nullcontext(None)
        return atomic_output_file(self.html, self.force, "--html")

    def save(self, html_tmp: Path | None, out_tmp: Path) -> None:
        """Writes the replay: to ``html_tmp`` (from :meth:`output`), or into
        the output folder's temporary ``out_tmp`` if --html is inside --out."""
        if self.meshcat is None or self.html is None:
            return
        from drakeft.io import OutputError
        from drakeft.visualization import static_html

        if self.inside is not None:
            path = out_tmp / self.inside
            if path.exists() or any(p.is_file() for p in path.parents):
                raise OutputError(
                    f"--html {self.html}: drakeft writes {self.inside} in --out "
                    "itself; name another file"
                )
            path.parent.mkdir(parents=True, exist_ok=True)
        else:
            path = html_tmp
        path.write_text(static_html(self.meshcat))

    def report(self) -> None:
        if self.meshcat is not None and self.html is not None:
            print(f"wrote {self.html}", file=sys.stderr)


def _reproduce(args) -> int:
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
    view = _Meshcat(args.meshcat, args.html, args.out, args.force)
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


def _run(args) -> int:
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
    check_output_dir(args.out, args.force)
    view = _Meshcat(args.meshcat, args.html, args.out, args.force)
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
    parameters the run cannot identify (printed before the run)."""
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

        auto = auto_settings(config)
    lines = [
        f"{field} = {chosen['value']} (unset; {chosen['reason']})"
        for field, chosen in auto.items()
    ]
    if hidden:
        lines.append(
            f"estimator {estimator} cannot identify {', '.join(hidden)}; they are "
            "left out of final_abs_error (metrics.json: unidentifiable)"
        )
    return lines


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors: ``drakeft: FLAG: what was expected``."""

    def error(self, message: str):
        self.exit(2, f"drakeft: {message} (see {self.prog} --help)\n")


#: The arguments that name what a command writes (never inputs).
_OUTPUT_ARGUMENTS = ("out", "html")


def _input_paths(args) -> list:
    """Every argument value that names an existing file or folder, except the
    outputs: the command's inputs (config, log, robot YAML or URDF, model,
    column map...)."""
    paths = []
    for name, value in vars(args).items():
        if name in _OUTPUT_ARGUMENTS or not isinstance(value, str | Path):
            continue
        paths.append(value)
    return paths


def main(argv: list[str] | None = None) -> int:
    parser = _Parser(prog="drakeft", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    mod = sub.add_parser("model", help="print a summary of a robot model")
    mod.add_argument(
        "--robot",
        default=None,
        help="a registered name (baxter, panda, ur3, ur5, ur10, kinova, xarm7), a "
        "RobotConfig YAML or a URDF file (default: the paper's Baxter summary)",
    )
    des = sub.add_parser(
        "design-excitation",
        help="design a Fourier excitation trajectory for a robot",
        description=(
            "Searches a Fourier excitation around the robot's ready pose that "
            "minimizes cond(S_r stacked) within position, velocity and torque "
            "margins, keeping the sampled control loop stable; writes it as YAML."
        ),
    )
    des.add_argument("--robot", required=True, help="name, RobotConfig YAML or URDF")
    des.add_argument("--out", type=Path, required=True, help="YAML file to write")
    des.add_argument("--force", action="store_true", help="replace --out if it exists")
    des.add_argument(
        "--time-step", type=positive_seconds, default=5e-4, help="control h (s)"
    )
    des.add_argument("--period", type=positive_seconds, default=5.0, help="T_f (s)")
    des.add_argument(
        "--harmonics", type=int_at_least(2), default=5, help="L (at least 2)"
    )
    des.add_argument(
        "--random", type=positive_int, default=200, help="random candidates"
    )
    des.add_argument(
        "--refine", type=int_at_least(0), default=600, help="refinement steps"
    )
    des.add_argument(
        "--samples", type=positive_int, default=200, help="samples per period"
    )
    des.add_argument("--seed", type=int_at_least(0), default=0, help="search seed")
    rep = sub.add_parser("reproduce", help="run every experiment of the paper")
    rep.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    rep.add_argument(
        "--quick",
        action="store_true",
        help=f"short durations {QUICK_DURATIONS} s, for a look in under a minute",
    )
    rep.add_argument(
        "--jobs", type=positive_int, default=2, help="processes for kinematic runs"
    )
    run = sub.add_parser("run", help="run one experiment from a YAML config")
    run.add_argument("config", type=Path, help="YAML file (see drakeft.configs)")
    run.add_argument("--out", type=Path, default=None, help="output folder")
    run.add_argument(
        "--duration", type=positive_seconds, default=None, help="simulated seconds"
    )
    run.add_argument(
        "--seeds",
        type=positive_int,
        default=None,
        help="Monte Carlo: N runs with the noise seeds offset by 0..N-1 "
        "(DIR/seeds.csv, summary in metrics.json, DIR/seeds.png)",
    )
    for p in (rep, run):
        p.add_argument(
            "--force",
            action="store_true",
            help="replace --out even if drakeft did not write it (deletes it)",
        )
        p.add_argument("--meshcat", action="store_true", help="show the arm live")
        p.add_argument(
            "--html",
            type=Path,
            default=None,
            help="save a self-contained Meshcat replay (of the FT run for reproduce)",
        )
    from drakeft.campaigns import command as benchmark_command
    from drakeft.drive import command as drive_command
    from drakeft.identification import command as identify_command
    from drakeft.identification import validate as validate_command

    benchmark_command.add_parser(sub)
    drive_command.add_parser(sub)
    identify_command.add_parser(sub)
    validate_command.add_parser(sub)
    args = parser.parse_args(argv)
    if args.command in drive_command.COMMANDS:
        from drakeft.io import protect_inputs

        # The drive installs its own handlers (a final zero-torque command).
        protect_inputs(_input_paths(args))
        try:
            return drive_command.main(args)
        finally:
            protect_inputs(())
    from drakeft.configs import ConfigError
    from drakeft.io import (
        OutputError,
        Terminated,
        install_signal_handlers,
        protect_inputs,
        restore_signal_handlers,
    )

    previous = {}
    if threading.current_thread() is threading.main_thread():
        previous = install_signal_handlers()
    # No output may replace, or a replaced folder hold, a file this command
    # reads (a log, a config, a robot YAML, a model): even with --force. The
    # benchmark writes into its folder without replacing it as a whole.
    if args.command != "benchmark":
        protect_inputs(_input_paths(args))
    try:
        if args.command == "benchmark":
            return benchmark_command.main(args)
        if args.command == "identify":
            return identify_command.run(args)
        if args.command == "validate":
            return validate_command.run(args)
        if args.command == "model":
            return _print_model(args.robot)
        if args.command == "design-excitation":
            return _design_excitation(args)
        if args.command == "reproduce":
            return _reproduce(args)
        if args.out is None:
            args.out = Path("results") / args.config.stem
        return _run(args)
    except ConfigError as e:
        print(f"drakeft: bad config: {e}", file=sys.stderr)
        return 2
    except OutputError as e:
        # The file rules' messages name their flag (--html, --out) already.
        text = str(e)
        print(
            f"drakeft: {text}" if text.startswith("--") else f"drakeft: --out: {text}",
            file=sys.stderr,
        )
        return 2
    except Terminated as e:
        what = "interrupted" if e.signum == signal.SIGINT else f"terminated ({e})"
        print(f"\ndrakeft: {what}; no results were written", file=sys.stderr)
        return 128 + e.signum
    except KeyboardInterrupt:
        print("\ndrakeft: interrupted; no results were written", file=sys.stderr)
        return 130
    finally:
        protect_inputs(())
        restore_signal_handlers(previous)


if __name__ == "__main__":
    sys.exit(main())
