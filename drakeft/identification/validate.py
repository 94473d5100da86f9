"""The ``drakeft validate`` subcommand (registered by drakeft.cli): score a model
on any log of the robot, next to the nominal URDF.

drakeft validate MODEL LOG --robot NAME|ROBOT.yaml --out DIR [--force]
    [--cutoff HZ] [--joint-names A,B,...|MAP.yaml] [--format npz|csv|bag]
    [--columns MAP.yaml] [--topic /joint_states]

MODEL is one of (by its suffix):

- ``identification.json`` of ``drakeft identify`` (``.json``): each of its
  methods is scored with its base (batch, online) or standard (physical)
  parameters, through the model it was identified with (friction, armature,
  offset columns) and its smoothing (the cut-off it chose);
- an ``identified.urdf`` (``.urdf``): its inertias, joint damping (viscous
  friction) and drake:rotor_inertia (armature);
- a robot YAML (``.yaml``, e.g. ``identified_robot.yaml``): the same, plus its
  ``coulomb_friction`` (the RobotConfig field; older files: a comment line)
  and its ``stribeck`` term, if it has one (added to the prediction, as
  identification.json's is).

The log is read and checked as ``drakeft identify`` reads its log (joint names
mapped, stamps, ranges) and smoothed the same way; without a smoothing of the
model's own (a URDF or YAML) the cut-off is ``--cutoff`` or the one blocked
cross-validation chooses on the log. DIR/validation.json holds
``torque_rmse_overall`` (the model's: identification.json's physical method if
it has one, else its first), ``torque_rmse`` per joint, ``filtered`` (against
the filtered torque), ``nominal`` (the robot's URDF) and ``methods`` (every
method of an identification.json).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

__all__ = ["add_parser", "run"]

#: MODEL kinds by suffix.
KINDS = {".json": "identification.json", ".urdf": "URDF", ".yaml": "robot YAML",
         ".yml": "robot YAML"}  # fmt: skip


def add_parser(sub):
    """Adds the ``validate`` subparser to ``sub`` (argparse subparsers)."""
    p = sub.add_parser(
        "validate",
        help="score an identified model on a log, next to the nominal URDF",
        description=__doc__.splitlines()[0],
    )
    p.add_argument(
        "model",
        type=Path,
        help="identification.json, identified.urdf or identified robot YAML",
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
    p.add_argument("--cutoff", type=float, default=None, metavar="HZ",
                   help="cut-off of the parallel zero-phase filter")  # fmt: skip
    p.add_argument("--joint-names", default=None, metavar="A,B,...|MAP.yaml",
                   help="as for drakeft identify")  # fmt: skip
    p.add_argument("--format", choices=("npz", "csv", "bag"), default=None)
    p.add_argument("--columns", type=Path, default=None, help="CSV column map YAML")
    p.add_argument("--topic", default=None, help="JointState topic of a bag")
    return p


class ModelError(ValueError):
    """A MODEL file that cannot be used; the message names it."""


def _read_json(path: Path) -> dict:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise ModelError(f"{path}: cannot read ({err.strerror or err})") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ModelError(f"{path}: not a JSON file ({err})") from None
    keys = ("robot", "joint_names", "model", "methods")
    if not isinstance(data, dict) or any(k not in data for k in keys):
        raise ModelError(
            f"{path}: not an identification.json of drakeft identify (needs the "
            f"keys {list(keys)})"
        )
    return data


def _load(args):
    """(model, predictors, smoothing or None, kind) of args.model, checked
    against --robot; ModelError naming the file otherwise."""
    from drakeft.identification.model import IdentificationModel, load_like
    from drakeft.identification.outputs import read_coulomb_friction
    from drakeft.robots import load_robot

    path = args.model
    kind = KINDS.get(path.suffix.lower())
    if kind is None:
        raise ModelError(
            f"{path}: unknown model kind '{path.suffix}' (give an "
            "identification.json, an identified.urdf or an identified robot YAML)"
        )
    if not path.is_file():
        raise ModelError(f"{path}: no such file")
    if kind == "identification.json":
        data = _read_json(path)
        opts = data["model"]
        model = IdentificationModel(
            args.robot,
            friction=bool(opts.get("friction", True)),
            armature=bool(opts.get("armature", True)),
            offset=bool(opts.get("offset", False)),
            coulomb_velocity=float(opts.get("coulomb_velocity_rad_s", 0.01)),
        )
        if data["robot"] != model.name or list(data["joint_names"]) != list(
            model.joint_names
        ):
            raise ModelError(
                f"{path}: identified for {data['robot']} (joints "
                f"{data['joint_names']}), not for {model.name} "
                f"{list(model.joint_names)}"
            )
        predictors = {}
        for name, m in data["methods"].items():
            if "standard_parameters" in m:
                predictors[name] = (m["standard_parameters"]["values"], True)
            else:
                if m["base_parameters"]["names"] != list(model.base.names):
                    raise ModelError(
                        f"{path}: method {name}'s base parameters are not those of "
                        f"{model.name}'s model"
                    )
                predictors[name] = (m["base_parameters"]["values"], False)
        if not predictors:
            raise ModelError(f"{path}: no methods to validate")
        return model, predictors, data.get("smoothing"), kind
    model = IdentificationModel(args.robot)
    stribeck = None
    try:
        if kind == "URDF":
            other = load_like(
                model.robot, path, joint_damping="keep", rotor_inertia="keep"
            )
            coulomb = None
        else:
            other = load_robot(path)
            coulomb = read_coulomb_friction(path)
            stribeck = other.config.stribeck
    except ValueError as err:  # drakeft.robots.RobotError
        raise ModelError(f"{path}: {str(err).splitlines()[0]}") from None
    if stribeck is not None and stribeck.coulomb_velocity != model.coulomb_velocity:
        # the term's tanh is the smoothing it was identified with: the model's
        model = IdentificationModel(
            args.robot, coulomb_velocity=stribeck.coulomb_velocity
        )
    if tuple(other.regressor.joint_names) != tuple(model.joint_names):
        raise ModelError(
            f"{path}: its joints {list(other.regressor.joint_names)} are not "
            f"{model.name}'s {list(model.joint_names)}"
        )
    n = model.num_joints
    coulomb = np.zeros(n) if coulomb is None else np.asarray(coulomb, dtype=float)
    if coulomb.shape != (n,):
        raise ModelError(f"{path}: coulomb_friction needs {n} values")
    values = {
        "viscous": np.asarray(other.joint_damping, dtype=float),
        "coulomb": coulomb,
        "offset": np.zeros(n),
        "armature": np.asarray(other.reflected_inertia, dtype=float),
    }
    phi = other.regressor.parameters(other.plant.CreateDefaultContext())
    theta = np.concatenate([phi] + [values[t] for t in model.dynamic.joint_model.terms])
    smoothing = None
    if stribeck is not None:  # scored with the term (the smoothing is chosen later)
        smoothing = {
            "stribeck": {
                "velocity_rad_s": stribeck.velocity,
                "excess_coulomb_nm": list(stribeck.excess_coulomb),
            }
        }
    return model, {"model": (theta, True)}, smoothing, kind


def run(args) -> int:
    """Runs ``drakeft validate``; one-line errors, exit code 2 on bad input."""
    from drakeft.identification.command import named, read_inputs
    from drakeft.identification.pipeline import (
        check_cutoff,
        choose_smoothing,
        prepare_log,
        score_log,
    )
    from drakeft.io import atomic_output_dir, write_json
    from drakeft.logs import LogError

    start = time.perf_counter()
    out = args.out or Path("results") / f"validate-{args.log.stem}"
    try:
        given, loaded, log = read_inputs(args, out, lambda: _load(args))
        model, predictors, smoothing, kind = loaded
        try:
            log = prepare_log(log, model, given)
            if args.cutoff is not None:
                check_cutoff(log, args.cutoff)
            if smoothing is not None and "method" in smoothing and args.cutoff is None:
                if smoothing.get("cutoff_hz") is not None:
                    check_cutoff(log, smoothing["cutoff_hz"])
            else:  # a robot YAML's Stribeck term is kept
                term = (smoothing or {}).get("stribeck")
                smoothing = choose_smoothing(model, log, args.cutoff, None)
                if term is not None:
                    smoothing["stribeck"] = term
        except LogError as err:
            raise LogError(named(err, args.log, log)) from None
        scores = score_log(model, log, smoothing, predictors)
        main = "physical" if "physical" in predictors else next(iter(predictors))
        data = {
            "model": str(args.model),
            "kind": kind,
            "robot": model.name,
            "joint_names": list(model.joint_names),
            "method": main,
            "torque_rmse": scores["methods"][main]["torque_rmse"],
            "torque_rmse_overall": scores["methods"][main]["torque_rmse_overall"],
            "filtered": scores["methods"][main]["filtered"],
            "nominal": scores["nominal"],
            "methods": scores["methods"],
            "log": {k: scores[k] for k in
                    ("source", "samples", "duration_s", "removed_rows", "issues")},
            "smoothing": smoothing,
            "wall_time_s": time.perf_counter() - start,
        }  # fmt: skip
        with atomic_output_dir(out, args.force, command="validate") as tmp:
            write_json(Path(tmp) / "validation.json", data)
    except (ModelError, LogError, ValueError, OSError) as err:
        print(f"drakeft validate: {err}", file=sys.stderr)
        return 2
    print(
        f"drakeft validate: {args.model} ({main}) on {args.log}: torque RMSE "
        f"{data['torque_rmse_overall']:.4g} N m (nominal URDF "
        f"{data['nominal']['torque_rmse_overall']:.4g}); wrote {out}/validation.json",
        file=sys.stderr,
    )
    return 0
