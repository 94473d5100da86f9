"""``make_dynamic_diagram(config)``: the dynamic experiment's Drake diagram.

    FourierTrajectorySource --desired_state, desired_acceleration--> controller
    controller --actuation--> Saturation (effort limits) --> plant (continuous)
    plant state -----------------------------------------------> controller
    plant state, generalized_acceleration, saturated torque --> estimator
    estimator --parameter target Q B_c (or information)-------> controller

The controller and the estimator are chosen by their config dataclasses through
``drakeft.experiments.registry`` and wired by
``drakeft.experiments.dynamic.wiring`` (shared with ``drakeft drive``). Every
block reads the robot's joint slice of the plant through the robot's
model-instance ports (``get_state_output_port(instance)``, ...), so the plant
may hold other models.

Layer: builders.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, Saturation

from drakeft.excitation import FourierExcitation
from drakeft.experiments.dynamic.config import (
    DynamicExperimentConfig,
    controller_kind,
    excitation_path,
)
from drakeft.experiments.dynamic.flat import FlatSettings, flat_settings
from drakeft.experiments.dynamic.gains import Gains, resolve_gains, robot_of
from drakeft.experiments.dynamic.joint_terms import (
    JointTerms,
    joint_terms,
    set_plant_joint_terms,
)
from drakeft.experiments.dynamic.wiring import (
    add_control,
    add_estimation,
    add_joint_term_feedforward,
    connect_references,
)
from drakeft.experiments.robot import ExperimentRobot
from drakeft.systems.excitation import FourierTrajectorySource
from drakeft.visualization import add_meshcat_visualizer

# The gains, the joint terms, the flat settings and the control wiring live in
# their own modules (gains, joint_terms, flat, wiring); their names stay
# importable from here.
__all__ = [
    "DynamicParts",
    "FlatSettings",
    "flat_settings",
    "Gains",
    "JointTerms",
    "add_joint_term_feedforward",
    "joint_terms",
    "make_dynamic_diagram",
    "reads_acceleration",
    "resolve_gains",
    "robot_of",
    "sample_logs",
    "set_plant_joint_terms",
]


def reads_acceleration(diagram: Diagram) -> bool:
    """True iff an input port of ``diagram`` is connected to a plant's
    generalized_acceleration output (read from the diagram's connections)."""
    for (_, _), (system, index) in diagram.connection_map().items():
        if "generalized_acceleration" in system.get_output_port(index).get_name():
            return True
    return False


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
        set_plant_joint_terms(plant, model, config)
        plant.Finalize()
    else:
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
        instance = model.add_to(plant)
        set_plant_joint_terms(plant, model, config)
        plant.Finalize()
        add_meshcat_visualizer(builder, scene_graph, meshcat)
    state = plant.get_state_output_port(instance)
    acceleration = plant.get_generalized_acceleration_output_port(instance)

    source = builder.AddNamedSystem("excitation", FourierTrajectorySource(excitation))
    wiring = add_control(builder, config, robot, gains, terms)
    controller, feedforward = wiring.controller, wiring.feedforward
    command = wiring.command

    effort = np.asarray(model.effort_limit, float)
    if config.saturate:
        saturation = builder.AddNamedSystem("saturation", Saturation(-effort, effort))
        builder.Connect(command, saturation.get_input_port())
        applied = saturation.get_output_port()
    else:
        saturation = None
        applied = command
    if terms.coulomb is not None or terms.stribeck is not None:
        from drakeft.systems.friction import CoulombFriction

        coulomb = builder.AddNamedSystem(
            "coulomb_friction",
            CoulombFriction(
                terms.coulomb if terms.coulomb is not None else np.zeros(n),
                config.friction.coulomb_velocity,
                num_positions=plant.num_positions(instance),
                num_velocities=plant.num_velocities(instance),
                stribeck=terms.stribeck,
            ),
        )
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
            model_instance=instance,
        )
        controller_state = measured.state
        state = measured.estimator_state
        measured_torque = measured.estimator_torque
    connect_references(
        builder,
        wiring,
        controller_state if config.controller_sensors else plant_state,
        source.get_output_port_desired_state(),
        source.get_output_port_desired_acceleration(),
    )
    ports = dict(state=state, acceleration=acceleration, applied=measured_torque)
    add_estimation(builder, wiring, config, terms, ports)
    est, target = wiring.estimator, wiring.target
    estimator = None if est is None else est.system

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
        diagram_parts["sample_logs"] = sample_logs(builder, estimator)
        diagram_parts["estimator_time_step"] = float(config.estimator.time_step)
        diagram_parts["excitation_log"] = LogVectorOutput(
            est.excitation, builder, max(lp, 0.1)
        )
        diagram_parts["status_port"] = est.status
    diagram = builder.Build()
    diagram.set_name(f"dynamic_{controller_kind(config)}")
    return diagram, DynamicParts(**diagram_parts)


def sample_logs(builder: DiagramBuilder, estimator) -> tuple | None:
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
