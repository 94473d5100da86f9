"""The robot of an experiment: ``robot:`` in the YAML -> a RobotModel.

``robot:`` takes a registered name (``robot: panda``) or a mapping with the
fields of ``drakeft.robots.RobotConfig`` (urdf, base, end_effector, lock,
ready). :func:`experiment_robot` resolves it through ``drakeft.robots.load_robot``
(cached per config) and adds what the experiment needs on top: the base
parameters of the experiment's (samples, seed), which the RobotModel caches
(``RobotModel.base_parameters``).

Layer: builders.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drakeft.dynamics import BaseParameters
from drakeft.robots import RobotConfig, config_key, load_robot

__all__ = [
    "ExperimentRobot",
    "RobotConfig",
    "experiment_robot",
    "load_robot",
    "robot_key",
    "robot_label",
]


def robot_key(config: RobotConfig) -> tuple:
    """A hashable key of a RobotConfig (for caches): every field
    (drakeft.robots.config_key, the key of load_robot's cache)."""
    return config_key(config)


def robot_label(config: RobotConfig) -> str:
    """The name written into metrics.json: the registered name, else the
    RobotModel's label (the URDF file's stem)."""
    return config.name or load_robot(config).name


@dataclasses.dataclass(frozen=True)
class ExperimentRobot:
    """A RobotModel and the base parameters an experiment uses with it.

    Attributes:
        model: the drakeft.robots.RobotModel (plant factory, regressor, limits).
        base: BaseParameters from ``base_samples`` random states (``base_seed``).
        phi: true standard parameters (10 N).
        phi_r: true base parameters, ``base.project(phi)``.
    """

    model: object
    base: BaseParameters
    phi: np.ndarray
    phi_r: np.ndarray

    @property
    def regressor(self):
        return self.model.regressor

    @property
    def plant(self):
        """The RobotModel's finalized continuous numerics plant."""
        return self.model.plant

    @property
    def num_joints(self) -> int:
        return int(self.model.num_joints)


def experiment_robot(
    config: RobotConfig, base_samples: int = 100, base_seed: int = 0
) -> ExperimentRobot:
    """The cached RobotModel of ``config`` and the experiment's base parameters.

    Both caches are the RobotModel's: load_robot keys the model by the whole
    robot config, and RobotModel.base_parameters keys the base parameters by
    (samples, seed), so two robots (or two seeds) never share an entry.
    """
    model = load_robot(config)
    base = model.base_parameters(base_samples, base_seed)
    phi = np.asarray(model.phi, float)
    return ExperimentRobot(model, base, phi, base.project(phi))
