"""The checks of a dynamic experiment config: :func:`validate` checks every
field, so that a config that passes builds and runs.

Layer: builders.
"""

from drakeft import schema as v
from drakeft.experiments.dynamic.controllers import (
    COMPOSITE_REGRESSORS,
    DISCRETIZATIONS,
    LEAKAGES,
    NATURAL_STEPS,
    NOMINAL_INERTIAS,
    ROBUST_TERMS,
    AdaptiveFiniteTime,
    Composite,
    ControllerConfig,
    Na2015,
    NaturalAdaptive,
    Pid,
    SlotineLi,
)
from drakeft.experiments.dynamic.estimators import (
    ESTIMATOR_REGRESSORS,
    DynamicFiniteTime,
    EstimatorConfig,
    NoEstimator,
    OnlineEstimator,
)
from drakeft.experiments.dynamic.paths import excitation_path
from drakeft.experiments.dynamic.shorthands import (
    CONTROLLERS,
    ESTIMATOR_SHORTHANDS,
    controller_kind,
)
from drakeft.experiments.dynamic.signals import FrictionConfig, resolved_regressor
from drakeft.experiments.robot import load_robot
from drakeft.systems.sensors import SensorsConfig

__all__ = ["MIN_BASE_SAMPLES", "check_sensors", "validate"]

#: Fewest random states for the base parameters: with 10 samples the stacked
#: regressor has at least as many rows (10 N) as standard parameters.
MIN_BASE_SAMPLES = 10


def _check_excitation_file(config, n: int) -> None:
    from drakeft.excitation import FourierExcitation

    expected = "a FourierExcitationConfig YAML file (period, a, b, offset)"
    name = config.excitation_file
    if not isinstance(name, str):
        raise v.FieldError("excitation_file", expected, name)
    try:
        path = excitation_path(config)
    except ValueError as e:  # no shipped excitation for this robot
        raise v.FieldError(
            "excitation_file", expected, found=f"'' ({str(e).split(': ', 1)[1]})"
        ) from e
    if not path.is_file():
        what = "a directory" if path.is_dir() else "no such file"
        raise v.FieldError(
            "excitation_file",
            expected,
            found=f"{v.short_repr(name)} ({what}: {v.short_repr(str(path))})",
        )
    try:
        excitation = FourierExcitation.load(path)
    except Exception as e:  # noqa: BLE001 - yaml and schema errors of any type
        reason = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise v.FieldError(
            "excitation_file", expected, found=f"{v.short_repr(name)} ({reason[:80]})"
        ) from e
    if excitation.num_joints != n:
        raise v.FieldError(
            "excitation_file",
            f"coefficients for {n} joints",
            found=f"{excitation.num_joints} joints in {v.short_repr(str(path))}",
        )


def validate(config, num_joints: int | None = None) -> None:
    """Checks every field of ``config``; a config that passes builds and runs.

    Gain vectors that are set must have ``num_joints`` entries (default: the
    robot's, which this loads).

    Raises:
        drakeft.validation.FieldError (a ValueError): the first bad field, as
            ``FIELD: expected ..., got ...`` (``controller.kp[2]: ...``).
        drakeft.robots.RobotError: a robot that does not load.
    """
    from pydrake.systems.analysis import GetIntegrationSchemes

    if not isinstance(config.controller, ControllerConfig):
        raise v.FieldError(
            "controller", f"one of {list(CONTROLLERS)}", config.controller
        )
    if not isinstance(config.estimator, EstimatorConfig):
        raise v.FieldError(
            "estimator", f"one of {list(ESTIMATOR_SHORTHANDS)}", config.estimator
        )
    n = num_joints if num_joints is not None else load_robot(config.robot).num_joints
    for name in ("duration", "time_step", "log_period", "lambda_"):
        v.positive(name, getattr(config, name))
    v.gains("K1", config.K1, n, strict=True)
    c = config.controller
    if isinstance(c, AdaptiveFiniteTime):
        v.gains("controller.K2", c.K2, n, strict=False)
        if c.adaptation_gain is not None:
            v.positive("controller.adaptation_gain", c.adaptation_gain)
        v.choice("controller.robust_term", c.robust_term, ROBUST_TERMS)
        v.positive("controller.boundary_layer", c.boundary_layer)
        v.choice("controller.leakage", c.leakage, LEAKAGES)
        v.choice("controller.discretization", c.discretization, DISCRETIZATIONS)
        v.nonnegative("controller.inertia_floor", c.inertia_floor)
        v.choice("controller.nominal_inertia", c.nominal_inertia, NOMINAL_INERTIAS)
        if c.nominal_inertia != "none" and c.discretization != "sample_rate_aware":
            raise v.FieldError(
                "controller.nominal_inertia",
                '"none" with discretization "explicit" (only "sample_rate_aware" '
                "reads it)",
                c.nominal_inertia,
            )
    elif isinstance(c, SlotineLi):
        v.positive("controller.adaptation_gain", c.adaptation_gain)
    elif isinstance(c, Na2015):
        v.positive("controller.adaptation_gain", c.adaptation_gain)
        v.positive("controller.error_gain", c.error_gain)
    elif isinstance(c, Pid):
        # The blocks' own rules: kp, kd > 0 (PidBaseline rejects kd = 0), ki >= 0.
        v.gains("controller.kp", c.kp, n, strict=True)
        v.gains("controller.ki", c.ki, n, strict=False)
        v.gains("controller.kd", c.kd, n, strict=True)
    elif isinstance(c, NaturalAdaptive):
        v.positive("controller.adaptation_gain", c.adaptation_gain)
        v.choice("controller.step", c.step, NATURAL_STEPS)
        v.positive("controller.max_log_step", c.max_log_step)
        v.positive("controller.initial_mass", c.initial_mass)
        v.positive("controller.initial_radius", c.initial_radius)
    elif isinstance(c, Composite):
        if c.forgetting is not None:  # None: chosen (composite_settings)
            v.nonnegative("controller.forgetting", c.forgetting)
        v.positive("controller.initial_gain", c.initial_gain)
        if c.max_trace is not None:
            v.positive("controller.max_trace", c.max_trace)
        v.positive("controller.prediction_weight", c.prediction_weight)
        v.choice("controller.regressor", c.regressor, COMPOSITE_REGRESSORS)
        l_f = c.filter_time_constant
        if l_f is not None:
            v.positive("controller.filter_time_constant", l_f)
        if c.regressor == "filtered" and l_f is not None and l_f < 2 * config.time_step:
            raise v.FieldError(
                "controller.filter_time_constant",
                f"at least 2 time_step = {2 * config.time_step:g} s",
                c.filter_time_constant,
            )
    e = config.estimator
    if isinstance(e, DynamicFiniteTime):
        # Any period > 0 runs: when it is not a multiple of time_step, the
        # integrator's steps end at its samples too.
        # None: chosen later (drakeft.experiments.dynamic.auto).
        if e.forgetting is not None:
            v.positive("estimator.forgetting", e.forgetting)
        if e.initial_information is not None:
            v.positive("estimator.initial_information", e.initial_information)
        v.positive("estimator.time_step", e.time_step)
        v.choice("estimator.regressor", e.regressor, ESTIMATOR_REGRESSORS)
        if e.filter_time_constant is not None:
            v.positive("estimator.filter_time_constant", e.filter_time_constant)
        if (
            resolved_regressor(config) == "filtered"
            and e.filter_time_constant is not None
            and e.filter_time_constant < 2 * config.time_step
        ):
            raise v.FieldError(
                "estimator.filter_time_constant",
                f"at least 2 time_step = {2 * config.time_step:g} s",
                e.filter_time_constant,
            )
    if isinstance(e, OnlineEstimator):
        from drakeft.online.registry import estimator_config

        v.positive("estimator.time_step", e.time_step)
        v.choice("estimator.regressor", e.regressor, ("acceleration", "filtered"))
        v.positive("estimator.filter_time_constant", e.filter_time_constant)
        try:
            estimator_config({"kind": e.kind, **e.options})
        except ValueError as err:
            raise v.FieldError(
                "estimator",
                "a kind and options of drakeft.online.registry",
                found=str(err),
            ) from err
    if isinstance(c, AdaptiveFiniteTime | Na2015) and isinstance(e, NoEstimator):
        raise v.FieldError(
            "estimator",
            f"an estimator for controller {controller_kind(config)!r}, which reads "
            "one (estimator: ft, or leave it out)",
            "none",
        )
    if not isinstance(config.saturate, bool):
        raise v.FieldError("saturate", "true or false", config.saturate)
    if not isinstance(config.controller_sensors, bool):
        raise v.FieldError(
            "controller_sensors", "true or false", config.controller_sensors
        )
    if not isinstance(config.model_reduction, bool):
        raise v.FieldError("model_reduction", "true or false", config.model_reduction)
    schemes = [s for s in GetIntegrationSchemes() if s != "cenic"]  # cenic needs
    # a SceneGraph-connected plant, which the experiment's plant is not.
    v.choice("integration_scheme", config.integration_scheme, schemes)
    sim = config.simulator
    if sim is not None:
        v.choice("simulator.integration_scheme", sim.integration_scheme, schemes)
        v.positive("simulator.max_step_size", sim.max_step_size)
        v.positive("simulator.accuracy", sim.accuracy)
    v.integer("base_samples", config.base_samples, low=MIN_BASE_SAMPLES)
    v.integer("base_seed", config.base_seed, low=0, high=2**32)
    _check_joint_terms(config, n)
    _check_excitation_file(config, n)
    _check_prior(config)


def _check_prior(config) -> None:
    from drakeft.experiments.dynamic.prior import prior_robot

    expected = "a robot with the run's joints (a name, a robot YAML or a URDF)"
    if not isinstance(config.prior, str):
        raise v.FieldError("prior", expected, config.prior)
    if isinstance(config.controller, Pid) and config.prior:
        raise v.FieldError(
            "prior",
            '"" with controller pid (it has no parameter estimate)',
            config.prior,
        )
    c = config.controller
    if (
        isinstance(c, AdaptiveFiniteTime)
        and c.nominal_inertia == "prior"
        and not config.prior
    ):
        raise v.FieldError(
            "controller.nominal_inertia",
            '"none" or "urdf" without a prior (or set prior:)',
            c.nominal_inertia,
        )
    try:
        prior_robot(config)
    except ValueError as err:  # RobotError is one
        raise v.FieldError(
            "prior",
            expected,
            found=f"{v.short_repr(config.prior)} ({str(err).splitlines()[0]})",
        ) from err


def _check_joint_terms(config, n: int) -> None:
    f = config.friction
    if not isinstance(f, FrictionConfig):
        raise v.FieldError("friction", "a mapping {viscous: [...], coulomb: [...]}", f)
    v.gains("friction.viscous", f.viscous, n, strict=False)
    v.gains("friction.coulomb", f.coulomb, n, strict=False)
    v.positive("friction.coulomb_velocity", f.coulomb_velocity)
    v.gains("armature", config.armature, n, strict=False)
    s = config.sensors
    if not isinstance(s, SensorsConfig):
        raise v.FieldError("sensors", "a mapping of SensorsConfig fields", s)
    check_sensors(s, load_robot(config.robot).plant, config.time_step)


def check_sensors(sensors: SensorsConfig, plant, time_step=None) -> None:
    """SensorsConfig.validate as a FieldError (the CLI's one-line config error):
    e.g. an encoder resolution coarser than a joint's range, or a velocity
    window that is not an even number of control periods ``time_step``."""
    try:
        sensors.validate(plant, time_step)
    except ValueError as e:
        text = str(e).splitlines()[0]
        field_name = text.split(" ", 1)[0].split("[", 1)[0].rstrip(":")
        error = v.FieldError(field_name, "valid sensor settings")
        error.message = text
        error.args = (text,)
        raise error from e
