"""The drive's diagram: the controller, the estimator chain and the joint-term
selection that ``drakeft run`` builds from the same config (the shared wiring
of drakeft.experiments.dynamic.wiring), on four diagram inputs fed from each
status message instead of the plant, the sensors and the excitation source:

    estimated_state, measured_torque, desired_state, desired_acceleration
    --> controller (+ feedforward) --> actuation; estimator --> estimate

Layer: builders.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import PassThrough

from drakeft.drive.drivable import DriveError
from drakeft.drive.gains import drive_gains
from drakeft.drive.safety import FixedVector

__all__ = ["DriveDiagram", "build_drive_diagram", "new_simulator"]


@dataclasses.dataclass
class DriveDiagram:
    """A built drive diagram and what it was built from.

    Attributes:
        config: the config with its unset estimator fields resolved.
        auto_settings: the fields chosen (as ``drakeft run`` chooses them).
        robot, gains, terms: the ExperimentRobot, Gains and JointTerms.
        excitation: the FourierExcitation of the reference.
        controller: the controller system.
        diagram: the Diagram, with the inputs estimated_state, measured_torque,
            desired_state, desired_acceleration and the outputs actuation,
            estimate (the controller's parameters) and estimator_estimate.
        has_estimate: True iff there is an estimator.
        phi_r: the controller's true parameters (as drakeft run's phi_r);
        estimator_phi_r: the estimator's.
    """

    config: object
    auto_settings: dict
    robot: object
    gains: object
    terms: object
    excitation: object
    controller: object
    diagram: object
    has_estimate: bool
    phi_r: np.ndarray
    estimator_phi_r: np.ndarray

    @property
    def num_joints(self) -> int:
        return self.robot.num_joints


def _inputs(n: int) -> tuple:
    """(name, size) of the drive diagram's inputs."""
    return (
        ("estimated_state", 2 * n),
        ("measured_torque", n),
        ("desired_state", 2 * n),
        ("desired_acceleration", n),
    )


def build_drive_diagram(config) -> DriveDiagram:
    """The drive diagram of ``config`` (a drivable DynamicExperimentConfig);
    DriveError for a config it cannot wire."""
    from drakeft.excitation import FourierExcitation
    from drakeft.experiments.dynamic.auto import resolve_auto_settings
    from drakeft.experiments.dynamic.config import excitation_path
    from drakeft.experiments.dynamic.gains import robot_of
    from drakeft.experiments.dynamic.joint_terms import joint_terms
    from drakeft.experiments.dynamic.wiring import (
        InformationError,
        add_control,
        add_estimation,
        connect_references,
    )

    # The unset estimator fields, chosen as drakeft run chooses them.
    config, auto_settings = resolve_auto_settings(config)
    robot = robot_of(config)
    n = robot.num_joints
    excitation = FourierExcitation.load(excitation_path(config))
    if excitation.num_joints != n:
        raise DriveError(
            f"excitation_file {excitation_path(config)} has "
            f"{excitation.num_joints} joints, robot {robot.model.name} {n}"
        )
    # The config's gains, else the default rule derated for the driver's
    # loop delay (drakeft.drive.gains).
    gains = drive_gains(config, robot, config.time_step, excitation)
    terms = joint_terms(config, robot)
    builder = DiagramBuilder()
    inputs = {}
    for name, size in _inputs(n):
        block = builder.AddNamedSystem(name, PassThrough(size))
        builder.ExportInput(block.get_input_port(), name)
        inputs[name] = block.get_output_port()
    # The estimated friction and armature in the feedforward, as in drakeft run.
    wiring = add_control(builder, config, robot, gains, terms)
    connect_references(
        builder,
        wiring,
        inputs["estimated_state"],
        inputs["desired_state"],
        inputs["desired_acceleration"],
    )
    ports = dict(
        state=inputs["estimated_state"],
        acceleration=None,
        applied=inputs["measured_torque"],
    )
    try:
        add_estimation(
            builder,
            wiring,
            config,
            terms,
            ports,
            on_estimate=lambda port: builder.ExportOutput(port, "estimator_estimate"),
        )
    except InformationError:
        raise DriveError(
            "this controller reads the estimator's information matrix: "
            "drive it with an FT estimator and no friction or armature"
        ) from None
    builder.ExportOutput(wiring.command, "actuation")
    target = wiring.target
    if target is not None:
        builder.ExportOutput(target, "estimate")
    diagram = builder.Build()
    diagram.set_name("drive")
    # The controller's truth (as drakeft run's phi_r) and the estimator's.
    if terms.selection is None or not config.model_reduction:
        phi_r = np.asarray(robot.phi_r, float)
    else:
        phi_r = terms.selection @ terms.phi_r
    return DriveDiagram(
        config=config,
        auto_settings=auto_settings,
        robot=robot,
        gains=gains,
        terms=terms,
        excitation=excitation,
        controller=wiring.controller,
        diagram=diagram,
        has_estimate=target is not None,
        phi_r=phi_r,
        estimator_phi_r=np.asarray(terms.phi_r, float),
    )


def new_simulator(diagram, num_joints: int):
    """(Simulator, its context, {input name: FixedVector}) of a drive diagram,
    initialized."""
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    fixed = {
        name: FixedVector(diagram.GetInputPort(name), context, size)
        for name, size in _inputs(num_joints)
    }
    simulator.Initialize()
    return simulator, context, fixed
