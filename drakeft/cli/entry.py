"""The ``drakeft`` command: reproduce the paper, run one experiment, describe the model.

``main`` parses the command line (one-line argparse errors), installs the signal
handlers, protects the command's inputs and dispatches to the command's module
(see drakeft.cli for the commands and the exit status).
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path

from drakeft.arguments import int_at_least, positive_int, positive_seconds
from drakeft.cli.excitation import design_excitation
from drakeft.cli.experiments import QUICK_DURATIONS, reproduce, run_config
from drakeft.cli.model import print_model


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
            return print_model(args.robot)
        if args.command == "design-excitation":
            return design_excitation(args)
        if args.command == "reproduce":
            return reproduce(args)
        if args.out is None:
            args.out = Path("results") / args.config.stem
        return run_config(args)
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
