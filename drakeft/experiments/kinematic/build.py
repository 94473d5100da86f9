"""``make_kinematic_diagram(config)``: the kinematic-estimation diagram (DESIGN.md).

    IntervalExcitationSource --desired_state, desired_acceleration-->
        InverseDynamicsController --generalized force--> MultibodyPlant (robot)
    plant state [--> sensors] --> KinematicFilter (it evaluates the chain's
        W_a = [W, x0] itself, as KinematicRegressor does)
    plant state [--> sensors] --> KinematicRegressor (its outputs for inspection;
        --position_regressor--> the position form's estimator)
    plant state --> EndEffectorPositionSensor (+ RandomSource noise) --> KinematicFilter
    KinematicFilter --filtered_regressor, filtered_velocity--> estimator

(the position form's estimator takes the filter's two inputs itself). With a
non-ideal ``sensors:`` block, ``drakeft.systems.sensors.add_sensors`` (encoder
quantization, velocity estimate, delay) sits between the plant state and the
KinematicRegressor; the end-effector sensor reads the plant's exact state, and
so does the controller unless ``controller_sensors``.

The robot comes from ``config.robot``; the chain (its kinematic regressor) is
Baxter's DH model (the paper's lengths) or, on any other arm, the joint-frame
regressor of its URDF (``drakeft.kinematics.JointFrameChain``). Any object with
the DHChain interface can be passed instead. Blocks read the robot's joint
slice through its model-instance ports.

Layer: builders.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.controllers import InverseDynamicsController
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource

from drakeft import models
from drakeft.experiments.kinematic.config import (
    PAPER_INITIAL_ESTIMATE,
    KinematicExperimentConfig,
)
from drakeft.experiments.registry import add_kinematic_estimator
from drakeft.experiments.robot import RobotConfig, load_robot, robot_key
from drakeft.kinematics import BAXTER_DH
from drakeft.systems.kinematic import KinematicFilter, KinematicRegressor
from drakeft.systems.sensors import (
    EndEffectorPositionSensor,
    add_position_noise,
    add_sensors,
)
from drakeft.systems.trajectories import (
    PAPER_INTERVAL_EXCITATION,
    IntervalExcitationSource,
    interval_excitation_trajectory,
)
from drakeft.visualization import add_meshcat_visualizer

__all__ = [
    "chain_frames",
    "kinematic_chain",
    "make_kinematic_diagram",
    "resolve_config",
    "resolve_estimator",
    "unidentifiable",
]

_CHAINS: dict = {}


def _is_baxter(robot: RobotConfig) -> bool:
    return load_robot(robot).name == "baxter"


def kinematic_chain(robot: RobotConfig):
    """The robot's kinematic regressor (cached): BAXTER_DH for Baxter (the paper's
    DH lengths), else the URDF's JointFrameChain from its base to its end effector."""
    if _is_baxter(robot):
        return BAXTER_DH
    key = robot_key(robot)
    if key not in _CHAINS:
        from drakeft.kinematics import JointFrameChain

        model = load_robot(robot)
        _CHAINS[key] = JointFrameChain(
            model.plant, model.base_frame, model.end_effector
        )
    return _CHAINS[key]


def chain_frames(chain, model) -> tuple[str, str]:
    """(frame 0, frame E) in which the chain's position is measured."""
    if chain is BAXTER_DH:
        return models.DH_FRAME_0, models.END_EFFECTOR
    frame_0 = getattr(chain, "base_frame_name", None) or model.base_frame
    frame_E = getattr(chain, "end_effector_frame_name", None) or model.end_effector
    return frame_0, frame_E


_UNIDENTIFIABLE: dict = {}


def _velocity_unidentifiable(chain) -> tuple[str, ...]:
    from drakeft.kinematics import velocity_unidentifiable

    key = id(chain)
    if key not in _UNIDENTIFIABLE:
        _UNIDENTIFIABLE[key] = (chain, velocity_unidentifiable(chain))
    return _UNIDENTIFIABLE[key][1]


def unidentifiable(estimator: str, chain) -> tuple[str, ...]:
    """The parameters of ``chain`` that ``estimator`` cannot identify: those
    no velocity sees (drakeft.kinematics.velocity_unidentifiable) for an
    estimator of the filtered form, none for the position form."""
    from drakeft.experiments.registry import KINEMATIC_ESTIMATORS

    form = KINEMATIC_ESTIMATORS[estimator][1]
    return _velocity_unidentifiable(chain) if form == "filtered" else ()


def resolve_estimator(
    config: KinematicExperimentConfig, chain
) -> tuple[KinematicExperimentConfig, dict]:
    """(config with its estimator chosen, auto_settings).

    An empty ``estimator`` becomes "ft" when the filtered form identifies
    every parameter of ``chain`` (Baxter), else "position"; auto_settings is
    {"estimator": {"value", "reason"}} then, {} when the field was set."""
    if config.estimator:
        return config, {}
    hidden = _velocity_unidentifiable(chain)
    if not hidden:
        value = "ft"
        reason = "the filtered form identifies every parameter of the chain"
    else:
        value = "position"
        reason = (
            "the filtered (velocity) form cannot identify "
            + ", ".join(hidden)
            + "; the position form identifies them"
        )
    auto = {"estimator": {"value": value, "reason": reason}}
    return dataclasses.replace(config, estimator=value), auto


def resolve_config(
    config: KinematicExperimentConfig, chain
) -> KinematicExperimentConfig:
    """``config`` with its empty arm-dependent fields filled in (see the fields'
    docs), validated against the robot and the chain."""
    model = load_robot(config.robot)
    n = int(model.num_joints)
    config.validate(n, chain.num_parameters)
    config, _ = resolve_estimator(config, chain)
    baxter = _is_baxter(config.robot)
    traj = config.trajectory
    lower = np.asarray(model.position_lower, float)
    upper = np.asarray(model.position_upper, float)
    span = np.where(np.isfinite(upper - lower), upper - lower, 2 * np.pi)
    ready = np.asarray(model.q_ready, float)
    room = np.minimum(ready - lower, upper - ready) - 0.05 * span
    generic = dict(
        amplitude=np.maximum(
            0.0, np.minimum.reduce([np.ones(n), 0.2 * span, room])
        ).tolist(),
        phase=[2.0 * i / n for i in range(n)],
        offset=ready.tolist(),
    )
    filled = {}
    for name in ("amplitude", "phase", "offset"):
        value = getattr(traj, name)
        if not value:
            value = list(PAPER_INTERVAL_EXCITATION[name]) if baxter else generic[name]
        filled[name] = list(value)
    initial = config.initial_estimate
    if not initial:
        initial = (
            list(PAPER_INITIAL_ESTIMATE)
            if chain is BAXTER_DH
            else (np.asarray(chain.theta, float) + 0.05).tolist()
        )
    return dataclasses.replace(
        config,
        trajectory=dataclasses.replace(traj, **filled),
        initial_estimate=list(initial),
        kp=list(config.kp) or [100.0] * n,
        kd=list(config.kd) or [20.0] * n,
        ki=list(config.ki) or [0.0] * n,
    )


def make_kinematic_diagram(
    config: KinematicExperimentConfig, chain=None, meshcat=None
) -> tuple[Diagram, dict]:
    """Builds the kinematic-estimation diagram of ``config``.

    With a ``meshcat`` (pydrake.geometry.Meshcat), the plant is registered with a
    SceneGraph and a MeshcatVisualizer shows the arm.

    Returns:
        (diagram, handles): handles holds the subsystems ("plant", "controller",
        "sensor", "regressor", "filter", "estimator", "sensors": the
        MeasuredSignals of add_sensors or None if ideal), the exact reference
        "source" (an IntervalExcitationSource, in the diagram only if
        reference_knot_spacing = 0), and the
        loggers ("log_state", "log_desired", "log_estimate", "log_excitation",
        "log_residual", "log_information", "log_disturbance" if noisy,
        "log_rejected"), the resolved config ("config") and the chain ("chain").

    Args:
        config: the settings; fields left empty take the robot's values.
        chain: the kinematic regressor (DHChain interface: position_regressor(q)
            -> (W, x0), num_parameters, parameter_names, theta); default: the
            robot's (:func:`kinematic_chain`).
    """
    model = load_robot(config.robot)
    if chain is None:
        chain = kinematic_chain(config.robot)
    config = resolve_config(config, chain)
    frame_0, frame_E = chain_frames(chain, model)
    builder = DiagramBuilder()
    if meshcat is None:
        plant = builder.AddNamedSystem("plant", MultibodyPlant(config.plant_time_step))
    else:
        plant, scene_graph = AddMultibodyPlantSceneGraph(
            builder, time_step=config.plant_time_step
        )
    instance = model.add_to(plant)
    if not config.enforce_joint_limits:
        for index in plant.GetJointIndices(instance):
            joint = plant.get_mutable_joint(index)
            if joint.num_positions() == 1:
                joint.set_position_limits([-np.inf], [np.inf])
    plant.Finalize()
    if meshcat is not None:
        add_meshcat_visualizer(builder, scene_graph, meshcat)
    # The paper's "internal position controller": inverse dynamics on the model.
    controller_plant = model.make_plant()
    traj = config.trajectory
    source = IntervalExcitationSource(
        traj.amplitude,
        traj.phase,
        traj.offset,
        traj.frequency,
        [tuple(i) for i in traj.moving_intervals],
    )
    controller = builder.AddNamedSystem(
        "controller",
        InverseDynamicsController(
            controller_plant,
            np.asarray(config.kp, float),
            np.asarray(config.ki, float),
            np.asarray(config.kd, float),
            True,
        ),
    )
    if config.reference_knot_spacing > 0:
        # Drake's C++ TrajectorySource: no Python call per step.
        spline = interval_excitation_trajectory(
            source, config.duration, config.reference_knot_spacing
        )
        reference = builder.AddNamedSystem(
            "reference", TrajectorySource(spline, output_derivative_order=1)
        )
        reference_acceleration = builder.AddNamedSystem(
            "reference_acceleration", TrajectorySource(spline.derivative(2))
        )
        desired_state = reference.get_output_port()
        desired_acceleration = reference_acceleration.get_output_port()
    else:
        builder.AddNamedSystem("reference", source)
        desired_state = source.get_output_port_desired_state()
        desired_acceleration = source.get_output_port_desired_acceleration()
    state = plant.get_state_output_port(instance)
    builder.Connect(desired_state, controller.get_input_port_desired_state())
    builder.Connect(
        desired_acceleration, controller.get_input_port_desired_acceleration()
    )
    builder.Connect(
        controller.get_output_port_control(), plant.get_actuation_input_port(instance)
    )

    sensor = builder.AddNamedSystem(
        "sensor",
        EndEffectorPositionSensor(plant, frame_0, frame_E, model_instance=instance),
    )
    builder.Connect(state, sensor.get_input_port_state())
    measured = sensor.get_output_port_position()
    handles: dict = {}
    if config.noise_sigma > 0:
        measured, disturbance = add_position_noise(
            builder, measured, config.noise_sigma, config.noise_sample_period
        )
        handles["log_disturbance"] = LogVectorOutput(
            disturbance, builder, config.log_period
        )

    # The joint state the estimation reads: the plant's (ideal sensors, the
    # paper) or the sensor models' (config.sensors).
    sensors = None
    measured_state = state
    if not config.sensors.is_ideal():
        sensors = add_sensors(
            builder, plant, config.sensors, config.time_step, model_instance=instance
        )
        measured_state = sensors.state
    builder.Connect(
        measured_state if config.controller_sensors else state,
        controller.get_input_port_estimated_state(),
    )
    h = chain.num_parameters
    regressor = builder.AddNamedSystem("regressor", KinematicRegressor(chain))
    builder.Connect(measured_state, regressor.get_input_port_estimated_state())
    estimator, form = add_kinematic_estimator(builder, config, h)
    if form == "filtered":
        # The paper's velocity form: [W, x0] and x through one consistent filter.
        # The filter evaluates W_a of the chain itself (the regressor's numbers,
        # one Python port evaluation per step less); the regressor stays in the
        # diagram for its outputs.
        filt = builder.AddNamedSystem(
            "filter",
            KinematicFilter(
                h, config.filter_time_constant, config.time_step, chain=chain
            ),
        )
        builder.Connect(measured_state, filt.get_input_port_estimated_state())
        builder.Connect(measured, filt.get_input_port_measured_position())
        builder.Connect(
            filt.get_output_port_filtered_regressor(),
            estimator.get_input_port_filtered_regressor(),
        )
        builder.Connect(
            filt.get_output_port_filtered_velocity(),
            estimator.get_input_port_filtered_velocity(),
        )
    else:
        # The position form: the estimator reads [W, x0] and x directly.
        filt = None
        builder.Connect(
            regressor.get_output_port_position_regressor(),
            estimator.get_input_port_position_regressor(),
        )
        builder.Connect(measured, estimator.get_input_port_measured_position())

    lp = config.log_period
    # The samples the estimator reads (q through the regressor, the measured
    # x), held by ZeroOrderHolds at its period and logged: the offline
    # least-squares floor on the same data (batch_ls_final_abs_error).
    from pydrake.systems.primitives import ZeroOrderHold

    for name, port in (
        ("log_sampled_state", measured_state),
        ("log_sampled_position", measured),
    ):
        zoh = builder.AddNamedSystem(
            name.replace("log_", "zoh_"), ZeroOrderHold(config.time_step, port.size())
        )
        builder.Connect(port, zoh.get_input_port())
        handles[name] = LogVectorOutput(
            zoh.get_output_port(), builder, config.time_step
        )
    handles.update(
        config=config,
        chain=chain,
        robot=model,
        instance=instance,
        plant=plant,
        controller_plant=controller_plant,
        source=source,
        controller=controller,
        sensor=sensor,
        sensors=sensors,
        regressor=regressor,
        filter=filt,
        estimator=estimator,
        log_state=LogVectorOutput(state, builder, lp),
        log_desired=LogVectorOutput(desired_state, builder, lp),
        # Every step: the metrics (time to 1 mm, monotonicity) need full rate.
        log_estimate=LogVectorOutput(
            estimator.get_output_port_estimated_parameters(), builder, config.time_step
        ),
        log_excitation=LogVectorOutput(
            estimator.get_output_port_excitation(), builder, lp
        ),
        log_residual=LogVectorOutput(
            estimator.get_output_port_residual_norm(), builder, lp
        ),
        log_information=LogVectorOutput(
            estimator.get_output_port_information(), builder, lp
        ),
        log_rejected=LogVectorOutput(
            estimator.get_output_port_rejected_count(), builder, lp
        ),
    )
    diagram = builder.Build()
    diagram.set_name("kinematic_estimation")
    return diagram, handles
