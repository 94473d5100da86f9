"""The ``drakeft identify`` subcommand (registered by drakeft.cli).

drakeft identify LOG --robot NAME|ROBOT.yaml --out DIR [--force]
    [--validate-fraction 0.3]
    [--method online|batch|physical|all] [--format npz|csv|bag]
    [--columns MAP.yaml] [--topic /joint_states] [--no-friction] [--no-armature]
    [--offset] [--joint-names A,B,...|MAP.yaml] [--cutoff HZ] [--robust huber]
    [--validate-log LOG2] [--payload]

With --payload: the 10 inertial parameters of a payload held by the flange,
the arm's model (R) known, from the whole log: DIR/payload.json
(drakeft.identification.payload_fit).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

__all__ = ["add_parser", "named", "read_command_log", "read_inputs", "run"]


def add_parser(sub) -> argparse.ArgumentParser:
    """Adds the ``identify`` subparser to ``sub`` (argparse subparsers)."""
    p = sub.add_parser(
        "identify",
        help="identify a robot's dynamics from a recorded log",
        description=__doc__.splitlines()[0],
    )
    p.add_argument("log", type=Path, help="log file (.npz, .csv, ROS bag)")
    p.add_argument(
        "--robot", required=True, help="robot name (baxter, panda) or robot YAML"
    )
    p.add_argument("--out", type=Path, default=None, help="output folder")
    p.add_argument(
        "--force",
        action="store_true",
        help="replace --out even if drakeft did not write it",
    )
    p.add_argument(
        "--validate-fraction",
        type=float,
        default=None,  # unset: 0.3 (None tells --payload that it was not given)
        help="held-out last fraction of the log (default 0.3)",
    )
    p.add_argument(
        "--method",
        choices=("online", "batch", "physical", "all"),
        default=None,  # unset: all (None tells --payload that it was not given)
        help="identification method (default all)",
    )
    p.add_argument(
        "--format",
        choices=("npz", "csv", "bag"),
        default=None,
        help="log format (default: from the file name)",
    )
    p.add_argument("--columns", type=Path, default=None, help="CSV column map YAML")
    p.add_argument("--topic", default=None, help="JointState topic of a bag")
    p.add_argument(
        "--validate-log",
        type=Path,
        default=None,
        metavar="LOG2",
        help="another log of the robot (e.g. the task motion) to validate on too",
    )
    p.add_argument(
        "--cutoff",
        type=float,
        default=None,
        metavar="HZ",
        help="cut-off of the parallel zero-phase filter (default: chosen by "
        "blocked cross-validation on the identification part)",
    )
    p.add_argument(
        "--robust",
        choices=("huber",),
        default=None,
        help="a Huber loss for the batch and physical fits (torque spikes)",
    )
    p.add_argument(
        "--joint-names",
        default=None,
        metavar="A,B,...|MAP.yaml",
        help="the robot joint of each log column (log order), or a YAML mapping "
        "'log name: robot name' (default: the log's names; a log without names "
        "is read in the robot's order; a common prefix/suffix is mapped)",
    )
    p.add_argument(
        "--no-friction", action="store_true", help="no viscous/Coulomb columns"
    )
    p.add_argument("--no-armature", action="store_true", help="no armature columns")
    p.add_argument(
        "--offset",
        action="store_true",
        help="a constant torque offset per joint (sensor bias, asymmetric friction)",
    )
    p.add_argument(
        "--payload",
        action="store_true",
        help="identify a payload held by the flange (the arm's model R known) "
        "from the whole log: writes payload.json (mass, com, inertia, std)",
    )
    return p


def run(args) -> int:
    """Runs ``drakeft identify``; one-line errors, exit code 2 on bad input
    (a bad --out included: drakeft.io's rules, checked before any work).
    Ctrl-C and SIGTERM are handled by drakeft.cli.main (nothing is written)."""
    from drakeft.identification import (
        ExcitationError,
        IdentificationModel,
        SolverError,
        identify,
    )
    from drakeft.io import atomic_output_dir
    from drakeft.logs import LogError, map_joint_names

    start = time.perf_counter()
    out = args.out or Path("results") / f"identify-{args.log.stem}"
    if getattr(args, "payload", False):
        return run_payload(args, out, start)
    try:
        given, (model,), log = read_inputs(
            args,
            out,
            lambda: (
                IdentificationModel(
                    args.robot,
                    friction=not args.no_friction,
                    armature=not args.no_armature,
                    offset=args.offset,
                ),
            ),
        )
        try:
            log, notes = map_joint_names(
                log, model.joint_names, given, robot=model.name
            )
        except LogError as err:
            raise LogError(named(err, args.log, log)) from None
        for i, line in enumerate(notes):  # a line, or a table's title and rows
            print(f"drakeft identify: {args.log}: {line}" if i == 0 else line,
                  file=sys.stderr)  # fmt: skip
        other = None
        if args.validate_log is not None:
            other = _validation_log(args, model, given)
        try:
            result = identify(
                log,
                args.robot,
                methods=args.method or "all",
                validate_fraction=(
                    0.3 if args.validate_fraction is None else args.validate_fraction
                ),
                model=model,
                cutoff=args.cutoff,
                robust=args.robust,
                validate_log=other,
            )
        except LogError as err:  # name the file as the user gave it
            if other is not None and str(err).startswith(f"{other.source}: "):
                raise LogError(named(err, args.validate_log, other)) from None
            raise LogError(named(err, args.log, log)) from None
        with atomic_output_dir(out, args.force, command="identify") as tmp:
            result.write(tmp)
    except (LogError, ExcitationError, SolverError, ValueError, OSError) as err:
        print(f"drakeft identify: {err}", file=sys.stderr)
        return 2
    log = result.log
    if log.removed_rows or log.issues:
        total = log.num_samples + log.removed_rows
        print(
            f"drakeft identify: {args.log}: removed {log.removed_rows} of {total} "
            f"rows" + "".join(f"; {s}" for s in log.issues),
            file=sys.stderr,
        )
    sm = result.smoothing
    if sm.get("cutoff_hz") is not None:
        print(
            f"drakeft identify: parallel filtering at {sm['cutoff_hz']:g} Hz "
            f"({sm['chosen_by']})",
            file=sys.stderr,
        )
    for name, m in result.methods.items():
        print(
            f"{name:>9}: held-out torque RMSE {m.torque_rmse_overall:.4g} N m "
            f"({result.nominal_rmse_overall / m.torque_rmse_overall:.3g}x better than "
            f"nominal), {m.wall_time_s:.2f} s",
            file=sys.stderr,
        )
    if result.other_log is not None:
        nominal = result.other_log["nominal"]["torque_rmse_overall"]
        for name, m in result.methods.items():
            rmse = m.validation_log["torque_rmse_overall"]
            print(
                f"{name:>9}: {args.validate_log}: torque RMSE {rmse:.4g} N m "
                f"(nominal {nominal:.4g})",
                file=sys.stderr,
            )
    print(
        f"drakeft identify: wrote {out}/identification.json in "
        f"{time.perf_counter() - start:.1f} s",
        file=sys.stderr,
    )
    return 0


def run_payload(args, out: Path, start: float) -> int:
    """``drakeft identify LOG --robot R --payload``: DIR/payload.json, or one
    line on stderr and exit code 2 on bad input (nothing written)."""
    from drakeft.identification.batch import ExcitationError
    from drakeft.identification.model import IdentificationModel
    from drakeft.identification.payload_fit import fit_payload
    from drakeft.identification.preparation import check_cutoff, prepare_log
    from drakeft.io import atomic_output_dir, write_json
    from drakeft.logs import LogError

    try:
        for flag in ("validate_log", "robust", "method", "validate_fraction"):
            if getattr(args, flag) is not None:
                raise ValueError(
                    f"--{flag.replace('_', '-')} does not apply to --payload"
                )
        given, (model,), log = read_inputs(
            args,
            out,
            lambda: (
                IdentificationModel(
                    args.robot,
                    friction=not args.no_friction,
                    armature=not args.no_armature,
                    offset=args.offset,
                ),
            ),
        )
        try:
            log = prepare_log(log, model, given)
            if args.cutoff is not None:
                check_cutoff(log, args.cutoff)
            fit = fit_payload(model, log, args.cutoff)
        except LogError as err:
            raise LogError(named(err, args.log, log)) from None
        except ExcitationError as err:
            raise ExcitationError(f"{args.log}: {err}") from None
        with atomic_output_dir(out, args.force, command="identify") as tmp:
            write_json(Path(tmp) / "payload.json", fit.to_json(model.name, log))
    except (LogError, ExcitationError, ValueError, OSError) as err:
        print(f"drakeft identify: {err}", file=sys.stderr)
        return 2
    c = fit.com
    print(
        f"drakeft identify: payload mass {fit.mass:.4g} +- {fit.mass_std:.2g} kg, "
        f"com [{c[0]:.4g}, {c[1]:.4g}, {c[2]:.4g}] m (flange frame), condition "
        f"{fit.condition:.3g}"
        + ("; the raw fit was projected onto the pseudo-inertia cone"
           if fit.projected else ""),
        file=sys.stderr,
    )  # fmt: skip
    print(
        f"drakeft identify: wrote {out}/payload.json in "
        f"{time.perf_counter() - start:.1f} s",
        file=sys.stderr,
    )
    return 0


def read_inputs(args, out, load) -> tuple:
    """The start of ``drakeft identify`` and ``drakeft validate``: --out checked
    before any work, --joint-names parsed, the model loaded (``load()``, a tuple
    whose first item is the IdentificationModel) and the log read in the
    robot's joint order. Returns (the given joint names or None, load()'s
    tuple, the log)."""
    from drakeft.io import check_output_dir
    from drakeft.logs import parse_joint_names

    check_output_dir(out, args.force)  # before any work
    given = None
    if args.joint_names is not None:
        given = parse_joint_names(args.joint_names)
    loaded = load()
    return given, loaded, read_command_log(args, args.log, loaded[0])


def read_command_log(args, path, model):
    """The log at ``path``, read with the command's --format, --columns and
    --topic, in ``model``'s joint order (drakeft.logs.read_log)."""
    from drakeft.logs import read_log

    return read_log(
        path,
        args.format,
        columns=args.columns,
        topic=args.topic,
        joint_names=model.joint_names,
    )


def named(err, path, log) -> str:
    """The message of a LogError about ``log``, naming the file as the user
    gave it (``path``) instead of its base name."""
    text = str(err)
    if text.startswith(f"{path}: "):
        return text
    return f"{path}: {text.removeprefix(f'{log.source}: ')}"


def _validation_log(args, model, given):
    """The --validate-log log, read and checked as identify checks its log
    (joint names mapped, stamps, ranges, --cutoff below its Nyquist frequency),
    before the work; LogError naming that file otherwise."""
    from drakeft.identification.pipeline import check_cutoff, prepare_log
    from drakeft.logs import LogError

    path = args.validate_log
    other = read_command_log(args, path, model)
    if set(model.joint_names) <= set(other.joint_names):
        given = None  # named as the robot: --joint-names is the first log's
    try:
        other = prepare_log(other, model, given)
        if args.cutoff is not None:
            check_cutoff(other, args.cutoff)
    except LogError as err:
        raise LogError(named(err, path, other)) from None
    return other
