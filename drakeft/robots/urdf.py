"""URDF preparation (pure XML, before Drake sees the file): inertial checks,
locked joints, mesh resolution, actuators, damping and rotor inertia.

Layer: models.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from drakeft.robots.config import ERD_PACKAGE, RobotConfig, RobotError
from drakeft.robots.config_io import one_line
from drakeft.robots.registry import example_robot_data_dir

__all__ = [
    "ALIGNMENT_TOLERANCE",
    "AXIS_LENGTH_SCALE",
    "INERTIA_TOLERANCE",
    "DrakeWarnings",
    "prepare",
]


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


def prepare(config: RobotConfig) -> _Prepared:
    """The URDF as drakeft gives it to Drake (see the module docstring).

    Raises:
        RobotError: one line naming the file (a bad value of any element).
    """
    try:
        return _prepare_xml(config)
    except RobotError:
        raise
    except (ValueError, TypeError, AttributeError) as err:
        raise RobotError(f"{Path(config.urdf).name}: {one_line(err)}") from None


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
        packages[ERD_PACKAGE] = example_robot_data_dir()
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


class DrakeWarnings(logging.Filter):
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
