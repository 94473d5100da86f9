"""The dynamic estimator's model of a config's joint terms (friction, armature).

Layer: builders.
"""

from __future__ import annotations

import numpy as np

from drakeft.experiments.robot import robot_key

__all__ = ["coulomb_friction", "estimator_model", "stribeck_friction", "stribeck_note"]

_MODELS: dict = {}


def coulomb_friction(config, robot) -> np.ndarray:
    """The run's Coulomb friction f_c per joint (N m): ``friction.coulomb`` when
    given, else the robot config's ``coulomb_friction`` (e.g. of an
    identified_robot.yaml), else zeros."""
    n = robot.num_joints
    f = config.friction
    if len(f.coulomb):
        return np.asarray(f.coulomb, float)
    own = robot.model.config.coulomb_friction
    return np.asarray(own, float) if len(own) else np.zeros(n)


def stribeck_friction(config, robot):
    """The plant's stick-slip term: the robot config's ``stribeck`` (a
    drakeft.robots.StribeckFriction, e.g. of an identified_robot.yaml) when
    the run takes the robot's Coulomb friction (``friction.coulomb`` empty),
    else None (an experiment's own friction.coulomb replaces the robot's
    friction, its Stribeck term with it)."""
    if len(config.friction.coulomb):
        return None
    return robot.model.config.stribeck


def stribeck_note(config, robot) -> str:
    """The line ``drakeft run`` prints about the robot's Stribeck term ("" if
    the robot has none): the plant models it, the estimator's joint-term
    model (viscous, Coulomb, armature columns) cannot."""
    own = robot.model.config.stribeck
    if own is None:
        return ""
    if stribeck_friction(config, robot) is None:
        return (
            "robot.stribeck is not used: friction.coulomb is given, and it "
            "replaces the robot's friction (Coulomb and Stribeck)"
        )
    fs = ", ".join(f"{x:.3g}" for x in own.excess_coulomb)
    return (
        f"robot.stribeck: the plant has the stick-slip friction f_s tanh(v / "
        f"{own.coulomb_velocity:g}) exp(-(v / {own.velocity:g})^2), f_s = [{fs}] "
        "N m; the estimator's joint-term model has no Stribeck column, so it "
        "does not model it (an unmodelled torque of up to |f_s| per joint near "
        "v = 0)"
    )


def estimator_model(config, robot) -> tuple:
    """(model, base) of the estimator of ``config`` on ``robot`` (an
    ExperimentRobot), cached: a DynamicRegressor with a column per joint term
    that ``config`` turns on (viscous, Coulomb friction, armature: any entry
    > 0; the Coulomb friction of :func:`coulomb_friction`) and its
    BaseParameters (of base_samples, base_seed; None without model_reduction);
    (None, None) when no joint term is on (the robot's inertial regressor and
    base). The model of
    drakeft.experiments.dynamic.build.joint_terms."""
    from drakeft.dynamics import BaseParameters, DynamicRegressor, JointModel

    n = robot.num_joints
    f = config.friction
    fv = np.asarray(f.viscous, float) if len(f.viscous) else np.zeros(n)
    fc = coulomb_friction(config, robot)
    ia = np.asarray(config.armature, float) if len(config.armature) else np.zeros(n)
    on = dict(viscous=bool(fv.any()), coulomb=bool(fc.any()), armature=bool(ia.any()))
    if not any(on.values()):
        return None, None
    key = (
        robot_key(robot.model.config),
        tuple(sorted(on.items())),
        float(f.coulomb_velocity),
        config.base_samples,
        config.base_seed,
        config.model_reduction,
    )
    if key not in _MODELS:
        jm = JointModel(**on, coulomb_velocity=f.coulomb_velocity)
        model = DynamicRegressor(robot.model.regressor, jm)
        base = (
            BaseParameters.from_regressor(
                model, num_samples=config.base_samples, seed=config.base_seed
            )
            if config.model_reduction
            else None
        )
        _MODELS[key] = (model, base)
    return _MODELS[key]
