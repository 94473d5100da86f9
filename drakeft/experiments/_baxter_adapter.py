"""Temporary stand-in for drakeft.robots (Baxter only), until robots.py lands.

Implements the handbook's RobotConfig / load_robot / RobotModel interface for
the shipped Baxter arm, so the experiment builders are written against that
interface. Delete once drakeft.robots is on main.
"""


import dataclasses
from dataclasses import field

import numpy as np
from pydrake.multibody.plant import MultibodyPlant

from drakeft import models
from drakeft.dynamics import BaseParameters, InertialRegressor


@dataclasses.dataclass
class RobotConfig:
    name: str = ""
    urdf: str = ""
    base: str = ""
    end_effector: str = ""
    lock: dict[str, float] = field(default_factory=dict)
    ready: list[float] = field(default_factory=list)


class _BaxterModel:
    def __init__(self, config: RobotConfig):
        self.config = config
        self.name = "baxter"
        self.plant = models.make_baxter_plant()
        self.regressor = InertialRegressor(self.plant)
        self.base = BaseParameters.from_regressor(self.regressor)
        self.phi = self.regressor.parameters(self.plant.CreateDefaultContext())
        self.phi_r = self.base.project(self.phi)
        self.num_joints = self.regressor.num_joints
        self.joint_names = self.regressor.joint_names
        self.position_lower = self.regressor.position_lower_limits
        self.position_upper = self.regressor.position_upper_limits
        self.velocity_limit = np.array(
            [j.velocity_upper_limits()[0] for j in self.regressor.joints]
        )
        self.effort_limit = np.array(
            [
                self.plant.get_joint_actuator(i).effort_limit()
                for i in self.plant.GetJointActuatorIndices()
            ]
        )
        self.q_ready = np.zeros(self.num_joints)
        self.end_effector = models.END_EFFECTOR
        self.base_frame = "left_arm_mount"

    def add_to(self, plant: MultibodyPlant):
        return models.add_baxter(plant)

    def make_plant(self, time_step: float = 0.0) -> MultibodyPlant:
        return models.make_baxter_plant(time_step)


_MODELS: dict = {}


def load_robot(spec) -> _BaxterModel:
    if isinstance(spec, str):
        spec = RobotConfig(name=spec)
    elif isinstance(spec, dict):
        spec = RobotConfig(**spec)
    if spec.name != "baxter" or spec.urdf:
        raise ValueError(
            f"unknown robot {spec.name or spec.urdf!r}; known robots: ['baxter'] "
            "(drakeft.robots is not installed yet)"
        )
    if "baxter" not in _MODELS:
        _MODELS["baxter"] = _BaxterModel(spec)
    return _MODELS["baxter"]
