"""The controller's prior (``prior:`` of the dynamic config): the initial
parameter estimate Phi_hat(0) taken from another description of the same arm,
e.g. the ``identified_robot.yaml`` that ``drakeft identify`` writes, while the
plant stays ``robot:``.

The rule: the prior robot must have the run's moving joints (same names, same
order). Its standard inertial parameters phi_p (10 N, read from its URDF as
the run's own are) are put in the controller's coordinates as the run's true
parameters are: Phi_hat(0) = base.project(phi_p) with the run's base
parameters (base_samples, base_seed), or phi_p without model reduction.

Layer: builders.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from drakeft.experiments.robot import load_robot
from drakeft.robots import robot_config

__all__ = [
    "PRIOR_SUFFIXES",
    "controller_prior",
    "prior_robot",
    "prior_standard_parameters",
    "resolve_prior_path",
]

#: Spellings of ``prior:`` that are files (relative to the experiment YAML).
PRIOR_SUFFIXES = (".yaml", ".yml", ".urdf")


def resolve_prior_path(prior, filename) -> object:
    """``prior`` with a relative robot file made absolute against the folder
    of the experiment YAML ``filename`` (anything else unchanged)."""
    if isinstance(prior, str) and prior.endswith(PRIOR_SUFFIXES):
        path = Path(prior).expanduser()
        if not path.is_absolute():
            return str((Path(filename).parent / path).resolve())
    return prior


def prior_robot(config, robot_model=None):
    """The RobotModel of ``config.prior`` (None for ""), checked against the
    run's robot (``robot_model``, default: ``config.robot``'s).

    Raises:
        drakeft.robots.RobotError: it does not load.
        ValueError: its moving joints are not the robot's (one line).
    """
    if not config.prior:
        return None
    spec = config.prior
    model = load_robot(robot_config(spec))
    robot = load_robot(config.robot) if robot_model is None else robot_model
    if tuple(model.joint_names) != tuple(robot.joint_names):
        raise ValueError(
            f"prior {spec!r} has the joints {list(model.joint_names)}, the robot "
            f"{robot.name} has {list(robot.joint_names)}"
        )
    return model


def controller_prior(config, robot) -> np.ndarray | None:
    """Phi_hat(0) of the controller for ``config.prior`` on ``robot`` (an
    ExperimentRobot): the prior robot's inertial parameters in the controller's
    coordinates (see the module docstring); None without a prior."""
    model = prior_robot(config, robot.model)
    if model is None:
        return None
    phi = np.asarray(model.phi, dtype=float)
    return robot.base.project(phi) if config.model_reduction else phi


def prior_standard_parameters(config, robot) -> np.ndarray | None:
    """The prior robot's standard inertial parameters (10 N, no reduction),
    for a controller on physical parameters; None without a prior."""
    model = prior_robot(config, robot.model)
    return None if model is None else np.asarray(model.phi, dtype=float)
