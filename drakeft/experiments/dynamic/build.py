"""``make_dynamic_diagram(config)``: the dynamic experiment's Drake diagram.

    FourierTrajectorySource --desired_state, desired_acceleration--> controller
    controller --actuation--> Saturation (effort limits) --> plant (continuous)
    plant state -----------------------------------------------> controller
    plant state, generalized_acceleration, saturated torque --> estimator
    estimator --parameter target Q B_c (or information)-------> controller

The controller and the estimator are chosen by their config dataclasses through
``drakeft.experiments.registry``. Every block reads the robot's joint slice of
the plant through the robot's model-instance ports
(``get_state_output_port(instance)``, ...), so the plant may hold other models.

Layer: builders.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, Saturation

from drakeft import validation as v
from drakeft.excitation import FourierExcitation
from drakeft.experiments.dynamic.config import (
    PAPER_ADAPTATION_GAIN,
    PAPER_K1,
    PAPER_K2,
    AdaptiveFiniteTime,
    DynamicExperimentConfig,
    DynamicFiniteTime,
    NoEstimator,
    Pid,
    controller_kind,
    excitation_path,
    validate,
)
from drakeft.experiments.registry import (
    DynamicBlockContext,
    add_controller,
    add_estimator,
)
from drakeft.experiments.robot import ExperimentRobot, experiment_robot, robot_key
from drakeft.systems.excitation import FourierTrajectorySource
from drakeft.visualization import add_meshcat_visualizer

#: Reference samples (one period) along which the default-gain rule checks the
#: sampled loop.
RULE_SAMPLES = 100

__all__ = [
    "DynamicParts",
    "FlatSettings",
    "flat_settings",
    "Gains",
    "make_dynamic_diagram",
    "resolve_gains",
    "robot_of",
]


@dataclasses.dataclass(frozen=True)
class Gains:
    """The gains a run uses, resolved for its robot (N entries each).

    Attributes:
        K1: damping (N m s/rad); K2: robust term (N m); kp, ki, kd: PID.
        adaptation_gain: Gamma_d of the FT controller.
        source: "config", "paper" (Baxter) or "rule" (drakeft.stability) for
            the defaults taken; note: the rule's note.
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
    (``RULE_SAMPLES`` samples of one period); PID kp = 200 K1 (1/s),
    ki = 3000 K1 (1/s^2), kd = K1.
    """
    n = robot.num_joints
    validate(config, n)
    K1 = np.asarray(config.K1, float)
    c = config.controller
    is_ft = isinstance(c, AdaptiveFiniteTime)
    K2 = np.asarray(c.K2 if is_ft else [], float)
    gamma = c.adaptation_gain if is_ft else None
    source, note = "config", ""
    if K1.size == 0 or (is_ft and (K2.size == 0 or gamma is None)):
        if (
            is_ft
            and robot.model.name != "baxter"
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


@dataclasses.dataclass(frozen=True)
class FlatSettings:
    """The FT run's settings under the first layout's flat names, resolved for
    the config's robot (for scripts that drive the blocks themselves).

    Attributes: K1, K2 (N), adaptation_gain, lambda_, robust_term,
    boundary_layer, leakage, discretization, forgetting, initial_information,
    estimator_time_step, time_step; see the tagged configs.
    """

    K1: list
    K2: list
    adaptation_gain: float
    lambda_: float
    robust_term: str
    boundary_layer: float
    leakage: str
    discretization: str
    forgetting: float
    initial_information: float
    estimator_time_step: float
    time_step: float


def flat_settings(config: DynamicExperimentConfig) -> FlatSettings:
    """The FT settings of ``config`` (its FT controller and FT estimator, or
    their defaults when it runs others), with the gains resolved."""
    c = config.controller
    ft_config = (
        config
        if isinstance(c, AdaptiveFiniteTime)
        else dataclasses.replace(config, controller=AdaptiveFiniteTime())
    )
    gains = resolve_gains(ft_config, robot_of(config))
    ft = ft_config.controller
    e = config.estimator
    e = e if isinstance(e, DynamicFiniteTime) else DynamicFiniteTime()
    return FlatSettings(
        K1=gains.K1.tolist(),
        K2=gains.K2.tolist(),
        adaptation_gain=gains.adaptation_gain,
        lambda_=config.lambda_,
        robust_term=ft.robust_term,
        boundary_layer=ft.boundary_layer,
        leakage=ft.leakage,
        discretization=ft.discretization,
        forgetting=e.forgetting,
        initial_information=e.initial_information,
        estimator_time_step=e.time_step,
        time_step=config.time_step,
    )


@dataclasses.dataclass
class DynamicParts:
    """The subsystems, loggers and numerics of a built dynamic diagram.

    ``parts["name"]`` also works (the first layout returned a dict).
    """

    plant: MultibodyPlant
    instance: object
    source: FourierTrajectorySource
    controller: object
    estimator: object | None
    saturation: Saturation | None
    robot: ExperimentRobot
    regressor: object
    base: object
    phi: np.ndarray
    phi_r: np.ndarray
    excitation: FourierExcitation
    effort_limits: np.ndarray
    numerics_plant: MultibodyPlant
    gains: Gains
    state_log: object
    desired_log: object
    actuation_log: object
    parameter_log: object | None
    estimate_log: object | None
    excitation_log: object | None
    status_port: object | None

    def __getitem__(self, key: str):
        return getattr(self, key)


def make_dynamic_diagram(
    config: DynamicExperimentConfig, meshcat=None
) -> tuple[Diagram, DynamicParts]:
    """Builds the experiment's diagram; returns (diagram, parts).

    Args:
        config: the settings (validated here against the robot).
        meshcat: optional pydrake.geometry.Meshcat; the plant is then
            registered with a SceneGraph and shown.
    """
    robot = robot_of(config)
    gains = resolve_gains(config, robot)
    model = robot.model
    regressor = model.regressor
    base = robot.base if config.model_reduction else None
    h = config.time_step
    excitation = FourierExcitation.load(excitation_path(config))
    n = robot.num_joints
    if excitation.num_joints != n:
        raise ValueError(
            f"excitation_file {excitation_path(config)} has {excitation.num_joints} "
            f"joints, robot {model.name} has {n}; write one with "
            f"`drakeft design-excitation --robot {model.name} --out FILE.yaml`"
        )

    builder = DiagramBuilder()
    if meshcat is None:
        plant = builder.AddNamedSystem("plant", MultibodyPlant(0.0))
        instance = model.add_to(plant)
        plant.Finalize()
    else:
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
        instance = model.add_to(plant)
        plant.Finalize()
        add_meshcat_visualizer(builder, scene_graph, meshcat)
    state = plant.get_state_output_port(instance)
    acceleration = plant.get_generalized_acceleration_output_port(instance)

    source = builder.AddNamedSystem("excitation", FourierTrajectorySource(excitation))
    context = DynamicBlockContext(
        regressor=regressor,
        base=base,
        K1=gains.K1,
        K2=gains.K2,
        adaptation_gain=gains.adaptation_gain,
        pid_gains=(gains.kp, gains.ki, gains.kd),
        lambda_=config.lambda_,
        time_step=h,
    )
    controller, entry = add_controller(builder, config.controller, context)

    effort = np.asarray(model.effort_limit, float)
    if config.saturate:
        saturation = builder.AddNamedSystem("saturation", Saturation(-effort, effort))
        builder.Connect(
            controller.get_output_port_actuation(), saturation.get_input_port()
        )
        applied = saturation.get_output_port()
    else:
        saturation = None
        applied = controller.get_output_port_actuation()
    builder.Connect(applied, plant.get_actuation_input_port(instance))
    builder.Connect(state, controller.get_input_port_estimated_state())
    builder.Connect(
        source.get_output_port_desired_state(),
        controller.get_input_port_desired_state(),
    )
    builder.Connect(
        source.get_output_port_desired_acceleration(),
        controller.get_input_port_desired_acceleration(),
    )

    estimator = None
    est = None
    if not isinstance(config.estimator, NoEstimator):
        est = add_estimator(
            builder,
            config.estimator,
            context,
            dict(state=state, acceleration=acceleration, applied=applied),
        )
        estimator = est.system
    if entry.reads == "parameter_target":
        builder.Connect(est.estimated_parameters, controller.get_input_port_estimator())
    elif entry.reads == "information":
        if est.information is None:
            raise ValueError(
                f"controller {controller_kind(config)} needs an estimator with an "
                f"information matrix; {type(config.estimator).__name__} has none"
            )
        builder.Connect(est.information(builder), controller.get_input_port_estimator())

    lp = config.log_period
    diagram_parts = dict(
        plant=plant,
        instance=instance,
        source=source,
        controller=controller,
        estimator=estimator,
        saturation=saturation,
        robot=robot,
        regressor=regressor,
        base=robot.base,
        phi=robot.phi,
        phi_r=robot.phi_r,
        excitation=excitation,
        effort_limits=effort,
        numerics_plant=model.plant,
        gains=gains,
        state_log=LogVectorOutput(state, builder, lp),
        desired_log=LogVectorOutput(
            source.get_output_port_desired_state(), builder, lp
        ),
        actuation_log=LogVectorOutput(
            controller.get_output_port_actuation(), builder, h
        ),
        parameter_log=(
            LogVectorOutput(
                controller.get_output_port_estimated_parameters(), builder, lp
            )
            if controller.num_parameters
            else None
        ),
        estimate_log=None,
        excitation_log=None,
        status_port=None,
    )
    if est is not None:
        diagram_parts["estimate_log"] = LogVectorOutput(
            est.estimated_parameters, builder, lp
        )
        diagram_parts["excitation_log"] = LogVectorOutput(
            est.excitation, builder, max(lp, 0.1)
        )
        diagram_parts["status_port"] = est.status
    diagram = builder.Build()
    diagram.set_name(f"dynamic_{controller_kind(config)}")
    return diagram, DynamicParts(**diagram_parts)
