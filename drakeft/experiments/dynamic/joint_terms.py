"""The run's joint terms (viscous and Coulomb friction, armature): the
estimator's model of them (:func:`joint_terms`) and the plant's
(:func:`set_plant_joint_terms`).

Layer: builders.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drakeft.experiments.dynamic.config import (
    DynamicExperimentConfig,
)
from drakeft.experiments.dynamic.joint_model import (
    coulomb_friction,
    estimator_model,
    stribeck_friction,
)
from drakeft.experiments.robot import ExperimentRobot


@dataclasses.dataclass(frozen=True)
class JointTerms:
    """The estimator's model with the run's joint terms (friction, armature).

    Attributes:
        model: DynamicRegressor (inertial + joint-term columns) or None when the
            run has no joint terms (the estimator then uses the robot's
            InertialRegressor and base parameters).
        base: its BaseParameters (None without model reduction).
        phi: true parameters of ``model`` (10 N + joint terms).
        phi_r: true base parameters (or phi without model reduction).
        selection: (P_c, P_e) matrix: the controller's parameters <- the
            estimator's (the same greedy inertial columns; the joint-term
            columns come after them), or None when they are the same.
        coulomb: f_c per joint (N m) of the plant's CoulombFriction, or None.
        stribeck: the plant's stick-slip term (drakeft.robots.StribeckFriction
            of the robot config, in the CoulombFriction block; not in
            ``model``), or None.
    """

    model: object
    base: object
    phi: np.ndarray
    phi_r: np.ndarray
    selection: np.ndarray | None
    coulomb: np.ndarray | None
    stribeck: object = None


def joint_terms(config: DynamicExperimentConfig, robot: ExperimentRobot) -> JointTerms:
    """The estimator's model of ``config``'s friction and armature (its
    DynamicRegressor and base parameters: drakeft.experiments.dynamic.joint_model,
    cached there), with the true parameters of the config's joint terms."""
    n = robot.num_joints
    model, base = estimator_model(config, robot)
    stribeck = stribeck_friction(config, robot)
    if model is None:
        return JointTerms(None, None, robot.phi, robot.phi_r, None, None, stribeck)
    f = config.friction
    fv = np.asarray(f.viscous, float) if len(f.viscous) else np.zeros(n)
    fc = coulomb_friction(config, robot)
    ia = np.asarray(config.armature, float) if len(config.armature) else np.zeros(n)
    values = dict(viscous=fv, coulomb=fc, armature=ia)
    phi = np.concatenate(
        [np.asarray(robot.phi, float)] + [values[t] for t in model.joint_model.terms]
    )
    if base is None:
        phi_r = phi
        selection = np.eye(10 * n, phi.size)
    else:
        phi_r = base.project(phi)
        where = {int(c): k for k, c in enumerate(base.column_indices)}
        cols = robot.base.column_indices
        selection = np.zeros((robot.base.num_base, base.num_base))
        for k, c in enumerate(cols):
            if int(c) not in where:
                raise ValueError(
                    "the joint-term base parameters do not contain the inertial "
                    f"base column {robot.base.names[k]!r}; set base_samples higher"
                )
            selection[k, where[int(c)]] = 1.0
    return JointTerms(
        model, base, phi, phi_r, selection, fc.copy() if fc.any() else None, stribeck
    )


def set_plant_joint_terms(plant, model, config: DynamicExperimentConfig) -> None:
    """Viscous friction (joint damping) and armature (rotor inertia) on the
    unfinalized plant, from ``config``."""
    from drakeft.systems.friction import set_joint_terms

    fv = config.friction.viscous
    ia = config.armature
    if any(x > 0 for x in fv) or any(x > 0 for x in ia):
        set_joint_terms(
            plant,
            model.joint_names,
            viscous=list(fv) if len(fv) else None,
            armature=list(ia) if len(ia) else None,
        )
