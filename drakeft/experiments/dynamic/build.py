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
    resolved_regressor,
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
    "JointTerms",
    "joint_terms",
    "make_dynamic_diagram",
    "reads_acceleration",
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
    """

    model: object
    base: object
    phi: np.ndarray
    phi_r: np.ndarray
    selection: np.ndarray | None
    coulomb: np.ndarray | None


_JOINT_TERMS_CACHE: dict = {}


def joint_terms(config: DynamicExperimentConfig, robot: ExperimentRobot) -> JointTerms:
    """The estimator's model of ``config``'s friction and armature (cached)."""
    from drakeft.dynamics import BaseParameters, DynamicRegressor, JointModel

    n = robot.num_joints
    f = config.friction
    fv = np.asarray(f.viscous, float) if len(f.viscous) else np.zeros(n)
    fc = np.asarray(f.coulomb, float) if len(f.coulomb) else np.zeros(n)
    ia = np.asarray(config.armature, float) if len(config.armature) else np.zeros(n)
    on = dict(viscous=bool(fv.any()), coulomb=bool(fc.any()), armature=bool(ia.any()))
    if not any(on.values()):
        return JointTerms(None, None, robot.phi, robot.phi_r, None, None)
    key = (
        robot_key(robot.model.config),
        tuple(sorted(on.items())),
        float(f.coulomb_velocity),
        config.base_samples,
        config.base_seed,
        config.model_reduction,
    )
    if key not in _JOINT_TERMS_CACHE:
        jm = JointModel(**on, coulomb_velocity=f.coulomb_velocity)
        model = DynamicRegressor(robot.model.regressor, jm)
        base = (
            BaseParameters.from_regressor(
                model, num_samples=config.base_samples, seed=config.base_seed
            )
            if config.model_reduction
            else None
        )
        _JOINT_TERMS_CACHE[key] = (model, base)
    model, base = _JOINT_TERMS_CACHE[key]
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
        model, base, phi, phi_r, selection, fc.copy() if on["coulomb"] else None
    )


def reads_acceleration(diagram: Diagram) -> bool:
    """True iff an input port of ``diagram`` is connected to a plant's
    generalized_acceleration output (read from the diagram's connections)."""
    for (_, _), (system, index) in diagram.connection_map().items():
        if "generalized_acceleration" in system.get_output_port(index).get_name():
            return True
    return False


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
    from drakeft.experiments.dynamic.auto import resolve_auto_settings

    gains = resolve_gains(ft_config, robot_of(config))
    ft = ft_config.controller
    if not isinstance(config.estimator, DynamicFiniteTime):
        config = dataclasses.replace(config, estimator=DynamicFiniteTime())
    e = resolve_auto_settings(config)[0].estimator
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
    joint_terms: JointTerms | None = None
    sensors: object | None = None
    estimator_log: object | None = None
    sample_logs: tuple | None = None
    estimator_time_step: float = 0.0
    feedforward: object | None = None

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
    from drakeft.experiments.dynamic.auto import resolve_auto_settings

    config, _ = resolve_auto_settings(config)  # unset estimator fields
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

    terms = joint_terms(config, robot)
    builder = DiagramBuilder()
    if meshcat is None:
        plant = builder.AddNamedSystem("plant", MultibodyPlant(0.0))
        instance = model.add_to(plant)
        _set_joint_terms(plant, model, config)
        plant.Finalize()
    else:
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
        instance = model.add_to(plant)
        _set_joint_terms(plant, model, config)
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
        true_parameters=robot.phi,
    )
    controller, entry = add_controller(builder, config.controller, context)
    command = controller.get_output_port_actuation()
    feedforward = add_joint_term_feedforward(builder, config, terms, entry, command)
    if feedforward is not None:
        command = feedforward[1]
        feedforward = feedforward[0]

    effort = np.asarray(model.effort_limit, float)
    if config.saturate:
        saturation = builder.AddNamedSystem("saturation", Saturation(-effort, effort))
        builder.Connect(command, saturation.get_input_port())
        applied = saturation.get_output_port()
    else:
        saturation = None
        applied = command
    if terms.coulomb is not None:
        from drakeft.systems.friction import CoulombFriction

        velocity_start = plant.num_positions(instance)
        coulomb = builder.AddNamedSystem(
            "coulomb_friction",
            CoulombFriction(
                terms.coulomb,
                config.friction.coulomb_velocity,
                num_positions=plant.num_positions(instance),
                num_velocities=plant.num_velocities(instance),
            ),
        )
        del velocity_start
        builder.Connect(applied, coulomb.get_input_port_actuation())
        builder.Connect(state, coulomb.get_input_port_estimated_state())
        builder.Connect(
            coulomb.get_output_port_actuation(),
            plant.get_actuation_input_port(instance),
        )
    else:
        builder.Connect(applied, plant.get_actuation_input_port(instance))
    # What the controller and the estimator read: the plant's exact signals, or
    # the sensor models' (encoders, velocity estimate, torque noise, delay).
    # The estimator reads the estimator_* signals (for a lag-free velocity:
    # q, qdot and the torque, delayed to the window's centre).
    measured = None
    measured_torque = applied
    plant_state = state
    controller_state = state
    if not config.sensors.is_ideal():
        from drakeft.systems.sensors import add_sensors

        measured = add_sensors(
            builder,
            plant,
            config.sensors,
            h,
            torque_port=applied,
            measure_state=config.controller_sensors,
        )
        controller_state = measured.state
        state = measured.estimator_state
        measured_torque = measured.estimator_torque
    for block in (controller, feedforward):
        if block is None:
            continue
        builder.Connect(
            controller_state if config.controller_sensors else plant_state,
            block.get_input_port_estimated_state(),
        )
        builder.Connect(
            source.get_output_port_desired_state(),
            block.get_input_port_desired_state(),
        )
        builder.Connect(
            source.get_output_port_desired_acceleration(),
            block.get_input_port_desired_acceleration(),
        )

    estimator = None
    est = None
    target = None
    if not isinstance(config.estimator, NoEstimator):
        e = config.estimator
        if resolved_regressor(config) != e.regressor:
            e = dataclasses.replace(e, regressor=resolved_regressor(config))
        if terms.model is not None:
            if e.regressor == "fused":
                e = dataclasses.replace(e, regressor="acceleration")
            context = dataclasses.replace(
                context, estimator_regressor=terms.model, estimator_base=terms.base
            )
        est = add_estimator(
            builder,
            e,
            context,
            dict(state=state, acceleration=acceleration, applied=measured_torque),
        )
        estimator = est.system
        target = est.estimated_parameters
        if feedforward is not None:
            builder.Connect(target, feedforward.get_input_port_estimator())
        if terms.selection is not None:
            from pydrake.systems.primitives import MatrixGain

            gain = builder.AddNamedSystem(
                "target_selection", MatrixGain(terms.selection)
            )
            builder.Connect(target, gain.get_input_port())
            target = gain.get_output_port()
    if entry.reads == "parameter_target":
        builder.Connect(target, controller.get_input_port_estimator())
    elif entry.reads == "information":
        if terms.selection is not None:
            raise ValueError(
                f"controller {controller_kind(config)} reads the estimator's "
                "information matrix, which has the joint-term columns too; run it "
                "without friction and armature"
            )
        if est.information is None:
            raise ValueError(
                f"controller {controller_kind(config)} needs an estimator with an "
                f"information matrix; {type(config.estimator).__name__} has none"
            )
        builder.Connect(est.information(builder), controller.get_input_port_estimator())
    if entry.wire is not None:
        if terms.model is not None:
            raise ValueError(
                f"controller {controller_kind(config)} identifies the inertial "
                "base parameters only; run it without friction and armature"
            )
        ports = dict(state=state, acceleration=acceleration, applied=measured_torque)
        entry.wire(builder, controller, config.controller, context, ports)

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
        # The controller's truth: with joint terms, its base parameters are the
        # selected entries of the estimator's (a combined one may carry an
        # armature term, e.g. "... + Ia(left_s0)": its Slotine-Li value).
        phi_r=(
            robot.phi_r
            if terms.selection is None or not config.model_reduction
            else terms.selection @ terms.phi_r
        ),
        excitation=excitation,
        effort_limits=effort,
        numerics_plant=model.plant,
        gains=gains,
        state_log=LogVectorOutput(plant_state, builder, lp),
        desired_log=LogVectorOutput(
            source.get_output_port_desired_state(), builder, lp
        ),
        actuation_log=LogVectorOutput(command, builder, h),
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
    diagram_parts["joint_terms"] = terms
    diagram_parts["feedforward"] = feedforward
    diagram_parts["sensors"] = measured
    if est is not None:
        diagram_parts["estimate_log"] = LogVectorOutput(target, builder, lp)
        if terms.selection is not None:
            diagram_parts["estimator_log"] = LogVectorOutput(
                est.estimated_parameters, builder, lp
            )
        diagram_parts["sample_logs"] = _sample_logs(builder, estimator)
        diagram_parts["estimator_time_step"] = float(config.estimator.time_step)
        diagram_parts["excitation_log"] = LogVectorOutput(
            est.excitation, builder, max(lp, 0.1)
        )
        diagram_parts["status_port"] = est.status
    diagram = builder.Build()
    diagram.set_name(f"dynamic_{controller_kind(config)}")
    return diagram, DynamicParts(**diagram_parts)


def add_joint_term_feedforward(builder, config, terms: JointTerms, entry, command):
    """(JointTermFeedforward, the summed command port), or None.

    Added when the estimator's model has joint-term parameters (friction,
    armature) of its own, the controller reads the estimator's estimate
    (``reads == "parameter_target"``) and does not opt out
    (``controller.compensate_joint_terms``). Its estimator input is connected
    once the estimator is built; its other inputs with the controller's."""
    if (
        terms.model is None
        or entry.reads != "parameter_target"
        or isinstance(config.estimator, NoEstimator)
        or not getattr(config.controller, "compensate_joint_terms", False)
    ):
        return None
    from pydrake.systems.primitives import Adder

    from drakeft.systems.controllers import JointTermFeedforward

    block = JointTermFeedforward(
        terms.model,
        terms.base,
        lambda_=config.lambda_,
        time_step=config.time_step,
    )
    if not block.law.parameter_names:
        return None
    block = builder.AddNamedSystem("joint_term_feedforward", block)
    n = block.law.num_joints
    adder = builder.AddNamedSystem("command", Adder(2, n))
    builder.Connect(command, adder.get_input_port(0))
    builder.Connect(block.get_output_port_actuation(), adder.get_input_port(1))
    return block, adder.get_output_port()


def _set_joint_terms(plant, model, config: DynamicExperimentConfig) -> None:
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


def _sample_logs(builder: DiagramBuilder, estimator) -> tuple | None:
    """Logs of exactly the (S, y) samples the estimator reads, for the offline
    least-squares floor: a ZeroOrderHold at the estimator's period samples its
    regressor and torque inputs at the instants of its updates (the pre-update
    values, as the estimator reads them), and a logger at the same period
    records the held sample. None for a fused estimator (no such inputs)."""
    from pydrake.systems.primitives import ZeroOrderHold

    if not hasattr(estimator, "get_input_port_regressor"):
        return None
    period = estimator.time_step
    logs = []
    for port in (
        estimator.get_input_port_regressor(),
        estimator.get_input_port_torque(),
    ):
        source = _source_of(builder, port)
        zoh = builder.AddSystem(ZeroOrderHold(period, port.size()))
        builder.Connect(source, zoh.get_input_port())
        logs.append(LogVectorOutput(zoh.get_output_port(), builder, period))
    return tuple(logs)


def _source_of(builder: DiagramBuilder, input_port):
    for (sys_in, index), (sys_out, out) in builder.connection_map().items():
        if sys_in is input_port.get_system() and index == input_port.get_index():
            return sys_out.get_output_port(out)
    raise ValueError(f"input port {input_port.get_name()} is not connected")
