"""The blocks of the dynamic experiment's configs, registered with
drakeft.experiments.registry: one ``register_controller`` or
``register_estimator`` call per controller or estimator config dataclass
(drakeft.experiments.dynamic.controllers, .estimators).

Imported by the package drakeft.experiments.dynamic, so that any use of a
dynamic config finds its blocks registered.

Layer: builders.
"""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
from pydrake.systems.primitives import Multiplexer

from drakeft.experiments.dynamic import controllers as dyn
from drakeft.experiments.dynamic.estimators import DynamicFiniteTime, OnlineEstimator
from drakeft.experiments.dynamic.prior_estimate import with_prior
from drakeft.experiments.registry import (
    DynamicBlockContext,
    EstimatorPorts,
    register_controller,
    register_estimator,
    wire_measurement,
)
from drakeft.online.estimators import FiniteTimeEstimator
from drakeft.systems.controllers import (
    AdaptiveFiniteTimeController,
    CompositeAdaptiveController,
    Na2015Controller,
    PidBaseline,
    SlotineLiController,
)
from drakeft.systems.controllers.natural import NaturalAdaptiveController
from drakeft.systems.dynamic_estimator import DynamicFiniteTimeEstimator
from drakeft.systems.estimators import EstimatorSystem
from drakeft.systems.regressors import AccelerationRegressor, FilteredRegressor

__all__ = ["nominal_parameters"]


def nominal_parameters(c, ctx: DynamicBlockContext):
    """The FT controller's fixed M_hat parameters for ``c.nominal_inertia``:
    None ("none"), the model's true parameters in the controller's
    coordinates ("urdf": Phi_r = base.project(phi), or phi without a base), or
    the config's prior ("prior": the controller's Phi_hat(0))."""
    if c.nominal_inertia == "none":
        return None
    if c.nominal_inertia == "prior":
        if ctx.initial_parameters is None:
            raise ValueError(
                'controller.nominal_inertia: "prior" needs a prior (set prior: '
                "to a robot, e.g. an identified_robot.yaml)"
            )
        return np.asarray(ctx.initial_parameters, float)
    if ctx.true_parameters is None:
        raise ValueError(
            f"controller.nominal_inertia: {c.nominal_inertia!r} needs the robot "
            "model's parameters, which this build does not pass"
        )
    phi = np.asarray(ctx.true_parameters, float)
    return phi if ctx.base is None else ctx.base.project(phi)


def _feedback(ctx):
    return dict(K1=ctx.K1, lambda_=ctx.lambda_, time_step=ctx.time_step)


register_controller(
    dyn.AdaptiveFiniteTime,
    lambda c, ctx: AdaptiveFiniteTimeController(
        ctx.regressor,
        ctx.base,
        K2=ctx.K2,
        adaptation_gain=ctx.adaptation_gain,
        robust=c.robust_term,
        boundary_layer=c.boundary_layer,
        leakage=c.leakage,
        discretization=c.discretization,
        inertia_floor=c.inertia_floor,
        nominal_parameters=nominal_parameters(c, ctx),
        initial_parameters=ctx.initial_parameters,
        **_feedback(ctx),
    ),
    reads="parameter_target",
)
register_controller(
    dyn.SlotineLi,
    lambda c, ctx: SlotineLiController(
        ctx.regressor,
        ctx.base,
        adaptation_gain=c.adaptation_gain,
        initial_parameters=ctx.initial_parameters,
        **_feedback(ctx),
    ),
    reads=None,
)
register_controller(
    dyn.Na2015,
    lambda c, ctx: Na2015Controller(
        ctx.regressor,
        ctx.base,
        adaptation_gain=c.adaptation_gain,
        error_gain=c.error_gain,
        # with joint terms the estimator's information is on its model's
        # [Phi_r; theta_f]: the law runs on those parameters too, from the
        # prior's friction and armature as well
        initial_parameters=_law_prior(ctx, ctx.estimator_regressor is not None),
        model=ctx.estimator_regressor,
        model_base=ctx.estimator_base,
        **_feedback(ctx),
    ),
    reads="information",
)
register_controller(
    dyn.Pid,
    lambda c, ctx: PidBaseline(
        kp=ctx.pid_gains[0],
        ki=ctx.pid_gains[1],
        kd=ctx.pid_gains[2],
        time_step=ctx.time_step,
    ),
    reads=None,
)


def _natural_guess(c, ctx):
    """(Phi_hat(0) as 10 N standard parameters, what it is): the prior's, else
    the documented default (NaturalAdaptive.initial_mass, initial_radius)."""
    from drakeft.online.natural import sphere_guess

    if ctx.prior_parameters is not None:
        return np.asarray(ctx.prior_parameters, float), "prior"
    n = ctx.regressor.num_joints
    return sphere_guess(n, c.initial_mass, c.initial_radius), (
        f"default (no prior): every link a {c.initial_mass:g}-kg solid sphere of "
        f"radius {c.initial_radius:g} m at its origin"
    )


#: gamma_f / gamma of the natural controller's joint terms (the rule for their
#: gain: the controller's own gamma; docs/natural.md has the sweep that chose
#: it: 0.01 diverged with realistic signals, 0.1 and 10 left a larger
#: base-parameter error).
NATURAL_JOINT_GAIN_RATIO = 1.0


def _natural_joint_terms(c, ctx) -> dict:
    """The natural controller's joint terms (the run's declared friction and
    armature: the estimator model's viscous, Coulomb, armature columns), with
    the documented default guess and the controller's gamma; {} without."""
    import sys

    model = ctx.estimator_regressor
    if model is None:
        return {}
    from drakeft.dynamics.joint_model import JOINT_PARAMETER_LABELS
    from drakeft.online.natural_joint_terms import (
        DEFAULT_GUESS,
        NaturalJointTerms,
        default_joint_guess,
    )

    jm = model.joint_model
    terms = jm.terms
    n = ctx.regressor.num_joints
    gain = NATURAL_JOINT_GAIN_RATIO * c.adaptation_gain
    block = NaturalJointTerms(
        terms,
        n,
        coulomb_velocity=jm.coulomb_velocity,
        adaptation_gain=gain,
        initial_estimate=default_joint_guess(terms, n),
        step=c.step,
        max_log_step=c.max_log_step,
    )
    names = [
        f"{JOINT_PARAMETER_LABELS[t]}({j})" for t in terms for j in model.joint_names
    ]
    guess = ", ".join(f"{t} {DEFAULT_GUESS[t]:g}" for t in terms)
    print(
        f"controller joint terms = {', '.join(terms)} (declared), adapted with "
        f"gamma_f = {NATURAL_JOINT_GAIN_RATIO:g} gamma = {gain:g}; initial guess "
        f"= default: {guess} per joint",
        file=sys.stderr,
    )
    return {"joint_terms": block, "joint_term_names": names}


def _make_natural(c, ctx):
    import sys

    phi0, source = _natural_guess(c, ctx)
    if source != "prior":
        print(f"controller initial guess = {source}", file=sys.stderr)
    joint = _natural_joint_terms(c, ctx)
    try:
        block = NaturalAdaptiveController(
            ctx.regressor,
            ctx.base,
            adaptation_gain=c.adaptation_gain,
            step=c.step,
            max_log_step=c.max_log_step,
            initial_parameters=phi0,
            **joint,
            **_feedback(ctx),
        )
    except ValueError as e:
        raise ValueError(f"controller (initial guess: {source}): {e}") from None
    block.initial_guess = source
    return block


register_controller(dyn.NaturalAdaptive, _make_natural, reads=None)


def _composite_compensates(c, ctx) -> bool:
    return ctx.estimator_regressor is not None and c.compensate_joint_terms


def _law_prior(ctx, on_estimator_model: bool):
    """Phi_hat(0) of a law: the prior in the estimator model's coordinates
    (friction and armature included) when the law runs on that model, else
    the controller's."""
    if on_estimator_model and ctx.estimator_initial_parameters is not None:
        return ctx.estimator_initial_parameters
    return ctx.initial_parameters


def _composite_wire(b, system, c, ctx, ports):
    # With joint terms, the prediction-error samples are the estimator model's
    # (its DynamicRegressor and base: the same columns and smoothing).
    if _composite_compensates(c, ctx):
        ctx = dataclasses.replace(
            ctx, regressor=ctx.estimator_regressor, base=ctx.estimator_base
        )
    return wire_measurement(b, system, c.regressor, c.filter_time_constant, ctx, ports)


register_controller(
    dyn.Composite,
    lambda c, ctx: CompositeAdaptiveController(
        ctx.regressor,
        ctx.base,
        forgetting=c.forgetting,
        initial_gain=c.initial_gain,
        max_trace=c.max_trace,
        prediction_weight=c.prediction_weight,
        initial_parameters=_law_prior(ctx, _composite_compensates(c, ctx)),
        model=ctx.estimator_regressor if _composite_compensates(c, ctx) else None,
        model_base=ctx.estimator_base if _composite_compensates(c, ctx) else None,
        **_feedback(ctx),
    ),
    reads=None,
    wire=_composite_wire,
)


def _add_dynamic_ft(builder, c, ctx, ports) -> EstimatorPorts:
    if c.regressor not in ("fused", ""):
        return _add_split_ft(builder, c, ctx, ports)
    if ctx.estimator_initial_parameters is not None:
        # A prior: the fused block's state starts at 0, so the same estimate
        # (AccelerationRegressor -> FiniteTimeEstimator, bitwise the fused
        # update) runs split, from the prior (prior_estimate). The measurement
        # model is the one asked for; only its implementation changes.
        print(
            f"estimator.regressor = {c.regressor or 'fused'!r} runs as the "
            "same acceleration-form update in split blocks "
            "(AccelerationRegressor -> FiniteTimeEstimator), which can start "
            "from the prior; the fused kernel starts at 0",
            file=sys.stderr,
        )
        c = dataclasses.replace(c, regressor="acceleration")
        return _add_split_ft(builder, c, ctx, ports)
    if c.start_time:
        raise ValueError("estimator.start_time needs a split regressor, not 'fused'")
    # The fused fast path: regressor, accumulation and solve in one kernel
    # (the split chain pays a Python port evaluation per block).
    est = builder.AddNamedSystem(
        "estimator",
        DynamicFiniteTimeEstimator(
            ctx.regressor,
            ctx.base,
            forgetting=c.forgetting,
            initial_information=c.initial_information,
            time_step=c.time_step,
        ),
    )
    builder.Connect(ports["state"], est.get_input_port_estimated_state())
    builder.Connect(
        ports["acceleration"], est.get_input_port_generalized_acceleration()
    )
    builder.Connect(ports["applied"], est.get_input_port_actuation())

    def information(b):
        p = est.num_parameters
        mux = b.AddNamedSystem("information_mux", Multiplexer([p * p, p]))
        b.Connect(est.get_output_port_information_matrix(), mux.get_input_port(0))
        b.Connect(est.get_output_port_information_vector(), mux.get_input_port(1))
        return mux.get_output_port()

    return EstimatorPorts(
        system=est,
        estimated_parameters=est.get_output_port_estimated_parameters(),
        excitation=est.get_output_port_excitation(),
        status=est.get_output_port_status(),
        information=information,
    )


def _add_split_ft(builder, c, ctx, ports, estimator=None) -> EstimatorPorts:
    # regressor -> estimator as two blocks, with the same outputs.
    model, base = ctx.regressor, ctx.base
    if ctx.estimator_regressor is not None:
        model, base = ctx.estimator_regressor, ctx.estimator_base
    if c.regressor == "acceleration":
        reg = builder.AddNamedSystem(
            "dynamic_regressor", AccelerationRegressor(model, base)
        )
        builder.Connect(
            ports["acceleration"], reg.get_input_port_generalized_acceleration()
        )
    else:
        reg = builder.AddNamedSystem(
            "dynamic_regressor",
            FilteredRegressor(
                model,
                base,
                time_constant=c.filter_time_constant,
                time_step=ctx.time_step,
            ),
        )
    builder.Connect(ports["state"], reg.get_input_port_estimated_state())
    builder.Connect(ports["applied"], reg.get_input_port_actuation())
    n = ctx.regressor.num_joints
    if estimator is None:
        estimator = with_prior(
            FiniteTimeEstimator(
                reg.num_parameters,
                n,
                forgetting=c.forgetting,
                initial_information=c.initial_information,
            ),
            ctx.estimator_initial_parameters,
        )
    est = builder.AddNamedSystem(
        "estimator",
        EstimatorSystem(
            estimator, c.time_step, start_time=getattr(c, "start_time", None) or 0.0
        ),
    )
    builder.Connect(reg.get_output_port_regressor(), est.get_input_port_regressor())
    builder.Connect(reg.get_output_port_torque(), est.get_input_port_torque())

    def information(b):
        p = est.num_parameters
        mux = b.AddNamedSystem("information_mux", Multiplexer([p * p, p]))
        b.Connect(est.get_output_port_information_matrix(), mux.get_input_port(0))
        b.Connect(est.get_output_port_information_vector(), mux.get_input_port(1))
        return mux.get_output_port()

    has_information = hasattr(estimator, "information_matrix")
    return EstimatorPorts(
        system=est,
        estimated_parameters=est.get_output_port_estimated_parameters(),
        excitation=est.get_output_port_excitation(),
        status=est.get_output_port_status(),
        information=information if has_information else None,
    )


def _add_online(builder, c, ctx, ports) -> EstimatorPorts:
    from drakeft.online.registry import make_estimator

    model, base = ctx.regressor, ctx.base
    if ctx.estimator_regressor is not None:  # joint terms: the estimator's model
        model, base = ctx.estimator_regressor, ctx.estimator_base
    p = model.num_parameters if base is None else base.num_base
    spec = {"kind": c.kind, **c.options}
    prior = ctx.estimator_initial_parameters
    if c.kind == "ft":  # its estimate is Q B_c: the prior goes into B_c(0)
        estimator = with_prior(make_estimator(spec, p, ctx.regressor.num_joints), prior)
    else:
        estimator = make_estimator(
            spec, p, ctx.regressor.num_joints, initial_estimate=prior
        )
    return _add_split_ft(builder, c, ctx, ports, estimator)


register_estimator(DynamicFiniteTime, _add_dynamic_ft)
register_estimator(OnlineEstimator, _add_online)
