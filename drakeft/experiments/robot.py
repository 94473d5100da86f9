"""The robot of an experiment: ``robot:`` in the YAML -> a RobotModel.

``robot:`` takes a registered name (``robot: panda``) or a mapping with the
fields of ``drakeft.robots.RobotConfig`` (urdf, base, end_effector, lock,
ready). :func:`experiment_robot` resolves it through ``drakeft.robots.load_robot``
(cached per config) and adds what the experiment needs on top: the base
parameters of the experiment's (samples, seed), cached per robot and seed.

Layer: builders.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drakeft.dynamics import BaseParameters
from drakeft.robots import RobotConfig, load_robot

__all__ = [
    "ExperimentRobot",
    "RobotConfig",
    "experiment_robot",
    "load_robot",
    "robot_key",
    "robot_label",
]


def robot_key(config: RobotConfig) -> tuple:
    """A hashable key of a RobotConfig (for caches): every field."""
    out = []
    for f in dataclasses.fields(config):
        v = getattr(config, f.name)
        if isinstance(v, dict):
            v = tuple(sorted(v.items()))
        elif isinstance(v, list):
            v = tuple(v)
        out.append(v)
    return tuple(out)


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


_CACHE: dict[tuple, ExperimentRobot] = {}


def experiment_robot(
    config: RobotConfig, base_samples: int = 100, base_seed: int = 0
) -> ExperimentRobot:
    """The cached RobotModel of ``config`` and the experiment's base parameters.

    The key holds the whole robot config and the (samples, seed) of the base
    parameters, so two robots (or two seeds) never share an entry.
    """
    key = (robot_key(config), int(base_samples), int(base_seed))
    if key not in _CACHE:
        model = load_robot(config)
        base = BaseParameters.from_regressor(
            model.regressor, num_samples=base_samples, seed=base_seed
        )
        phi = np.asarray(model.phi, float)
        _CACHE[key] = ExperimentRobot(model, base, phi, base.project(phi))
    return _CACHE[key]
