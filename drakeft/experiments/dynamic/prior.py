"""The controller's prior (``prior:`` of the dynamic config): the initial
parameter estimate Phi_hat(0) taken from another description of the same arm,
e.g. the ``identified_robot.yaml`` that ``drakeft identify`` writes, while the
plant stays ``robot:``.

The rule: the prior robot must have the run's moving joints (same names, same
order). Its standard inertial parameters phi_p (10 N, read from its URDF as
the run's own are) are put in the controller's coordinates as the run's true
parameters are: Phi_hat(0) = base.project(phi_p) with the run's base
parameters (base_samples, base_seed), or phi_p without model reduction.

With joint terms (``friction:``, ``armature:``) the estimator's model has
friction and armature columns, and the prior gives those too
(:func:`estimator_prior`): the prior robot's joint terms as a plant of it
would have them, so its viscous friction is its URDF joint damping when its
config keeps it (``joint_damping: keep``, as an identified_robot.yaml does),
its Coulomb friction its ``coulomb_friction``, its armature its reflected
rotor inertia when its config keeps it (``rotor_inertia: keep``), and 0
otherwise. Phi_e(0) = base_e.project([phi_p; theta_p]) with the estimator
model's base (an armature merged into an inertial base parameter, "Izz + Ia",
is merged the same way), or [phi_p; theta_p] without model reduction; a term
the run's model does not have is left out. It is the initial estimate of the
controllers that adapt the joint terms themselves (composite, Na2015) and of
the estimator (whose estimate the FT controller and its joint-term
feedforward read), so that the controller and the estimator start from the
same prior. Without joint terms, the estimator's prior is the controller's.
The FT estimator takes it as B_c(0) = eta Phi_0 (the least squares with its
prior eta I centred at Phi_0: drakeft.experiments.dynamic.prior_estimate);
the fused estimator block's state cannot start there, so with a prior the
same update runs split (AccelerationRegressor -> FiniteTimeEstimator, bitwise
the fused update). Beside Na2015, which reads the estimator's information and
needs B_c = U_c Phi, the estimator keeps no prior: Na2015's own Phi_hat(0) is
the prior.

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
    "estimator_prior",
    "prior_joint_terms",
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


def prior_joint_terms(model) -> dict:
    """The joint terms of the prior RobotModel ``model`` as a plant of it has
    them (per joint; see the module docstring): {"viscous", "coulomb",
    "armature"} -> array (N,)."""
    n = model.num_joints
    zero = np.zeros(n)
    viscous = np.asarray(model.joint_damping, float) if model.damping_in_plant else zero
    coulomb = model.config.coulomb_friction
    armature = (
        np.asarray(model.reflected_inertia, float)
        if model.rotor_inertia_in_plant
        else zero
    )
    return dict(
        viscous=viscous.copy(),
        coulomb=np.asarray(coulomb, float) if len(coulomb) else zero.copy(),
        armature=armature.copy(),
    )


def estimator_prior(config, robot, terms) -> np.ndarray | None:
    """Phi_e(0) of the estimator model of ``terms`` (a
    drakeft.experiments.dynamic.joint_terms.JointTerms of ``config`` on
    ``robot``) for ``config.prior``: the prior's inertial and joint-term
    parameters in the estimator's coordinates (see the module docstring);
    the controller's prior when the run has no joint terms; None without a
    prior."""
    model = prior_robot(config, robot.model)
    if model is None:
        return None
    phi = np.asarray(model.phi, dtype=float)
    if terms.model is None:
        return robot.base.project(phi) if config.model_reduction else phi
    values = prior_joint_terms(model)
    unknown = [t for t in terms.model.joint_model.terms if t not in values]
    if unknown:
        raise ValueError(f"a prior has no value for the joint terms {unknown}")
    full = np.concatenate([phi] + [values[t] for t in terms.model.joint_model.terms])
    return full if terms.base is None else terms.base.project(full)


def prior_standard_parameters(config, robot) -> np.ndarray | None:
    """The prior robot's standard inertial parameters (10 N, no reduction),
    for a controller on physical parameters; None without a prior."""
    model = prior_robot(config, robot.model)
    return None if model is None else np.asarray(model.phi, dtype=float)
