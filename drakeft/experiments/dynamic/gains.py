"""The gains a dynamic run uses (:class:`Gains`, :func:`resolve_gains`) and its
robot (:func:`robot_of`): the config's, else the paper's for Baxter, else the
default-gain rule of drakeft.stability; when the controller reads the
declared sensors (``controller_sensors``), the delay-aware rule at the delay
those sensors imply (drakeft.experiments.dynamic.delay_gains, shared with the
drive's rule).

Layer: builders.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drakeft import validation as v
from drakeft.excitation import FourierExcitation
from drakeft.experiments.dynamic.config import (
    PAPER_ADAPTATION_GAIN,
    PAPER_K1,
    PAPER_K2,
    AdaptiveFiniteTime,
    DynamicExperimentConfig,
    Pid,
    excitation_path,
    validate,
)
from drakeft.experiments.dynamic.delay_gains import (
    controller_reads_sensors,
    sensed_gains,
)
from drakeft.experiments.robot import ExperimentRobot, experiment_robot, robot_key

#: Reference samples (one period) along which the default-gain rule checks the
#: sampled loop.
RULE_SAMPLES = 100


@dataclasses.dataclass(frozen=True)
class Gains:
    """The gains a run uses, resolved for its robot (N entries each).

    Attributes:
        K1: damping (N m s/rad); K2: robust term (N m); kp, ki, kd: PID.
        adaptation_gain: Gamma_d of the FT controller.
        source: "config", "paper" (Baxter), "rule" (drakeft.stability) or
            "sensor-rule" (the delay-aware rule for a controller that reads
            the sensors) for the defaults taken; note: the rule's note.
    """

    K1: np.ndarray
    K2: np.ndarray
    kp: np.ndarray
    ki: np.ndarray
    kd: np.ndarray
    adaptation_gain: float
    source: str
    note: str = ""


def robot_of(config: DynamicExperimentConfig) -> ExperimentRobot:
    """The run's robot: RobotModel plus base parameters of (base_samples, base_seed)."""
    return experiment_robot(config.robot, config.base_samples, config.base_seed)


_RULE_CACHE: dict = {}


def _default_gains(robot: ExperimentRobot, config) -> tuple:
    """(K1, K2, Gamma_d, source, note): the paper's for Baxter, else the rule."""
    if robot.model.name == "baxter":
        return (
            np.array(PAPER_K1),
            np.array(PAPER_K2),
            PAPER_ADAPTATION_GAIN,
            "paper",
            "the paper's gains (Section V-B)",
        )
    try:
        from drakeft.stability import default_gains
    except ImportError as e:
        raise ValueError(
            f"robot {robot.model.name}: set K1, controller K2 and adaptation_gain "
            "(the default-gain rule, drakeft.stability, is not installed)"
        ) from e
    path = excitation_path(config)
    key = (robot_key(robot.model.config), config.time_step, str(path))
    if key not in _RULE_CACHE:
        excitation = FourierExcitation.load(path)
        t = np.linspace(0.0, excitation.period, RULE_SAMPLES, endpoint=False)
        gains = default_gains(
            robot.model, config.time_step, trajectory=excitation.evaluate_batch(t)
        )
        _RULE_CACHE[key] = (
            np.asarray(gains.K1, float),
            np.asarray(gains.K2, float),
            float(gains.adaptation_gain),
            "rule",
            gains.note,
        )
    K1, K2, gamma, source, note = _RULE_CACHE[key]
    return K1.copy(), K2.copy(), gamma, source, note


def resolve_gains(config: DynamicExperimentConfig, robot: ExperimentRobot) -> Gains:
    """K1, K2, Gamma_d and the PID gains of ``config`` for ``robot``.

    Empty fields (None for Gamma_d) take the robot's defaults: the paper's for
    Baxter, else ``drakeft.stability.default_gains`` along the reference
    (``RULE_SAMPLES`` samples of one period); when the controller reads
    non-ideal sensors, on any robot, the delay-aware rule at the delay they
    imply (:func:`drakeft.experiments.dynamic.delay_gains.sensed_gains`);
    PID kp = 200 K1 (1/s), ki = 3000 K1 (1/s^2), kd = K1.
    """
    n = robot.num_joints
    validate(config, n)
    K1 = np.asarray(config.K1, float)
    c = config.controller
    is_ft = isinstance(c, AdaptiveFiniteTime)
    K2 = np.asarray(c.K2 if is_ft else [], float)
    gamma = c.adaptation_gain if is_ft else None
    source, note = "config", ""
    sensed = controller_reads_sensors(config)
    if K1.size == 0 or (is_ft and (K2.size == 0 or gamma is None)):
        if (
            is_ft
            and (sensed or robot.model.name != "baxter")
            and gamma is None
            and (K1.size or K2.size)
        ):
            # The rule designs K1, K2 and Gamma_d together: its Gamma_d belongs
            # to its K1, not to the one given here.
            raise v.FieldError(
                "controller.adaptation_gain",
                f"a value when K1 or controller.K2 is set on robot "
                f"{robot.model.name} (the default-gain rule designs K1, K2 and "
                "Gamma_d together)",
                None,
            )
        if sensed:
            d1, d2, dg, source, note = sensed_gains(config, robot)
        else:
            d1, d2, dg, source, note = _default_gains(robot, config)
        K1 = d1 if K1.size == 0 else K1
        K2 = d2 if K2.size == 0 else K2
        gamma = dg if gamma is None else gamma
    if K2.size == 0:
        K2 = np.zeros(n)  # not used by this controller
    if K1.shape != (n,) or K2.shape != (n,):
        raise ValueError(
            f"K1 and K2 must have {n} entries for robot {robot.model.name}"
        )
    pid = c if isinstance(c, Pid) else Pid()
    kp = np.asarray(pid.kp, float) if pid.kp else 200.0 * K1
    ki = np.asarray(pid.ki, float) if pid.ki else 3000.0 * K1
    kd = np.asarray(pid.kd, float) if pid.kd else K1.copy()
    return Gains(
        K1, K2, kp, ki, kd, float(gamma or PAPER_ADAPTATION_GAIN), source, note
    )


def gain_settings(config: DynamicExperimentConfig) -> dict:
    """{field: {"value", "reason"}} of the gains the delay-aware rule chose
    for a controller that reads the sensors (``K1``, ``controller.K2``,
    ``controller.adaptation_gain``, the unset ones); {} otherwise (the run's
    other defaults are the paper's or the undelayed rule's, as before).

    Raises:
        drakeft.schema.ConfigError: a declared sensor set no default gain
            can serve (drakeft.experiments.dynamic.delay_gains).
    """
    if not controller_reads_sensors(config):
        return {}
    gains = resolve_gains(config, robot_of(config))
    if gains.source != "sensor-rule":
        return {}
    c = config.controller
    is_ft = isinstance(c, AdaptiveFiniteTime)
    reason = f"the controller reads the declared sensors; {gains.note}"
    chosen = {}
    if not len(config.K1):
        chosen["K1"] = gains.K1
    if is_ft and not len(c.K2 or []):
        chosen["controller.K2"] = gains.K2
    if is_ft and c.adaptation_gain is None:
        chosen["controller.adaptation_gain"] = gains.adaptation_gain
    return {
        field: {
            "value": np.asarray(value, float).tolist()
            if np.ndim(value)
            else float(value),
            "reason": reason,
        }
        for field, value in chosen.items()
    }
