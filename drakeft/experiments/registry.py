"""One registry of the blocks an experiment config can choose.

Every controller and estimator config dataclass (a tagged-union alternative of
``controller:`` / ``estimator:``) is registered here with the function that
builds its block (the dynamic experiment's in drakeft.experiments.dynamic.blocks,
which the package drakeft.experiments.dynamic imports; the kinematic built-ins
here). The builders call :func:`add_controller` and
:func:`add_estimator`, never an if/elif chain on names; a new controller or
estimator is one config dataclass (in the experiment's ``config``) plus one
``register_*`` call.

Dynamic experiment:

- an estimator adder returns :class:`EstimatorPorts`: its system and the output
  ports a controller may read (``parameter_target`` = Q B_c, size P;
  ``information`` = [vec U_c; B_c], size P^2 + P, built on demand);
- a controller entry says which of them it reads (``reads``), and the builder
  connects it: no controller-specific wiring.

Kinematic experiment: estimators are registered by name (``estimator: ft``)
with an adder that reads the experiment config.

Layer: builders.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

from pydrake.systems.framework import DiagramBuilder, LeafSystem, OutputPort

__all__ = [
    "KINEMATIC_ESTIMATORS",
    "ControllerEntry",
    "DynamicBlockContext",
    "EstimatorPorts",
    "add_controller",
    "add_estimator",
    "add_kinematic_estimator",
    "controller_entry",
    "kinematic_estimator_is_finite_time",
    "kinematic_estimators",
    "register_controller",
    "register_estimator",
    "register_kinematic_estimator",
    "wire_measurement",
]


@dataclasses.dataclass
class DynamicBlockContext:
    """What the dynamic adders read besides their own config.

    Attributes:
        regressor: the robot's InertialRegressor (numerics plant).
        base: BaseParameters, or None to work on all 10 N standard parameters.
        K1, K2: resolved damping and robust gains (N), see resolve_gains.
        adaptation_gain: resolved Gamma_d of the FT controller.
        pid_gains: (kp, ki, kd) resolved PID gains.
        lambda_: lambda of (25) (1/s).
        time_step: control period (s).
        estimator_regressor, estimator_base: the estimator's model when it is
            not ``regressor``/``base`` (a DynamicRegressor with joint terms:
            friction, armature); None: the same as the controller's.
        true_parameters: the robot model's own standard inertial parameters
            (10 N, link inertias about the body origins, in the body frames),
            for a nominal prior; None if not known.
        initial_parameters: the controller's Phi_hat(0) in its coordinates
            (the config's ``prior``); None: zeros (the paper).
        estimator_initial_parameters: the prior in the estimator model's
            coordinates (with joint terms: its friction and armature too;
            drakeft.experiments.dynamic.prior.estimator_prior), the initial
            estimate of the estimator and of a law on that model; None: zeros.
        prior_parameters: the ``prior`` robot's own standard parameters
            (10 N, before any model reduction), for a controller on
            physical parameters (NaturalAdaptive); None without a prior.
    """

    regressor: Any
    base: Any
    K1: Any
    K2: Any
    adaptation_gain: float
    pid_gains: tuple
    lambda_: float
    time_step: float
    estimator_regressor: Any = None
    estimator_base: Any = None
    true_parameters: Any = None
    initial_parameters: Any = None
    estimator_initial_parameters: Any = None
    prior_parameters: Any = None


@dataclasses.dataclass
class EstimatorPorts:
    """An estimator block and the outputs a controller can read.

    Attributes:
        system: the estimator (a LeafSystem).
        estimated_parameters: Q B_c (P), the parameter target of eq. (29).
        excitation: lambda_min of the information (1).
        status: first entry: the number of rejected (held) samples.
        information: a function(builder) -> OutputPort of [vec U_c; B_c], or
            None if the estimator has no information matrix.
    """

    system: LeafSystem
    estimated_parameters: OutputPort
    excitation: OutputPort
    status: OutputPort
    information: Callable[[DiagramBuilder], OutputPort] | None = None


@dataclasses.dataclass(frozen=True)
class ControllerEntry:
    """A registered controller: make(config, context) -> LeafSystem; ``reads``
    is "parameter_target", "information" or None (no estimator input);
    ``wire``, if given, is wire(builder, system, config, context, ports) and
    connects the controller's own extra inputs (``ports`` as for
    register_estimator)."""

    make: Callable[[Any, DynamicBlockContext], LeafSystem]
    reads: str | None
    wire: Callable | None = None


_CONTROLLERS: dict[type, ControllerEntry] = {}
_ESTIMATORS: dict[type, Callable] = {}
#: Kinematic estimator name -> (make, form, finite_time), see
#: register_kinematic_estimator.
KINEMATIC_ESTIMATORS: dict[str, tuple] = {}


def register_controller(config_type: type, make, reads: str | None, wire=None) -> None:
    """Registers the block of a controller config dataclass (and, for a
    controller with extra inputs, the function that wires them)."""
    if reads not in ("parameter_target", "information", None):
        raise ValueError(
            f"reads must be parameter_target, information or None, got {reads!r}"
        )
    _CONTROLLERS[config_type] = ControllerEntry(make, reads, wire)


def register_estimator(config_type: type, add) -> None:
    """Registers add(builder, config, context, ports) -> EstimatorPorts, where
    ``ports`` holds the plant's "state", "acceleration" and the "applied" torque."""
    _ESTIMATORS[config_type] = add


def register_kinematic_estimator(
    name: str, make, form: str = "filtered", finite_time: bool = False
) -> None:
    """Registers make(config, num_parameters) -> LeafSystem for ``estimator: name``
    of the kinematic experiment. ``form`` "filtered": inputs filtered_regressor
    and filtered_velocity (after a KinematicFilter); "position": inputs
    position_regressor and measured_position. ``finite_time``: the estimator
    runs law (12) with gain Gamma (Theorem 1's bound applies)."""
    if form not in ("filtered", "position"):
        raise ValueError(f"form must be filtered or position, got {form!r}")
    KINEMATIC_ESTIMATORS[name] = (make, form, finite_time)


def controller_entry(config) -> ControllerEntry:
    try:
        return _CONTROLLERS[type(config)]
    except KeyError:
        known = [t.__name__ for t in _CONTROLLERS]
        raise ValueError(
            f"controller {type(config).__name__} is not registered; known: {known}"
        ) from None


def add_controller(builder: DiagramBuilder, config, context: DynamicBlockContext):
    """Adds the controller of ``config`` ("controller"); returns (system, entry)."""
    entry = controller_entry(config)
    system = builder.AddNamedSystem("controller", entry.make(config, context))
    return system, entry


def add_estimator(
    builder: DiagramBuilder, config, context: DynamicBlockContext, ports: dict
) -> EstimatorPorts:
    """Adds the estimator chain of ``config`` fed by the plant ``ports``."""
    try:
        add = _ESTIMATORS[type(config)]
    except KeyError:
        known = [t.__name__ for t in _ESTIMATORS]
        raise ValueError(
            f"estimator {type(config).__name__} is not registered; known: {known}"
        ) from None
    return add(builder, config, context, ports)


def kinematic_estimators() -> tuple[str, ...]:
    return tuple(KINEMATIC_ESTIMATORS)


def kinematic_estimator_is_finite_time(name: str) -> bool:
    return KINEMATIC_ESTIMATORS[name][2]


def add_kinematic_estimator(builder: DiagramBuilder, config, num_parameters: int):
    """Adds the kinematic estimator named by ``config.estimator`` ("estimator");
    returns (system, form)."""
    try:
        make, form, _ = KINEMATIC_ESTIMATORS[config.estimator]
    except KeyError:
        raise ValueError(
            f"estimator must be one of {kinematic_estimators()}, got "
            f"{config.estimator!r}"
        ) from None
    system = builder.AddNamedSystem("estimator", make(config, num_parameters))
    return system, form


def wire_measurement(
    builder: DiagramBuilder, system, regressor: str, time_constant: float, ctx, ports
):
    """Adds the regressor block ("controller_regressor": a FilteredRegressor
    with time constant ``time_constant`` (s), or an AccelerationRegressor) in
    the controller's parameter coordinates and connects its ``regressor`` and
    ``torque`` outputs to ``system``'s inputs of those names; returns it."""
    from drakeft.systems.regressors import AccelerationRegressor, FilteredRegressor

    if regressor == "filtered":
        block = FilteredRegressor(
            ctx.regressor,
            ctx.base,
            time_constant=time_constant,
            time_step=ctx.time_step,
        )
    else:
        block = AccelerationRegressor(ctx.regressor, ctx.base)
    block = builder.AddNamedSystem("controller_regressor", block)
    builder.Connect(ports["state"], block.get_input_port_estimated_state())
    builder.Connect(ports["applied"], block.get_input_port_actuation())
    if regressor == "acceleration":
        builder.Connect(
            ports["acceleration"], block.get_input_port_generalized_acceleration()
        )
    builder.Connect(
        block.get_output_port_regressor(), system.get_input_port_regressor()
    )
    builder.Connect(block.get_output_port_torque(), system.get_input_port_torque())
    return block


# ------------------------------------------------------------ the built-ins


def _register_builtins() -> None:
    from drakeft.systems.kinematic import (
        FiniteTimeKinematicEstimator,
        GradientKinematicEstimator,
        KinematicRLSEstimator,
        PositionKinematicEstimator,
    )

    register_kinematic_estimator(
        "ft",
        lambda c, h: FiniteTimeKinematicEstimator(
            h,
            c.gain,
            c.forgetting,
            c.initial_estimate,
            c.time_step,
            c.discretization,
        ),
        finite_time=True,
    )
    register_kinematic_estimator(
        "gradient",
        lambda c, h: GradientKinematicEstimator(
            h, c.gradient_gain, c.forgetting, c.initial_estimate, c.time_step
        ),
    )
    # Law (12) on the position itself (no filter, no 1/l1): identifies the base
    # translation too, which the velocity form cannot see.
    register_kinematic_estimator(
        "position",
        lambda c, h: PositionKinematicEstimator(
            h,
            c.gain,
            c.forgetting,
            c.initial_estimate,
            c.time_step,
            c.discretization,
        ),
        form="position",
        finite_time=True,
    )
    register_kinematic_estimator(
        "rls",
        lambda c, h: KinematicRLSEstimator(
            h, c.forgetting, c.initial_estimate, c.time_step
        ),
        form="position",
    )


_register_builtins()
