"""The kinematic regressor of a robot, as the config checks need it.

Layer: builders.
"""

from __future__ import annotations

from drakeft.experiments.robot import RobotConfig, load_robot, robot_key
from drakeft.kinematics import BAXTER_DH

__all__ = ["chain_num_parameters"]

_NUM_PARAMETERS: dict = {}


def chain_num_parameters(robot: RobotConfig) -> int:
    """The number of kinematic parameters of the robot's chain (cached): those
    of BAXTER_DH for Baxter (the paper's DH lengths), else those of the URDF's
    JointFrameChain from its base to its end effector (the chain
    drakeft.experiments.kinematic.build.kinematic_chain builds)."""
    model = load_robot(robot)
    if model.name == "baxter":
        return BAXTER_DH.num_parameters
    key = robot_key(robot)
    if key not in _NUM_PARAMETERS:
        from drakeft.kinematics import JointFrameChain

        chain = JointFrameChain(model.plant, model.base_frame, model.end_effector)
        _NUM_PARAMETERS[key] = chain.num_parameters
    return _NUM_PARAMETERS[key]
