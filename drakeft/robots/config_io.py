"""RobotConfig normalization: a name, a YAML or URDF file, a mapping or a
RobotConfig becomes a complete RobotConfig (registry defaults in, absolute urdf).

Layer: models.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import yaml  # PyYAML: drakeft.schema's reader raises its errors
from pydrake.common.yaml import yaml_load_typed

from drakeft.models import baxter_urdf_path
from drakeft.robots.config import (
    INSTALL_HINT,
    RobotConfig,
    RobotError,
    StribeckFriction,
)
from drakeft.robots.registry import ROBOTS, example_robot_data_dir, known_robots
from drakeft.schema import load_yaml, yaml_error_line

__all__ = [
    "check_coulomb_friction",
    "check_stribeck",
    "config_key",
    "one_line",
    "read_robot_yaml",
    "robot_config",
    "yaml_error_line",
]


_MODES = ("remove", "keep")


def robot_config(spec, base_dir: str | Path | None = None) -> RobotConfig:
    """A complete RobotConfig from a name, a YAML or URDF file, a mapping or a
    RobotConfig: the registered entry fills the empty fields, the URDF path is
    made absolute. A relative YAML or URDF path ``spec`` (or a mapping's
    ``urdf``) is relative to ``base_dir`` (e.g. the folder of the experiment
    YAML that names it; default: the working directory); the ``urdf`` inside a
    robot YAML file is relative to that file's folder.

    Raises:
        RobotError: unknown name (lists the known ones), unknown keys, bad types,
            missing files, or a missing example-robot-data.
    """
    if isinstance(spec, RobotConfig):
        config = dataclasses.replace(
            spec,
            lock=dict(spec.lock),
            stribeck=(
                None if spec.stribeck is None else dataclasses.replace(spec.stribeck)
            ),
        )
    elif isinstance(spec, dict):
        config = _config_from_mapping(spec, "robot")
    elif isinstance(spec, str | Path):
        s = str(spec)
        if s.endswith((".yaml", ".yml")):
            path = Path(s).expanduser()
            if not path.is_absolute() and base_dir is not None:
                path = Path(base_dir) / path
            if not path.is_file():
                raise RobotError(f"robot config file {path} does not exist")
            data = read_robot_yaml(path)
            if not isinstance(data, dict):
                raise RobotError(f"{s}: expected a mapping of RobotConfig fields")
            # Paths inside a robot YAML are relative to that file.
            here = path.parent.resolve()
            if set(data) == {"robot"}:
                data = data["robot"]
                if isinstance(data, str):
                    return robot_config(data, here)
                if not isinstance(data, dict):
                    raise RobotError(
                        f"{s}: robot: expected a name, a file or a mapping of "
                        f"RobotConfig fields, got {data!r}"
                    )
            config = _config_from_mapping(data, s)
            base_dir = here
        elif s.endswith(".urdf"):
            config = RobotConfig(urdf=s)
        else:
            config = RobotConfig(name=s)
    else:
        raise RobotError(
            "a robot is a name, a .yaml or .urdf path, a mapping or a RobotConfig; "
            f"got {type(spec).__name__}"
        )
    return _complete(config, base_dir)


def read_robot_yaml(path: str | Path):
    """The raw content of a robot YAML file, read by drakeft's one YAML reader
    (drakeft.schema.load_yaml: YAML 1.2 floats such as ``1e-3``, a key given
    twice refused), as every other drakeft file is.

    Raises:
        RobotError: unreadable, not text, or not valid YAML (names the file and
            the line).
    """
    try:
        with open(path, encoding="utf-8") as f:
            return load_yaml(f)
    except yaml.YAMLError as err:
        raise RobotError(f"{path}: not valid YAML at {yaml_error_line(err)}") from None
    except UnicodeDecodeError as err:
        raise RobotError(f"{path}: not a text file ({err.reason})") from None
    except OSError as err:
        raise RobotError(f"{path}: cannot read it ({err.strerror})") from None


def _config_from_mapping(data: dict, where: str) -> RobotConfig:
    fields = [f.name for f in dataclasses.fields(RobotConfig)]
    unknown = sorted(set(map(str, data)) - set(fields))
    if unknown:
        raise RobotError(
            f"{where}: unknown key {unknown[0]!r} (known keys: {', '.join(fields)})"
        )
    data = dict(data)
    ready = data.pop("ready", [])
    try:
        coulomb = check_coulomb_friction(data.pop("coulomb_friction", []))
        stribeck = check_stribeck(data.pop("stribeck", None), coulomb)
    except RobotError as err:
        raise RobotError(f"{where}: {err}") from None
    lock = data.get("lock", {})
    if not isinstance(lock, dict) or not all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in lock.values()
    ):
        raise RobotError(
            f"{where}: lock must map joint names to numbers (rad or m), got {lock!r}"
        )
    try:
        config = yaml_load_typed(schema=RobotConfig, data=_dump(data))
    except Exception as err:
        raise RobotError(f"{where}: {one_line(err)}") from None
    config.coulomb_friction = coulomb
    config.stribeck = stribeck
    if isinstance(ready, dict):
        try:
            config.ready = {str(k): float(v) for k, v in ready.items()}
        except (TypeError, ValueError):
            raise RobotError(
                f"{where}: ready must map joint names to numbers, got {ready!r}"
            ) from None
    elif isinstance(ready, list | tuple):
        try:
            config.ready = [float(v) for v in ready]
        except (TypeError, ValueError):
            raise RobotError(
                f"{where}: ready must be a list of numbers, got {ready!r}"
            ) from None
    else:
        raise RobotError(
            f"{where}: ready must be a list or a mapping of joint name to value, "
            f"got {ready!r}"
        )
    return config


def _dump(data: dict) -> str:
    from pydrake.common.yaml import yaml_dump

    return yaml_dump(data) if data else "{}"


def one_line(err: Exception) -> str:
    return " ".join(str(err).split())


def _complete(config: RobotConfig, base_dir) -> RobotConfig:
    for field in ("joint_damping", "rotor_inertia"):
        if getattr(config, field) not in _MODES:
            raise RobotError(
                f"robot {field} must be one of {_MODES}, got {getattr(config, field)!r}"
            )
    if not isinstance(config.lock, dict):
        raise RobotError(f"robot lock must be a mapping, got {config.lock!r}")
    config = dataclasses.replace(
        config, coulomb_friction=check_coulomb_friction(config.coulomb_friction)
    )
    config.stribeck = check_stribeck(config.stribeck, config.coulomb_friction)
    if config.urdf:
        path = Path(config.urdf).expanduser()
        if not path.is_absolute():
            path = Path(base_dir or Path.cwd()) / path
        path = path.resolve()
        if not path.is_file():
            raise RobotError(f"URDF file {path} does not exist")
        return dataclasses.replace(
            config, urdf=str(path), name=config.name or path.stem
        )
    if not config.name:
        raise RobotError(f"give a robot name ({known_robots()}) or a urdf file")
    entry = ROBOTS.get(config.name)
    if entry is None:
        raise RobotError(
            f"unknown robot {config.name!r}; known robots: {known_robots()}"
        )
    if entry.urdf:
        path = example_robot_data_dir() / entry.urdf
        if not path.is_file():
            raise RobotError(
                f"robot {config.name!r}: {path} is missing; reinstall "
                f"example-robot-data with `{INSTALL_HINT}`"
            )
    else:
        path = baxter_urdf_path()
    lock = dict(entry.lock)
    lock.update(config.lock)
    return dataclasses.replace(
        config,
        urdf=str(path),
        base=config.base or entry.base,
        end_effector=config.end_effector or entry.end_effector,
        lock=lock,
        ready=config.ready if len(config.ready) else list(entry.ready),
    )


def check_coulomb_friction(values, num_joints: int | None = None) -> list[float]:
    """``values`` (RobotConfig.coulomb_friction) as a list of floats, each finite
    and >= 0, and ``num_joints`` of them when given.

    Raises:
        RobotError: one line naming the bad value (or the count).
    """
    if isinstance(values, str | bytes) or not isinstance(values, list | tuple):
        raise RobotError(
            f"robot coulomb_friction must be a list of numbers (N m), got {values!r}"
        )
    out = []
    for k, x in enumerate(values):
        if isinstance(x, bool) or not isinstance(x, int | float):
            raise RobotError(
                f"robot coulomb_friction[{k}] must be a number (N m), got {x!r}"
            )
        if not math.isfinite(x) or x < 0:
            raise RobotError(
                f"robot coulomb_friction[{k}] must be finite and >= 0 (N m), got {x!r}"
            )
        out.append(float(x))
    if num_joints is not None and out and len(out) != num_joints:
        raise RobotError(
            f"robot coulomb_friction has {len(out)} values, the robot has "
            f"{num_joints} moving joints"
        )
    return out


def check_stribeck(
    stribeck, coulomb=(), num_joints: int | None = None
) -> StribeckFriction | None:
    """``stribeck`` (RobotConfig.stribeck: None, a StribeckFriction or its
    mapping) as a checked StribeckFriction (floats): velocity and
    coulomb_velocity finite and > 0, finite excess_coulomb values
    (``num_joints`` of them when given), and coulomb + excess_coulomb >= 0 per
    joint (``coulomb``: the
    robot's coulomb_friction, [] = 0): the friction at v -> 0 opposes the
    motion. None stays None.

    Raises:
        RobotError: one line naming the bad value (or the count).
    """
    if stribeck is None:
        return None
    if isinstance(stribeck, dict):
        fields = [f.name for f in dataclasses.fields(StribeckFriction)]
        unknown = sorted(set(map(str, stribeck)) - set(fields))
        if unknown:
            raise RobotError(
                f"robot stribeck: unknown key {unknown[0]!r} (known keys: "
                f"{', '.join(fields)})"
            )
        stribeck = StribeckFriction(**stribeck)
    if not isinstance(stribeck, StribeckFriction):
        raise RobotError(
            "robot stribeck must be a mapping of excess_coulomb (N m), velocity "
            f"and coulomb_velocity (rad/s), got {stribeck!r}"
        )
    speeds = {}
    for name in ("velocity", "coulomb_velocity"):
        x = getattr(stribeck, name)
        if isinstance(x, bool) or not isinstance(x, int | float):
            raise RobotError(
                f"robot stribeck.{name} must be a number (rad/s), got {x!r}"
            )
        if not (math.isfinite(x) and x > 0):
            raise RobotError(
                f"robot stribeck.{name} must be finite and > 0 (rad/s), got {x!r}"
            )
        speeds[name] = float(x)
    fs = stribeck.excess_coulomb
    if isinstance(fs, str | bytes) or not isinstance(fs, list | tuple):
        raise RobotError(
            f"robot stribeck.excess_coulomb must be a list of numbers (N m), got {fs!r}"
        )
    fc = list(coulomb)
    if not fs:
        raise RobotError(
            "robot stribeck.excess_coulomb is empty (one value per moving joint, N m)"
        )
    if num_joints is not None and len(fs) != num_joints:
        raise RobotError(
            f"robot stribeck.excess_coulomb has {len(fs)} values, the robot has "
            f"{num_joints} moving joints"
        )
    out = []
    for k, x in enumerate(fs):
        if isinstance(x, bool) or not isinstance(x, int | float):
            raise RobotError(
                f"robot stribeck.excess_coulomb[{k}] must be a number (N m), got {x!r}"
            )
        floor = -fc[k] if k < len(fc) else 0.0
        if not math.isfinite(x) or x < floor:
            raise RobotError(
                f"robot stribeck.excess_coulomb[{k}] must be finite and >= "
                f"-coulomb_friction[{k}] = {floor!r} (N m), got {x!r}"
            )
        out.append(float(x))
    return StribeckFriction(out, **speeds)


def config_key(config: RobotConfig) -> tuple:
    ready = config.ready
    ready = tuple(sorted(ready.items())) if isinstance(ready, dict) else tuple(ready)
    return (
        config.name,
        config.urdf,
        config.base,
        config.end_effector,
        tuple(sorted(config.lock.items())),
        ready,
        config.joint_damping,
        config.rotor_inertia,
        tuple(config.coulomb_friction),
        None
        if config.stribeck is None
        else (
            tuple(config.stribeck.excess_coulomb),
            config.stribeck.velocity,
            config.stribeck.coulomb_velocity,
        ),
    )
