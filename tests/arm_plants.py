"""Test helper: kinematic plants of published arms (example-robot-data URDFs).

Until drakeft.robots lands, the kinematic tests parse the URDFs here: visual and
collision geometry are dropped (only the kinematics matter), the listed joints are
locked by turning them into fixed joints at 0 (Panda's fingers branch the chain),
and the root link is welded to the world.
"""

from __future__ import annotations

import importlib.metadata
import re
from pathlib import Path

import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

#: name -> (URDF path inside the package, root link, end effector, locked joints).
ARMS = {
    "panda": (
        "robots/panda_description/urdf/panda.urdf",
        "panda_link0",
        "panda_hand_tcp",
        ("panda_finger_joint1", "panda_finger_joint2"),
    ),
    "ur5": ("robots/ur_description/urdf/ur5_robot.urdf", "world", "tool0", ()),
}


def example_robot_data_dir() -> Path:
    """The share/example-robot-data folder, or skips the test."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip(
            "example-robot-data is not installed (pip install example-robot-data)"
        )
    path = Path(dist.locate_file("cmeel.prefix/share/example-robot-data"))
    if not path.is_dir():
        pytest.skip(f"example-robot-data has no {path}")
    return path


def make_arm_plant(name: str) -> tuple[MultibodyPlant, str, str]:
    """A finalized continuous plant of arm ``name``; returns (plant, base, E)."""
    relative, root, end_effector, locked = ARMS[name]
    text = (example_robot_data_dir() / relative).read_text()
    text = re.sub(r"<visual>.*?</visual>", "", text, flags=re.S)
    text = re.sub(r"<collision>.*?</collision>", "", text, flags=re.S)
    for joint in locked:
        text, count = re.subn(
            rf'(<joint\s+name="{joint}"\s+type=")prismatic(")', r"\1fixed\2", text
        )
        assert count == 1, joint
    plant = MultibodyPlant(0.0)
    Parser(plant).AddModelsFromString(text, "urdf")
    if root != "world":
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(root))
    plant.Finalize()
    return plant, ("world" if root == "world" else root), end_effector
