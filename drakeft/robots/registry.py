"""The registered robots (ROBOTS) and the example-robot-data share folder.

Layer: models.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import math
from pathlib import Path

from drakeft.models import END_EFFECTOR as BAXTER_END_EFFECTOR
from drakeft.robots.config import ERD_DIST, INSTALL_HINT, RobotError

__all__ = ["ROBOTS", "example_robot_data_dir", "known_robots"]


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
        dist = importlib.metadata.distribution(ERD_DIST)
    except importlib.metadata.PackageNotFoundError:
        raise RobotError(
            f"the {ERD_DIST} package is not installed; install it with `{INSTALL_HINT}`"
        ) from None
    for f in dist.files or ():
        parts = Path(f).parts
        if parts[-1] == "package.xml" and len(parts) >= 2 and parts[-2] == ERD_DIST:
            return Path(dist.locate_file(f)).parent
    raise RobotError(
        f"the {ERD_DIST} package has no share/{ERD_DIST}/package.xml; reinstall "
        f"it with `{INSTALL_HINT}`"
    )


def known_robots() -> str:
    return ", ".join(ROBOTS)
