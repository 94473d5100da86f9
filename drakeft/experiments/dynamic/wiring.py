"""The dynamic experiment's control wiring, shared by ``drakeft run``
(:func:`drakeft.experiments.dynamic.build.make_dynamic_diagram`) and
``drakeft drive`` (:class:`drakeft.drive.loop.Drive`):

    controller (+ JointTermFeedforward) --actuation--> command
    state, desired_state, desired_acceleration --> controller (and feedforward)
    state, acceleration, applied torque --> estimator --(selection)--> controller

The caller supplies the signals (the plant's or the sensors', or a drive's
inputs) and connects the command; :func:`add_control` adds the controller,
:func:`connect_references` its inputs and :func:`add_estimation` the estimator
chain, in the order ``make_dynamic_diagram`` adds them.

Layer: builders.
"""

from __future__ import annotations

import dataclasses

from drakeft.experiments.dynamic.composite_settings import resolve_composite_settings
from drakeft.experiments.dynamic.config import (
    DynamicExperimentConfig,
    NoEstimator,
    controller_kind,
    resolved_regressor,
)
from drakeft.experiments.dynamic.joint_terms import JointTerms
from drakeft.experiments.dynamic.prior import (
    controller_prior,
    estimator_prior,
    prior_standard_parameters,
)
from drakeft.experiments.registry import (
    DynamicBlockContext,
    add_controller,
    add_estimator,
)

__all__ = [
    "ControlWiring",
    "InformationError",
    "add_control",
    "add_estimation",
    "add_joint_term_feedforward",
    "connect_references",
]


class InformationError(ValueError):
    """A controller that reads the estimator's information matrix, wired to an
    estimator without one (or with joint-term columns)."""


@dataclasses.dataclass
class ControlWiring:
    """The blocks :func:`add_control` and :func:`add_estimation` added.

    Attributes:
        context: the DynamicBlockContext the registry's builders read (with the
            estimator's own model once :func:`add_estimation` ran).
        controller: the controller system; entry: its registry entry.
        feedforward: the JointTermFeedforward, or None.
        command: the commanded torque (controller + feedforward) output port.
        estimator: the registry's EstimatorPorts, or None (no estimator).
        target: the controller's parameter target port (the estimator's
            estimate, after the joint-term selection), or None.
        controller_config: the controller's config with its unset fields
            chosen (composite_settings); None: ``config.controller``.
    """

    context: DynamicBlockContext
    controller: object
    entry: object
    feedforward: object | None
    command: object
    estimator: object | None = None
    target: object | None = None
    controller_config: object | None = None


def add_control(
    builder, config: DynamicExperimentConfig, robot, gains, terms: JointTerms
) -> ControlWiring:
    """Adds the config's controller and, with estimated joint terms, the
    JointTermFeedforward and their sum; nothing is connected to their inputs.

    With a ``prior``, the controller starts from it and the estimator from
    the same prior in its model's coordinates (with joint terms, its friction
    and armature too: drakeft.experiments.dynamic.prior); the controller's
    Phi_hat(0) is then the selection of the estimator's, as its target is, so
    an armature merged into an inertial base parameter is in both. A
    composite controller's unset forgetting and filter time constant are
    chosen from the declared signals (composite_settings)."""
    config, _ = resolve_composite_settings(config)
    phi0 = controller_prior(config, robot)
    phi0_e = estimator_prior(config, robot, terms)
    if phi0_e is not None and terms.selection is not None:
        phi0 = terms.selection @ phi0_e
    context = DynamicBlockContext(
        regressor=robot.model.regressor,
        base=robot.base if config.model_reduction else None,
        K1=gains.K1,
        K2=gains.K2,
        adaptation_gain=gains.adaptation_gain,
        pid_gains=(gains.kp, gains.ki, gains.kd),
        lambda_=config.lambda_,
        time_step=config.time_step,
        true_parameters=robot.phi,
        initial_parameters=phi0,
        estimator_initial_parameters=phi0_e,
        prior_parameters=prior_standard_parameters(config, robot),
        estimator_regressor=terms.model,
        estimator_base=terms.base,
    )
    controller, entry = add_controller(builder, config.controller, context)
    command = controller.get_output_port_actuation()
    feedforward = add_joint_term_feedforward(builder, config, terms, entry, command)
    if feedforward is not None:
        feedforward, command = feedforward
    return ControlWiring(
        context,
        controller,
        entry,
        feedforward,
        command,
        controller_config=config.controller,
    )


def connect_references(
    builder, wiring: ControlWiring, state, desired_state, desired_acceleration
) -> None:
    """Connects the measured state and the reference to the controller and the
    feedforward."""
    for block in (wiring.controller, wiring.feedforward):
        if block is None:
            continue
        builder.Connect(state, block.get_input_port_estimated_state())
        builder.Connect(desired_state, block.get_input_port_desired_state())
        builder.Connect(
            desired_acceleration, block.get_input_port_desired_acceleration()
        )


def add_estimation(
    builder,
    wiring: ControlWiring,
    config: DynamicExperimentConfig,
    terms: JointTerms,
    ports: dict,
    on_estimate=None,
) -> None:
    """Adds the config's estimator on ``ports`` (state, acceleration, applied),
    the joint-term selection, and connects the controller's estimator input
    and its own measurement wiring (``entry.wire``). Sets ``wiring.estimator``
    and ``wiring.target``.

    Args:
        on_estimate: called with the estimator's estimate port (before the
            selection) once it exists, e.g. to export it.

    Raises:
        InformationError: the controller reads an information matrix the
            estimator does not have (or one with joint-term columns).
    """
    controller, entry = wiring.controller, wiring.entry
    est = None
    target = None
    if not isinstance(config.estimator, NoEstimator):
        e = config.estimator
        if resolved_regressor(config) != e.regressor:
            e = dataclasses.replace(e, regressor=resolved_regressor(config))
        if terms.model is not None:
            if e.regressor == "fused":
                e = dataclasses.replace(e, regressor="acceleration")
            wiring.context = dataclasses.replace(
                wiring.context,
                estimator_regressor=terms.model,
                estimator_base=terms.base,
            )
        context = wiring.context
        if entry.reads == "information":
            # Na2015's law needs B_c = U_c Phi: an estimator without the prior
            # (prior_estimate); the prior is in the law's own Phi_hat(0).
            context = dataclasses.replace(context, estimator_initial_parameters=None)
        est = add_estimator(builder, e, context, ports)
        target = est.estimated_parameters
        if on_estimate is not None:
            on_estimate(target)
        if wiring.feedforward is not None:
            builder.Connect(target, wiring.feedforward.get_input_port_estimator())
        if terms.selection is not None:
            from pydrake.systems.primitives import MatrixGain

            gain = builder.AddNamedSystem(
                "target_selection", MatrixGain(terms.selection)
            )
            builder.Connect(target, gain.get_input_port())
            target = gain.get_output_port()
    wiring.estimator = est
    wiring.target = target
    if entry.reads == "parameter_target":
        builder.Connect(target, controller.get_input_port_estimator())
    elif entry.reads == "information":
        if terms.selection is not None and controller.law.joint_terms is None:
            raise InformationError(
                f"controller {controller_kind(config)} reads the estimator's "
                "information matrix, which has the joint-term columns too; run it "
                "without friction and armature"
            )
        if est is None or est.information is None:
            raise InformationError(
                f"controller {controller_kind(config)} needs an estimator with an "
                f"information matrix; {type(config.estimator).__name__} has none"
            )
        builder.Connect(est.information(builder), controller.get_input_port_estimator())
    if entry.wire is not None:
        c = wiring.controller_config or config.controller
        entry.wire(builder, controller, c, wiring.context, ports)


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
