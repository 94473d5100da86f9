"""Test helper: kinematic plants of published arms, from drakeft.robots."""

from __future__ import annotations

import pytest
from pydrake.multibody.plant import MultibodyPlant


def make_arm_plant(name: str) -> tuple[MultibodyPlant, str, str]:
    """The robot's finalized (shared) plant, base link and end-effector frame;
    skips when example-robot-data is missing."""
    from drakeft import robots

    try:
        robot = robots.load_robot(name)
    except robots.RobotError as err:
        if "example-robot-data" in str(err):
            pytest.skip(str(err))
        raise
    return robot.plant, robot.base_frame, robot.end_effector
