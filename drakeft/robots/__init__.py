"""Robots as data: a RobotConfig (YAML) becomes a cached RobotModel.

A :class:`RobotConfig` names a registered arm (:data:`ROBOTS`) or a URDF file,
the link welded to the world, the end-effector frame, the joints to lock (weld at
a given value, e.g. gripper fingers) and the ready pose. :func:`load_robot`
turns it into a :class:`RobotModel`, cached per config: the plant factory
(``add_to``, ``make_plant``), a finalized continuous numerics ``plant``, its
:class:`~drakeft.dynamics.InertialRegressor`, :class:`~drakeft.dynamics.BaseParameters`,
the true standard and base parameters, and the limits, all in the chain's joint
order (base to tip; the actuators are in the same order).

What loading does to a URDF, so that the plant is exactly what the regressor
models (tau = S(q, v, vdot) Phi = M vdot + C v + g, nothing else):

- every link's ``<inertial>`` must be one of a real body: a negative mass, a zero
  mass with a non-zero inertia, or a rotational inertia that is not positive
  semidefinite or breaks the triangle inequality, is a :class:`RobotError`
  naming the link (Drake would warn and use 1 kg, or keep it);
- locked joints become fixed joints at the locked value (their ``<limit>``,
  ``<dynamics>``, ``<mimic>`` and transmissions go);
- meshes are resolved: ``package://PKG/...`` against the packages drakeft knows
  (example-robot-data) and a folder named PKG (or holding a package.xml naming
  PKG) beside the file or beside one of its parent folders; relative paths
  against the file's folder. A mesh that cannot be found is dropped with its
  visual or collision element, with one warning line per model (dynamics needs
  only the inertials); so is a collision mesh in a format Drake cannot turn into
  collision geometry (.stl, .dae: listed in ``notes``, no warning);
- a URDF without ``<transmission>`` (or whose actuators do not cover the chain
  one to one, in chain order) gets one actuator per kept joint, with the URDF's
  effort limit;
- URDF joint damping (a force element that CalcInverseDynamics leaves out) and
  rotor inertia (``drake:rotor_inertia`` / ``drake:gear_ratio``, which
  CalcInverseDynamics includes) are removed from the plant unless the config
  keeps them; either way the URDF values are kept on the model
  (``joint_damping``, ``reflected_inertia``) and listed in ``notes``. Joint
  friction and ``mechanicalReduction`` are ignored by MultibodyPlant; that is
  listed in ``notes`` too. Drake's own parser warnings are kept in
  ``parser_warnings`` instead of being printed.

Layer: models. Imports numerics (dynamics) only.

YAML: ``pydrake.common.yaml.yaml_load_typed`` loads a RobotConfig whose
``ready`` is a list; it cannot load a union of a list and a mapping (nor a
``str | RobotConfig`` field without a tag), so :func:`load_robot` also takes the
raw mapping (e.g. the ``robot:`` entry of an experiment YAML), with ``ready`` a
list or a mapping of joint name to value.
"""

import dataclasses
import importlib.metadata
import logging
import math
import xml.etree.ElementTree as ET
from functools import cached_property
from pathlib import Path

import numpy as np
import yaml  # PyYAML, which pydrake's yaml_load uses
from pydrake.common.yaml import yaml_load, yaml_load_typed
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

from drakeft.dynamics import BaseParameters, InertialRegressor
from drakeft.models import END_EFFECTOR as BAXTER_END_EFFECTOR
from drakeft.models import baxter_urdf_path
from drakeft.resources import excitations_dir

__all__ = [
    "ROBOTS",
    "RobotConfig",
    "RobotError",
    "RobotModel",
    "example_robot_data_dir",
    "load_robot",
    "robot_config",
]

_log = logging.getLogger(__name__)

#: The pip command that installs the optional robot descriptions.
INSTALL_HINT = 'pip install -e ".[robots]"'
_ERD_DIST = "example-robot-data"
_ERD_PACKAGE = "example-robot-data"  # the package:// name its URDFs use


class RobotError(ValueError):
    """A bad robot description or config; ``str(error)`` is one line."""


@dataclasses.dataclass
class RobotConfig:
    """Which arm, and how to mount it. Every field has a default.

    Attributes:
        name: a registered name (see :data:`ROBOTS`: "baxter", "panda", "ur3",
            "ur5", "ur10", "kinova", "xarm7"), whose entry fills the fields left
            empty here; or, with ``urdf`` set, a free label (default: the URDF
            file's stem).
        urdf: a URDF file path, absolute or relative to the YAML file that holds
            this config ("" = the registered name's file).
        base: the link welded to the world ("" = the URDF's root link; if the
            URDF itself welds a link to a link named "world", that link).
        end_effector: the end-effector frame ("" = the child link of the last
            moving joint).
        lock: joint name -> value (rad or m) at which that joint is welded
            (gripper fingers, joints you do not want to move).
        ready: the ready pose (rad or m): a list of one value per moving joint
            (base to tip), or (through :func:`load_robot` / :func:`robot_config`)
            a mapping of joint name to value for some joints; [] = the
            registered pose, else the default rule (RobotModel.q_ready).
        joint_damping: "remove" (default) zeroes the URDF joint damping in the
            plant, so that the plant is what the regressor models; "keep" keeps
            it (the plant then has a dissipation the regressor does not see).
        rotor_inertia: "remove" (default) or "keep" the actuators' reflected
            rotor inertia (drake:rotor_inertia * drake:gear_ratio^2), which
            CalcInverseDynamics adds to M's diagonal and the regressor does not.
    """

    name: str = ""
    urdf: str = ""
    base: str = ""
    end_effector: str = ""
    lock: dict[str, float] = dataclasses.field(default_factory=dict)
    ready: list[float] | dict[str, float] = dataclasses.field(default_factory=list)
    joint_damping: str = "remove"
    rotor_inertia: str = "remove"


# ------------------------------------------------------------------------------
# Registry
# ------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class _Entry:
    description: str
    urdf: str  # relative to example-robot-data's share folder, or "" for Baxter
    base: str = ""
    end_effector: str = ""
    lock: tuple = ()
    ready: tuple = ()


_PI = math.pi
#: Registered robots: name -> (description, URDF, base, end effector, locks, ready
#: pose). The ready poses are the makers' "ready"/"home" poses where those are
#: well inside the ranges and away from aligned axes, else the default rule.
ROBOTS: dict[str, _Entry] = {
    "baxter": _Entry(
        "Baxter left arm (the paper's arm; models/baxter_left_arm.urdf)",
        "",
        end_effector=BAXTER_END_EFFECTOR,
        ready=(0.0,) * 7,  # the paper's q(0) = 0
    ),
    "panda": _Entry(
        "Franka Emika Panda, fingers locked at 0 (example-robot-data)",
        "robots/panda_description/urdf/panda.urdf",
        base="panda_link0",
        end_effector="panda_hand_tcp",
        lock=(("panda_finger_joint1", 0.0), ("panda_finger_joint2", 0.0)),
        # Franka's ready pose; q = 0 is outside joint 4's range and q2 = 0 lines
        # up joints 1 and 3.
        ready=(0.0, -_PI / 4, 0.0, -3 * _PI / 4, 0.0, _PI / 2, _PI / 4),
    ),
    "ur3": _Entry(
        "Universal Robots UR3 (example-robot-data)",
        "robots/ur_description/urdf/ur3_robot.urdf",
        base="base_link",
        end_effector="tool0",
        # q = 0 stretches the arm (elbow singular); this is UR's upright pose
        # with the forearm horizontal and the wrist axes apart.
        ready=(0.0, -_PI / 2, _PI / 2, -_PI / 2, -_PI / 2, 0.0),
    ),
    "ur5": _Entry(
        "Universal Robots UR5 (example-robot-data)",
        "robots/ur_description/urdf/ur5_robot.urdf",
        base="base_link",
        end_effector="tool0",
        ready=(0.0, -_PI / 2, _PI / 2, -_PI / 2, -_PI / 2, 0.0),
    ),
    "ur10": _Entry(
        "Universal Robots UR10 (example-robot-data)",
        "robots/ur_description/urdf/ur10_robot.urdf",
        base="base_link",
        end_effector="tool0",
        ready=(0.0, -_PI / 2, _PI / 2, -_PI / 2, -_PI / 2, 0.0),
    ),
    "kinova": _Entry(
        "Kinova Jaco 2 j2s6s200, 6 DOF spherical wrist (example-robot-data)",
        "robots/kinova_description/robots/kinova.urdf",
        end_effector="j2s6s200_end_effector",
    ),
    "xarm7": _Entry(
        "UFactory xArm7 (example-robot-data)",
        "robots/xarm_description/urdf/xarm7.urdf",
        base="link_base",
        end_effector="link_eef",
    ),
}


def example_robot_data_dir() -> Path:
    """The share folder of the example-robot-data wheel (holds robots/).

    Raises:
        RobotError: the package is not installed (says how to install it).
    """
    try:
        dist = importlib.metadata.distribution(_ERD_DIST)
    except importlib.metadata.PackageNotFoundError:
        raise RobotError(
            f"the {_ERD_DIST} package is not installed; install it with "
            f"`{INSTALL_HINT}`"
        ) from None
    for f in dist.files or ():
        parts = Path(f).parts
        if parts[-1] == "package.xml" and len(parts) >= 2 and parts[-2] == _ERD_DIST:
            return Path(dist.locate_file(f)).parent
    raise RobotError(
        f"the {_ERD_DIST} package has no share/{_ERD_DIST}/package.xml; reinstall "
        f"it with `{INSTALL_HINT}`"
    )


def _known() -> str:
    return ", ".join(ROBOTS)


# ------------------------------------------------------------------------------
# Config normalization
# ------------------------------------------------------------------------------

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
        config = dataclasses.replace(spec, lock=dict(spec.lock))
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


def yaml_error_line(err: Exception) -> str:
    """One line for a PyYAML error: where (line, column) and what."""
    mark = getattr(err, "problem_mark", None)
    problem = getattr(err, "problem", None) or _one_line(err)
    context = getattr(err, "context", None)
    where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
    return f"{where}{problem}" + (f" ({context})" if context else "")


def read_robot_yaml(path: str | Path):
    """The raw content of a robot YAML file (pydrake's yaml_load).

    Raises:
        RobotError: unreadable, not text, or not valid YAML (names the file and
            the line).
    """
    try:
        return yaml_load(filename=str(path))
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
        raise RobotError(f"{where}: {_one_line(err)}") from None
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


def _one_line(err: Exception) -> str:
    return " ".join(str(err).split())


def _complete(config: RobotConfig, base_dir) -> RobotConfig:
    for field in ("joint_damping", "rotor_inertia"):
        if getattr(config, field) not in _MODES:
            raise RobotError(
                f"robot {field} must be one of {_MODES}, got {getattr(config, field)!r}"
            )
    if not isinstance(config.lock, dict):
        raise RobotError(f"robot lock must be a mapping, got {config.lock!r}")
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
        raise RobotError(f"give a robot name ({_known()}) or a urdf file")
    entry = ROBOTS.get(config.name)
    if entry is None:
        raise RobotError(f"unknown robot {config.name!r}; known robots: {_known()}")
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


def _key(config: RobotConfig) -> tuple:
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
    )


_CACHE: dict[tuple, "RobotModel"] = {}


def load_robot(spec, base_dir: str | Path | None = None) -> "RobotModel":
    """The RobotModel of ``spec`` (see :func:`robot_config`), cached per config.

    Examples: ``load_robot("panda")``, ``load_robot("my_arm.yaml")``,
    ``load_robot({"urdf": "arm.urdf", "lock": {"finger": 0.0}})``.
    """
    config = robot_config(spec, base_dir)
    # an edited URDF is a new model
    key = (*_key(config), Path(config.urdf).stat().st_mtime_ns)
    model = _CACHE.get(key)
    if model is None:
        model = RobotModel(config)
        _CACHE[key] = model
    return model


# ------------------------------------------------------------------------------
# URDF preparation (pure XML, before Drake sees the file)
# ------------------------------------------------------------------------------

_MOVING = ("revolute", "continuous", "prismatic")
#: axis_distances: length scale (m) and the distance below which two joint axes
#: count as aligned: about 11 degrees (or 0.2 m of offset), since the coupling of
#: Panda's and xArm7's joints 1 and 3 stays high up to q2 ~ 0.2 rad.
AXIS_LENGTH_SCALE = 1.0
ALIGNMENT_TOLERANCE = 0.2
#: Mesh formats Drake can use as collision geometry (it takes their convex hull).
_HULLS = (".obj", ".vtk", ".gltf", ".glb")


@dataclasses.dataclass
class _Prepared:
    xml: str | None  # rewritten URDF, or None: parse the file as it is
    chain: tuple[str, ...]  # moving joints, base to tip
    root: str  # root link of the URDF tree
    base: str  # link welded to the world
    weld_base: bool  # drakeft welds `base` to the world (else the URDF does)
    tip: str  # child link of the last moving joint
    efforts: dict  # joint -> URDF effort limit (inf if absent)
    friction: dict  # joint -> URDF friction, non-zero only
    reductions: dict  # joint -> mechanicalReduction != 1
    dropped: list  # mesh filenames dropped: not found
    collision_dropped: list  # collision meshes Drake cannot make convex
    links: frozenset


def _floats(text: str | None, n: int, default: float = 0.0) -> np.ndarray:
    if not text:
        return np.full(n, default)
    v = np.array([float(s) for s in text.split()])
    if v.shape != (n,):
        raise RobotError(f"expected {n} numbers, got {text!r}")
    return v


#: Relative tolerance of the inertia checks (of the largest principal moment):
#: URDFs print 6 or more significant digits.
INERTIA_TOLERANCE = 1e-6
_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


def _check_inertial(link, urdf: Path) -> None:
    """Refuses a link whose <inertial> no real body has: a negative or
    non-finite mass, a zero mass with a non-zero inertia, or a rotational
    inertia that is not positive semidefinite or whose principal moments break
    the triangle inequality (each at most the sum of the other two). Drake
    would only warn and use 1 kg (or keep the bad inertia)."""
    inertial = link.find("inertial")
    if inertial is None:
        return
    where = f"{urdf.name}: link {link.get('name')!r}"
    mass = inertial.find("mass")
    try:
        m = float(mass.get("value", "0")) if mass is not None else 0.0
    except ValueError:
        raise RobotError(
            f"{where}: the mass {mass.get('value')!r} is not a number"
        ) from None
    element = inertial.find("inertia")
    values = {}
    for key in _INERTIA_KEYS:
        text = element.get(key, "0") if element is not None else "0"
        try:
            values[key] = float(text)
        except ValueError:
            raise RobotError(
                f"{where}: inertia {key}={text!r} is not a number"
            ) from None
    if not math.isfinite(m):
        raise RobotError(f"{where}: the mass is {m} kg (must be finite)")
    if m < 0:
        raise RobotError(f"{where}: negative mass {m:g} kg")
    inertia = np.array(
        [
            [values["ixx"], values["ixy"], values["ixz"]],
            [values["ixy"], values["iyy"], values["iyz"]],
            [values["ixz"], values["iyz"], values["izz"]],
        ]
    )
    if not np.all(np.isfinite(inertia)):
        raise RobotError(f"{where}: the inertia is not finite")
    if m == 0:
        if np.any(inertia != 0):
            raise RobotError(
                f"{where}: zero mass with a non-zero inertia (a massless link "
                "must have a zero inertia)"
            )
        return
    moments = np.linalg.eigvalsh(inertia)
    tol = INERTIA_TOLERANCE * max(float(np.abs(moments).max()), 1e-300)
    text = ", ".join(f"{x:.6g}" for x in moments)
    if moments[0] < -tol:
        raise RobotError(
            f"{where}: the inertia is not positive semidefinite (principal "
            f"moments {text} kg m^2)"
        )
    if moments[0] + moments[1] < moments[2] - tol:
        raise RobotError(
            f"{where}: the principal moments of inertia {text} kg m^2 break the "
            f"triangle inequality ({moments[0]:.6g} + {moments[1]:.6g} < "
            f"{moments[2]:.6g}); no real body has them"
        )


def _origin(joint) -> RigidTransform:
    o = joint.find("origin")
    if o is None:
        return RigidTransform()
    return RigidTransform(
        RollPitchYaw(_floats(o.get("rpy"), 3)), _floats(o.get("xyz"), 3)
    )


def _resolve_package(pkg: str, urdf: Path, packages: dict) -> Path | None:
    if pkg in packages:
        return packages[pkg]
    for folder in urdf.parents:
        for cand in (folder if folder.name == pkg else None, folder / pkg):
            if cand is not None and cand.is_dir():
                return cand
        xml = folder / "package.xml"
        if xml.is_file():
            try:
                name = ET.parse(xml).getroot().findtext("name")
            except ET.ParseError:
                name = None
            if name == pkg:
                return folder
    return None


def _resolve_mesh(filename: str, urdf: Path, packages: dict) -> Path | None:
    if filename.startswith("package://"):
        pkg, _, rest = filename[len("package://") :].partition("/")
        root = _resolve_package(pkg, urdf, packages)
        path = None if root is None else root / rest
    elif filename.startswith("file://"):
        path = Path(filename[len("file://") :])
    elif "://" in filename:
        return None
    else:
        path = Path(filename)
        if not path.is_absolute():
            path = urdf.parent / path
    return path if path is not None and path.is_file() else None


def _prepare(config: RobotConfig) -> _Prepared:
    """The URDF as drakeft gives it to Drake (see the module docstring).

    Raises:
        RobotError: one line naming the file (a bad value of any element).
    """
    try:
        return _prepare_xml(config)
    except RobotError:
        raise
    except (ValueError, TypeError, AttributeError) as err:
        raise RobotError(f"{Path(config.urdf).name}: {_one_line(err)}") from None


def _prepare_xml(config: RobotConfig) -> _Prepared:
    urdf = Path(config.urdf)
    try:
        tree = ET.parse(urdf)
    except ET.ParseError as err:
        raise RobotError(f"{urdf}: not a valid XML file ({err})") from None
    robot = tree.getroot()
    if robot.tag != "robot":
        raise RobotError(f"{urdf}: the root element is <{robot.tag}>, not <robot>")
    changed = False
    links = {e.get("name") for e in robot.findall("link")}
    for link in robot.findall("link"):
        _check_inertial(link, urdf)
    joints = {e.get("name"): e for e in robot.findall("joint")}

    # Locks.
    for name, value in config.lock.items():
        joint = joints.get(name)
        if joint is None:
            raise RobotError(
                f"lock: the URDF {urdf.name} has no joint {name!r} "
                f"(joints: {', '.join(joints)})"
            )
        jtype = joint.get("type")
        if jtype not in _MOVING:
            raise RobotError(f"lock: joint {name!r} is a {jtype} joint, not movable")
        value = float(value)
        limit = joint.find("limit")
        if jtype != "continuous" and limit is not None:
            lo = float(limit.get("lower", "-inf"))
            hi = float(limit.get("upper", "inf"))
            if not (lo - 1e-9 <= value <= hi + 1e-9):
                raise RobotError(
                    f"lock: {name} = {value} is outside its range [{lo}, {hi}]"
                )
        axis = _floats(
            joint.find("axis").get("xyz") if joint.find("axis") is not None else None,
            3,
        )
        if joint.find("axis") is None:
            axis = np.array([1.0, 0.0, 0.0])
        axis = axis / np.linalg.norm(axis)
        if jtype == "prismatic":
            X_JC = RigidTransform(value * axis)
        else:
            X_JC = RigidTransform(_axis_angle(axis, value), np.zeros(3))
        X = _origin(joint) @ X_JC
        for child in list(joint):
            if child.tag not in ("parent", "child"):
                joint.remove(child)
        origin = ET.SubElement(joint, "origin")
        origin.set("xyz", " ".join(repr(float(x)) for x in X.translation()))
        origin.set(
            "rpy", " ".join(repr(float(x)) for x in RollPitchYaw(X.rotation()).vector())
        )
        joint.set("type", "fixed")
        changed = True

    # Transmissions: drop those on fixed or missing joints (Drake warns about them).
    for tr in robot.findall("transmission"):
        j = tr.find("joint")
        target = joints.get(j.get("name")) if j is not None else None
        if target is None or target.get("type") not in _MOVING:
            robot.remove(tr)
            changed = True

    # Meshes.
    packages = {}
    try:
        packages[_ERD_PACKAGE] = example_robot_data_dir()
    except RobotError:
        pass
    dropped, collision_dropped = [], []
    for link in robot.findall("link"):
        for kind in ("visual", "collision"):
            for element in link.findall(kind):
                for mesh in element.iter("mesh"):
                    filename = mesh.get("filename", "")
                    path = _resolve_mesh(filename, urdf, packages)
                    if path is None:
                        link.remove(element)
                        dropped.append(filename)
                        break
                    if kind == "collision" and path.suffix.lower() not in _HULLS:
                        link.remove(element)
                        collision_dropped.append(filename)
                        break
                    # Drake needs a URI for an absolute path in a string.
                    uri = path.resolve().as_uri()
                    if filename != uri:
                        mesh.set("filename", uri)
                        changed = True
    if dropped or collision_dropped:
        changed = True
    # Materials redefined with other colours (Drake refuses those).
    defined = {}
    for material in robot.iter("material"):
        name = material.get("name")
        content = ET.tostring(material)
        if name is None or len(material) == 0:
            continue
        if name in defined and defined[name] != content:
            k = 2
            while f"{name}_{k}" in defined:
                k += 1
            material.set("name", f"{name}_{k}")
            defined[f"{name}_{k}"] = ET.tostring(material)
            changed = True
        else:
            defined[name] = content

    # Tree structure.
    children = {}
    parent_of = {}
    for name, joint in joints.items():
        p = joint.find("parent")
        c = joint.find("child")
        if p is None or c is None:
            raise RobotError(f"joint {name!r} has no <parent> or <child>")
        p, c = p.get("link"), c.get("link")
        jtype = joint.get("type")
        if jtype in ("floating", "planar"):
            raise RobotError(
                f"joint {name!r} is a {jtype} joint; only revolute, continuous, "
                "prismatic and fixed joints are supported (lock it or fix it)"
            )
        if c in parent_of:
            raise RobotError(
                f"link {c!r} is the child of two joints ({parent_of[c][0]!r}, "
                f"{name!r}): not a tree"
            )
        parent_of[c] = (name, p, jtype)
        children.setdefault(p, []).append((name, c, jtype))
    roots = sorted(links - set(parent_of))
    if len(roots) != 1:
        raise RobotError(
            f"{urdf.name}: the links do not form one tree: root links {roots}"
        )
    root = roots[0]

    # The moving ancestor of every link (the link itself if a moving joint moves it).
    def moving_ancestor(link):
        while link in parent_of and parent_of[link][2] not in _MOVING:
            link = parent_of[link][1]
        return link

    by_parent = {}
    for name, joint in joints.items():
        if joint.get("type") in _MOVING:
            p = moving_ancestor(parent_of[joint.find("child").get("link")][1])
            if p in by_parent:
                raise RobotError(
                    f"not a serial chain: link {p!r} carries two moving joints "
                    f"({by_parent[p]!r}, {name!r}); lock one of them (lock:)"
                )
            by_parent[p] = name
    chain = []
    link = moving_ancestor(root)
    if link not in by_parent:
        raise RobotError(f"{urdf.name}: no movable joint hangs from the root {root!r}")
    while link in by_parent:
        name = by_parent[link]
        chain.append(name)
        link = joints[name].find("child").get("link")
    if len(chain) != len(by_parent):
        stray = sorted(set(by_parent.values()) - set(chain))
        raise RobotError(
            f"not a serial chain: joint {stray[0]!r} does not hang from the chain "
            f"{chain}"
        )
    tip = link

    # Base.
    if root == "world":
        from_world = [c for _, c, t in children.get("world", []) if t == "fixed"]
        if config.base and config.base not in from_world:
            raise RobotError(
                f"base {config.base!r}: the URDF welds {from_world} to the world; "
                "leave base empty or name that link"
            )
        base, weld = (config.base or (from_world[0] if from_world else "world")), False
    else:
        if config.base and config.base != root:
            if config.base not in links:
                raise RobotError(f"base: the URDF has no link {config.base!r}")
            raise RobotError(
                f"base {config.base!r} is not the URDF's root link ({root!r})"
            )
        base, weld = root, True

    efforts, friction, reductions = {}, {}, {}
    for name in chain:
        joint = joints[name]
        limit = joint.find("limit")
        e = float(limit.get("effort", "inf")) if limit is not None else math.inf
        efforts[name] = e if e > 0 else math.inf
        dyn = joint.find("dynamics")
        if dyn is not None and float(dyn.get("friction", "0") or 0) != 0:
            friction[name] = float(dyn.get("friction"))
    for tr in robot.findall("transmission"):
        j = tr.find("joint")
        for red in tr.iter("mechanicalReduction"):
            try:
                r = float(red.text)
            except (TypeError, ValueError):
                continue
            if r != 1.0 and j is not None:
                reductions[j.get("name")] = r
    xml = ET.tostring(robot, encoding="unicode") if changed else None
    return _Prepared(
        xml,
        tuple(chain),
        root,
        base,
        weld,
        tip,
        efforts,
        friction,
        reductions,
        dropped,
        collision_dropped,
        frozenset(links),
    )


def _axis_angle(axis: np.ndarray, angle: float) -> RotationMatrix:
    from pydrake.common.eigen_geometry import AngleAxis

    return RotationMatrix(AngleAxis(angle, axis))


class _DrakeWarnings(logging.Filter):
    """Collects (and hides) the messages of the "drake" logger while active."""

    def __init__(self):
        super().__init__()
        self.messages: list[str] = []

    def filter(self, record) -> bool:
        self.messages.append(record.getMessage())
        return False

    def __enter__(self):
        logging.getLogger("drake").addFilter(self)
        return self

    def __exit__(self, *exc):
        logging.getLogger("drake").removeFilter(self)


# ------------------------------------------------------------------------------
# RobotModel
# ------------------------------------------------------------------------------


class RobotModel:
    """One arm as the numerics and the builders need it (use :func:`load_robot`).

    Attributes:
        config: the completed RobotConfig (absolute urdf, registry defaults in).
        name: config.name.
        num_joints: N, the moving joints after locking.
        joint_names: the moving joints, base to tip (also the actuator order).
        link_names: the moving bodies, base to tip.
        base_frame: the link welded to the world.
        end_effector: the end-effector frame's name.
        plant: a finalized continuous MultibodyPlant holding only this arm, for
            numerics (shared: do not change its parameters).
        regressor: InertialRegressor(plant).
        base: BaseParameters.from_regressor(regressor) (100 random states, seed 0).
        phi: the true standard parameters (10 N); phi_r: the true base parameters.
        position_lower, position_upper: joint ranges (rad or m; +-inf if none).
        velocity_limit: (rad/s or m/s; inf if none). effort_limit: (N m or N).
        q_ready: the ready pose (see ``default_ready_pose``).
        joint_damping: URDF joint damping (N m s/rad), per joint;
            damping_in_plant: whether the plant keeps it.
        reflected_inertia: rotor inertia * gear ratio^2 (kg m^2) per joint from
            the URDF's drake: tags; rotor_inertia_in_plant: whether kept.
        dropped_meshes: filenames of the meshes that could not be found.
        parser_warnings: what Drake's parser said (not printed).
        notes: one line per way the plant departs from the URDF or from the
            regressor's model, for the user.
    """

    def __init__(self, config: RobotConfig):
        if not (config.urdf and Path(config.urdf).is_absolute()):
            config = robot_config(config)
        self.config = config
        self.name = config.name
        self._prepared = _prepare(config)
        prep = self._prepared
        plant = MultibodyPlant(0.0)
        instance, info = self._add(plant, "")
        plant.Finalize()
        self.plant = plant
        self.parser_warnings: tuple[str, ...] = info["warnings"]
        self.joint_damping = info["damping"]
        self.damping_in_plant = config.joint_damping == "keep"
        self.reflected_inertia = info["reflected"]
        self.rotor_inertia_in_plant = config.rotor_inertia == "keep"
        self._added_actuators = info["added"]
        self.regressor = InertialRegressor(self.plant, instance)
        if self.regressor.joint_names != prep.chain:
            raise RobotError(
                f"internal: chain {prep.chain} parsed as {self.regressor.joint_names}"
            )
        self.num_joints = self.regressor.num_joints
        self.joint_names = self.regressor.joint_names
        self.link_names = self.regressor.link_names
        self.base_frame = prep.base
        self.end_effector = config.end_effector or prep.tip
        if not self.plant.HasFrameNamed(self.end_effector, instance):
            raise RobotError(
                f"end_effector: the model has no frame {self.end_effector!r}"
            )
        context = self.plant.CreateDefaultContext()
        self.phi = self.regressor.parameters(context)
        self.position_lower = self.regressor.position_lower_limits
        self.position_upper = self.regressor.position_upper_limits
        joints = self.regressor.joints
        self.velocity_limit = np.array([j.velocity_upper_limits()[0] for j in joints])
        acts = [
            self.plant.get_joint_actuator(i)
            for i in self.plant.GetJointActuatorIndices()
        ]
        self.effort_limit = np.array([a.effort_limit() for a in acts])
        self.q_ready = self._ready_pose()
        self._base_cache: dict = {}
        self.dropped_meshes: tuple[str, ...] = tuple(prep.dropped)
        if prep.dropped:
            _log.warning(
                "drakeft: %s: dropped %d mesh(es) that could not be found (first: "
                "%s); dynamics uses only the inertials",
                Path(config.urdf).name,
                len(prep.dropped),
                prep.dropped[0],
            )
        notes = []
        if prep.dropped:
            notes.append(f"{len(prep.dropped)} missing mesh(es) dropped")
        if prep.collision_dropped:
            kinds = sorted({Path(f).suffix for f in prep.collision_dropped})
            notes.append(
                f"{len(prep.collision_dropped)} collision mesh(es) dropped: Drake "
                f"makes collision geometry only from .obj, .vtk, .gltf, not {kinds} "
                "(the visual meshes are kept)"
            )
        if prep.weld_base:
            notes.append(f"base link {prep.base!r} welded to the world")
        if self._added_actuators:
            notes.append(
                f"{self.num_joints} actuators added (the URDF has no transmission "
                "for every kept joint), effort limits from <limit effort>"
            )
        if np.any(self.joint_damping != 0):
            what = "kept in" if self.damping_in_plant else "removed from"
            notes.append(
                f"URDF joint damping {_fmt(self.joint_damping)} N m s/rad {what} the "
                "plant (the regressor has no damping)"
            )
        if np.any(self.reflected_inertia != 0):
            what = "kept in" if self.rotor_inertia_in_plant else "removed from"
            notes.append(
                f"reflected rotor inertia {_fmt(self.reflected_inertia)} kg m^2 {what} "
                "the plant (the regressor has none)"
            )
        if prep.friction:
            notes.append(
                "URDF joint friction ignored by MultibodyPlant (the simulated arm is "
                f"frictionless): {prep.friction}"
            )
        if prep.reductions:
            r = sorted(set(prep.reductions.values()))
            notes.append(
                f"URDF mechanicalReduction {r} ignored by MultibodyPlant (no rotor "
                "inertia modelled)"
            )
        if config.lock:
            notes.append(f"locked: {dict(config.lock)}")
        self.notes: tuple[str, ...] = tuple(notes)

    # ---- plant factory -----------------------------------------------------------

    def add_to(self, plant: MultibodyPlant, prefix: str = "") -> ModelInstanceIndex:
        """Parses the arm into ``plant`` (not finalized): locks applied, base
        welded, one actuator per moving joint in chain order, damping and rotor
        inertia as configured. Returns its ModelInstanceIndex.

        Args:
            plant: a MultibodyPlant that is not finalized (with or without a
                SceneGraph; the kept meshes are registered if it has one).
            prefix: a scope for the model instance's name ("prefix::name"), to add
                the same arm twice.
        """
        return self._add(plant, prefix)[0]

    def _add(self, plant: MultibodyPlant, prefix: str):
        if not isinstance(plant, MultibodyPlant):
            raise RobotError(
                f"add_to expects a MultibodyPlant, got {type(plant).__name__}"
            )
        if plant.is_finalized():
            raise RobotError("add_to: the plant is already finalized")
        prep = self._prepared
        parser = Parser(plant, prefix) if prefix else Parser(plant)
        with _DrakeWarnings() as warned:
            try:
                if prep.xml is None:
                    (instance,) = parser.AddModels(self.config.urdf)
                else:
                    (instance,) = parser.AddModelsFromString(prep.xml, "urdf")
            except (RuntimeError, ValueError) as err:
                raise RobotError(
                    f"{Path(self.config.urdf).name}: Drake cannot parse it: "
                    f"{_one_line(err)[:300]}"
                ) from None
        if prep.weld_base:
            plant.WeldFrames(
                plant.world_frame(), plant.GetFrameByName(prep.base, instance)
            )
        joints = [plant.GetJointByName(n, instance) for n in prep.chain]
        acts = [
            a
            for a in map(plant.get_joint_actuator, plant.GetJointActuatorIndices())
            if a.model_instance() == instance
        ]
        in_order = len(acts) == len(joints) and all(
            a.joint().index() == j.index() for a, j in zip(acts, joints, strict=True)
        )
        added = False
        if not in_order:
            effort = {a.joint().name(): a.effort_limit() for a in acts}
            for a in acts:
                plant.RemoveJointActuator(a)
            for j in joints:
                plant.AddJointActuator(
                    j.name(), j, effort.get(j.name(), prep.efforts[j.name()])
                )
            added = True
        damping = np.array([j.default_damping() for j in joints])
        if self.config.joint_damping == "remove":
            for j in joints:
                j.set_default_damping(0.0)
        reflected = []
        for a in map(plant.get_joint_actuator, plant.GetJointActuatorIndices()):
            if a.model_instance() != instance:
                continue
            reflected.append(a.default_rotor_inertia() * a.default_gear_ratio() ** 2)
            if self.config.rotor_inertia == "remove":
                a.set_default_rotor_inertia(0.0)
        info = dict(
            warnings=tuple(warned.messages),
            damping=damping,
            reflected=np.array(reflected),
            added=added,
        )
        return instance, info

    def make_plant(self, time_step: float = 0.0) -> MultibodyPlant:
        """A finalized MultibodyPlant holding only this arm."""
        if not (math.isfinite(time_step) and time_step >= 0):
            raise RobotError(f"time_step must be finite and >= 0, got {time_step}")
        plant = MultibodyPlant(time_step)
        self.add_to(plant)
        plant.Finalize()
        return plant

    # ---- base parameters -------------------------------------------------------------

    @cached_property
    def base(self) -> BaseParameters:
        return self.base_parameters()

    @cached_property
    def phi_r(self) -> np.ndarray:
        return self.base.project(self.phi)

    def base_parameters(self, num_samples: int = 100, seed: int = 0) -> BaseParameters:
        """BaseParameters from ``num_samples`` random states (cached per argument)."""
        key = (int(num_samples), int(seed))
        if key not in self._base_cache:
            self._base_cache[key] = BaseParameters.from_regressor(
                self.regressor, num_samples=key[0], seed=key[1]
            )
        return self._base_cache[key]

    @property
    def excitation_file(self) -> Path | None:
        """The shipped excitation of a registered robot with its registry
        defaults (diagrams/excitations/NAME.yaml, designed by ``drakeft
        design-excitation --robot NAME``), else None."""
        entry = ROBOTS.get(self.name)
        if entry is None or _key(self.config) != _key(robot_config(self.name)):
            return None
        path = excitations_dir() / f"{self.name}.yaml"
        return path if path.is_file() else None

    def default_gains(self, time_step: float, trajectory=None):
        """drakeft.stability.default_gains(self, time_step, trajectory): the FT
        gains of the documented rule (K1 = 2 omega_b diag(M(q_ready)), K2 = 0.08
        K1, epsilon = 0.5 rad/s, Gamma_d from closed_loop_spectral_radius along
        the trajectory samples (Q, V, A) if given)."""
        from drakeft.stability import default_gains

        return default_gains(self, time_step, trajectory)

    # ---- poses ----------------------------------------------------------------------

    def mass_matrix(self, q) -> np.ndarray:
        """M(q) (N x N) of the numerics plant."""
        context = self._context
        self.plant.SetPositions(context, self._check_q(q))
        return self.plant.CalcMassMatrix(context)

    @cached_property
    def _context(self):
        return self.plant.CreateDefaultContext()

    def _check_q(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.num_joints,) or not np.all(np.isfinite(q)):
            raise RobotError(
                f"q must be {self.num_joints} finite values, got {np.array2string(q)}"
            )
        return q

    def axis_distances(self, Q, length: float = AXIS_LENGTH_SCALE) -> np.ndarray:
        """Distances of the revolute joints' axis lines, pairwise, at each row of Q.

        The distance of two axis lines is sqrt(sin^2 angle + (d/length)^2), with
        d the larger distance of one axis' origin (its joint frame's origin) from
        the other line (m): 0 only for collinear axes (parallel offset axes have
        d = the offset), e.g. Panda's joints 1 and 3 at q2 = 0.

        Args:
            Q: (K, N) or (N,) joint positions.
            length: the length scale (m) of d.

        Returns:
            (K, number of pairs) in the order of ``axis_pairs``.
        """
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        context = self._context
        rev = self._revolute
        P = np.empty((len(Q), len(rev), 3))
        U = np.empty((len(Q), len(rev), 3))
        for k, q in enumerate(Q):
            self.plant.SetPositions(context, self._check_q(q))
            for m, (body, X_BF, axis_F) in enumerate(rev):
                X_WB = self.plant.EvalBodyPoseInWorld(context, body)
                P[k, m] = X_WB @ X_BF.translation()
                U[k, m] = X_WB.rotation() @ (X_BF.rotation() @ axis_F)
        i, j = self._pair_index
        u1, u2 = U[:, i], U[:, j]
        s = np.minimum(np.linalg.norm(np.cross(u1, u2), axis=-1), 1.0)
        r = P[:, j] - P[:, i]
        d1 = np.linalg.norm(r - np.sum(r * u1, -1)[..., None] * u1, axis=-1)
        d2 = np.linalg.norm(r - np.sum(r * u2, -1)[..., None] * u2, axis=-1)
        return np.hypot(s, np.maximum(d1, d2) / length)

    @cached_property
    def _revolute(self):
        out = []
        for j in self.regressor.joints:
            if j.type_name() == "revolute":
                F = j.frame_on_parent()
                axis = np.asarray(j.revolute_axis(), dtype=float)
                out.append(
                    (F.body(), F.GetFixedPoseInBodyFrame(), axis / np.linalg.norm(axis))
                )
        return out

    @cached_property
    def _pair_index(self):
        m = len(self._revolute)
        i, j = np.triu_indices(m, 1)
        return i, j

    @property
    def axis_pairs(self) -> list[tuple[str, str]]:
        """The (joint, joint) pairs of ``axis_distances``' columns."""
        names = [j.name() for j in self.regressor.joints if j.type_name() == "revolute"]
        i, j = self._pair_index
        return [(names[a], names[b]) for a, b in zip(i, j, strict=True)]

    def axis_alignments(self, q, tol: float = ALIGNMENT_TOLERANCE) -> list:
        """The pairs of revolute joints whose axes nearly coincide at q: those with
        ``axis_distances`` <= tol, as (joint_i, joint_j, distance). Such a pose
        makes M(q) nearly singular relative to its diagonal (see ``coupling``)."""
        d = self.axis_distances(q)[0]
        return [
            (a, b, float(x))
            for (a, b), x in zip(self.axis_pairs, d, strict=True)
            if x <= tol
        ]

    def coupling(self, q) -> float:
        """lambda_max(M(q)^-1 diag(M(q))) >= 1: how far M is from diagonal.

        With a damping K proportional to diag(M), h lambda_max(M^-1 K) (the
        sampled loop's stability number, < 2 for stability) grows with it; aligned
        axes make it blow up.
        """
        M = self.mass_matrix(q)
        d = 1.0 / np.sqrt(np.diag(M))
        return float(1.0 / np.linalg.eigvalsh(d[:, None] * M * d[None, :])[0])

    def default_ready_pose(self) -> np.ndarray:
        """The default rule, for arms without a registered ready pose.

        The base pose q0 is mid-range for every bounded joint and 0 for unbounded
        ones (and for ranges of 2 pi or more that contain 0). The candidates are
        q0 and q0 + delta p for delta in +-0.3, +-0.6, +-0.9 rad and two sign
        patterns p (+1, -1, +1, ... on every joint; 0, +1, 0, -1, ... on every
        second joint), clipped to the middle 80 % of each range. The rule picks
        the candidate without aligned axes (``axis_alignments``) of least
        ``coupling`` (the sampled loop's sensitivity, which aligned and nearly
        aligned axes make large); ties go to the earlier candidate.
        """
        lo, hi = self.position_lower, self.position_upper
        n = self.num_joints
        bounded = np.isfinite(lo) & np.isfinite(hi)
        mid = np.where(bounded, 0.5 * (lo + hi), 0.0)
        wide = bounded & (hi - lo >= 2 * math.pi) & (lo <= 0) & (hi >= 0)
        q0 = np.where(wide, 0.0, mid)
        inner_lo = np.where(bounded, lo + 0.1 * (hi - lo), -np.inf)
        inner_hi = np.where(bounded, hi - 0.1 * (hi - lo), np.inf)
        k = np.arange(n)
        patterns = (
            np.where(k % 2 == 0, 1.0, -1.0),
            np.where(k % 2 == 1, np.where(k % 4 == 1, 1.0, -1.0), 0.0),
        )
        candidates = [q0] + [
            np.clip(q0 + delta * p, inner_lo, inner_hi)
            for p in patterns
            for delta in (0.3, -0.3, 0.6, -0.6, 0.9, -0.9)
        ]
        best, best_c = q0, np.inf
        for q in candidates:
            if self.axis_alignments(q):
                continue
            c = self.coupling(q)
            if c < best_c:
                best, best_c = q, c
        return best

    def _ready_pose(self) -> np.ndarray:
        ready = self.config.ready
        n = self.num_joints
        if isinstance(ready, dict):
            unknown = sorted(set(ready) - set(self.joint_names))
            if unknown:
                raise RobotError(
                    f"ready: no moving joint {unknown[0]!r} (joints: "
                    f"{', '.join(self.joint_names)})"
                )
            q = self.default_ready_pose()
            for k, name in enumerate(self.joint_names):
                if name in ready:
                    q[k] = ready[name]
        elif len(ready) == 0:
            q = self.default_ready_pose()
        else:
            q = np.asarray(ready, dtype=float)
            if q.shape != (n,):
                raise RobotError(
                    f"ready must have {n} values (joints "
                    f"{', '.join(self.joint_names)}), got {len(ready)}"
                )
        for k, name in enumerate(self.joint_names):
            if not (self.position_lower[k] <= q[k] <= self.position_upper[k]):
                raise RobotError(
                    f"ready: {name} = {q[k]:.6g} is outside its range "
                    f"[{self.position_lower[k]:.6g}, {self.position_upper[k]:.6g}]"
                )
        return q

    def __repr__(self) -> str:
        return (
            f"RobotModel({self.name!r}, {self.num_joints} joints, "
            f"urdf={self.config.urdf!r})"
        )


def _fmt(x: np.ndarray) -> str:
    return np.array2string(np.asarray(x), precision=4, separator=", ")
