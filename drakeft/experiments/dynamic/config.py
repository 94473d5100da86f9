"""Settings of the dynamic experiment (Sections III-B, IV, V-B), as dataclasses.

Controllers and estimators are tagged unions, as in manipulation's
``model_drivers``: each choice is its own dataclass with its own gains, and the
YAML names it with a tag (pydrake's yaml_load_typed reads and yaml_dump_typed
writes them)::

    controller: !AdaptiveFiniteTime
      adaptation_gain: 20.0
      robust_term: boundary_layer
    estimator: !DynamicFiniteTime
      forgetting: 2.0

An untagged mapping is the first alternative (AdaptiveFiniteTime, resp.
DynamicFiniteTime), as in Drake. The strings of the first layout stay valid
shorthands of the tagged configs, with every gain at its default
(:data:`CONTROLLER_SHORTHANDS`, :data:`ESTIMATOR_SHORTHANDS`):

- ``controller: ft`` = ``!AdaptiveFiniteTime {}``;
- ``controller: ft_full`` = ``!AdaptiveFiniteTime {}`` with ``model_reduction: false``;
- ``controller: slotine_li`` = ``!SlotineLi {}`` and no estimator;
- ``controller: na2015`` = ``!Na2015 {}``;
- ``controller: pid`` = ``!Pid {}`` and no estimator;
- ``estimator: ft`` = ``!DynamicFiniteTime {}``, ``estimator: none`` = no estimator.

The flat gain fields of the first layout (``pid_kp``, ``slotine_li_gain``,
``forgetting``, ...) are read by ``drakeft.configs.load_config`` into the
tagged config they belong to (:data:`FLAT_FIELDS`).

The integrator is Drake's SimulatorConfig (``simulator:``); the first
layout's ``integration_scheme`` is its shorthand (that scheme at a fixed step
of ``time_step``), see :func:`simulator_config`.

The schema is split by role: :mod:`.controllers`, :mod:`.estimators`,
:mod:`.signals` (friction, the ideal world), :mod:`.paths`,
:mod:`.shorthands` (the first layout) and :mod:`.validation`; every name is
importable from here.

Gains that depend on the arm default to the robot's: K1, K2 and the PID gains
left empty are the paper's for ``robot: baxter`` and the robot's default-gain
rule otherwise (:func:`drakeft.experiments.dynamic.build.resolve_gains`).

Layer: builders (plain dataclasses; no Drake systems here).
"""

import dataclasses
from dataclasses import field

from pydrake.systems.analysis import SimulatorConfig

from drakeft.experiments.dynamic.controllers import (
    COMPOSITE_REGRESSORS,
    DISCRETIZATIONS,
    LEAKAGES,
    NATURAL_STEPS,
    NOMINAL_INERTIAS,
    PAPER_ADAPTATION_GAIN,
    PAPER_K1,
    PAPER_K2,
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
    PAPER_ESTIMATOR,
    DynamicFiniteTime,
    EstimatorConfig,
    NoEstimator,
    OnlineEstimator,
)
from drakeft.experiments.dynamic.paths import (
    PAPER_EXCITATION_FILE,
    excitation_path,
    repo_root,
)
from drakeft.experiments.dynamic.shorthands import (
    CONTROLLER_SHORTHANDS,
    CONTROLLERS,
    ESTIMATOR_SHORTHANDS,
    FLAT_FIELDS,
    apply_controller_shorthand,
    check_flat_fields,
    controller_kind,
    estimator_from_shorthand,
    normalize_dynamic,
)
from drakeft.experiments.dynamic.signals import (
    FrictionConfig,
    real_signals,
    resolved_regressor,
)
from drakeft.experiments.dynamic.validation import (
    MIN_BASE_SAMPLES,
    check_sensors,
    validate,
)
from drakeft.experiments.robot import RobotConfig
from drakeft.systems.sensors import SensorsConfig

__all__ = [
    "COMPOSITE_REGRESSORS",
    "CONTROLLERS",
    "CONTROLLER_SHORTHANDS",
    "DISCRETIZATIONS",
    "ESTIMATOR_REGRESSORS",
    "ESTIMATOR_SHORTHANDS",
    "FLAT_FIELDS",
    "LEAKAGES",
    "MIN_BASE_SAMPLES",
    "NOMINAL_INERTIAS",
    "PAPER_ADAPTATION_GAIN",
    "PAPER_ESTIMATOR",
    "PAPER_EXCITATION_FILE",
    "PAPER_K1",
    "PAPER_K2",
    "ROBUST_TERMS",
    "AdaptiveFiniteTime",
    "Composite",
    "ControllerConfig",
    "DynamicExperimentConfig",
    "DynamicFiniteTime",
    "EstimatorConfig",
    "FrictionConfig",
    "NATURAL_STEPS",
    "Na2015",
    "NaturalAdaptive",
    "NoEstimator",
    "OnlineEstimator",
    "Pid",
    "SlotineLi",
    "apply_controller_shorthand",
    "check_flat_fields",
    "check_sensors",
    "config_record",
    "controller_kind",
    "estimator_from_shorthand",
    "excitation_path",
    "normalize_dynamic",
    "real_signals",
    "repo_root",
    "resolved_regressor",
    "simulator_config",
    "validate",
]


def _baxter() -> RobotConfig:
    return RobotConfig(name="baxter")


@dataclasses.dataclass
class DynamicExperimentConfig:
    """Settings of the dynamic experiment. Defaults are the paper's setup (V-B).

    Attributes:
        robot: the arm: a registered name (``robot: panda``) or a mapping with
            the fields of RobotConfig (urdf, base, end_effector, lock, ready).
            Default: the paper's Baxter left arm.
        controller: a tagged controller config (AdaptiveFiniteTime, SlotineLi,
            Na2015, Pid) or a shorthand string (see the module docstring).
        estimator: a tagged estimator config (DynamicFiniteTime, or NoEstimator
            = ``estimator: none``; None in Python means NoEstimator). A
            controller that reads an estimator (AdaptiveFiniteTime,
            Na2015) needs one; with the others it runs as an observer.
        model_reduction: estimate the base parameters (SVD-MR, eqs. 14-16); false
            runs the controller and the estimator on all 10 N standard ones (the
            "ft_full" run; its logs are projected on the base parameters).
        duration: simulated time (s). Paper: 30 s.
        time_step: control period h (s): 2 kHz. The paper's "1 kHz" is not
            stable with its gains: the gradient term of (29) with Gamma_d = 20
            closes a loop through the wrist (M_77 ~ 5.7e-4 kg m^2) whose sampled
            spectral radius over the trajectory is ~10.6 at 1 ms and 1.0 at
            0.5 ms (`closed_loop_spectral_radius`); the 1 kHz run diverges.
            h lambda_max(M^-1 K1) is 1.74 at q = 0 for 1 ms, 0.87 for 0.5 ms.
        K1: damping gains of (27) (N m s/rad), shared by the model-based
            controllers; empty: the robot's (Baxter: the paper's diag[320, 185,
            40, 42, 5, 10, 0.38]; other arms: the default-gain rule).
        lambda_: lambda of (25) (1/s). Not given in the paper; 5 (as in the
            reference of NOTES.md).
        saturate: clip the commanded torque at the model's effort limits.
        excitation_file: YAML of the Fourier excitation (FourierExcitationConfig):
            absolute, or relative to the config file (if it is there; the
            loader makes it absolute) or to the source tree; its joint count must be
            the robot's (``drakeft design-excitation --robot NAME`` writes one).
            "" (default): the robot's: the paper's diagrams/dynamic_excitation.yaml
            for Baxter, diagrams/excitations/NAME.yaml for another registered
            arm.
        integration_scheme: Drake integrator of the continuous plant between
            control steps, run with a fixed step equal to time_step: the
            shorthand of ``simulator`` (:func:`simulator_config`).
        log_period: sampling period of the state/parameter logs (s); the torque
            is logged at every control step, lambda_min(U_c) every 0.1 s.
        base_samples: random states used to compute the base parameters.
        base_seed: seed of those states.
        friction: joint friction in the plant and in the model
            (FrictionConfig); default off (the paper).
        armature: reflected rotor inertia per joint (kg m^2), in the plant
            (JointActuator rotor inertia, gear ratio 1) and in the model (an
            armature column per joint); empty: off (the paper).
        sensors: the sensor models between the plant and the controller and
            estimator (drakeft.systems.sensors.SensorsConfig: encoder
            resolution, velocity from differences or, for the estimator, a
            lag-free central / Savitzky-Golay estimate at a delay, torque
            noise and bias, delay, seed); default ideal (the paper). The
            estimator reads them; the controller too when
            ``controller_sensors`` (never the delayed signals).
        controller_sensors: the controller reads the measured state too (true)
            or the plant's exact state (false, default). With the paper's K1
            the sampled damping loop has little margin (h lambda_max(M^-1 K1)
            = 0.87 at 2 kHz); the velocity estimate's one-sample delay
            (VelocityEstimator's output is its state) on top of the
            controller's held torque makes it unstable: measured on Baxter with
            17-bit encoders and differenced velocity, it diverged in 0.05 s for
            every velocity time constant tried (0, 0.5 ms, 2 ms).
        simulator: Drake's SimulatorConfig of the run (integration_scheme,
            max_step_size, accuracy, use_error_control, ...); null (default):
            ``integration_scheme`` at a fixed step of ``time_step``, no error
            control (:func:`simulator_config`). When set it is used as is
            (its own integration_scheme and max_step_size).
        prior: the controller's prior knowledge of the arm: "" (default, the
            paper): none, the adaptive controller starts at Phi_hat(0) = 0; or
            a robot with the same moving joints as ``robot`` (a registered
            name, a robot YAML such as the ``identified_robot.yaml`` of
            ``drakeft identify``, or a URDF; a relative path is relative to
            this config's file), whose inertial parameters, put in the
            controller's coordinates as the true ones are (the run's base
            parameters, or all 10 N without model reduction), are the
            controller's initial estimate Phi_hat(0) (AdaptiveFiniteTime,
            SlotineLi, Na2015, Composite; Pid has none). The plant stays
            ``robot``: ``robot: true_arm.yaml`` with ``prior: identified_robot.yaml``
            controls the true arm starting from what was identified, and
            ``prior: panda`` from the nominal URDF. ``controller.nominal_inertia:
            prior`` takes the sample-rate-aware law's M_hat from it too. With
            ``friction:`` or ``armature:``, the prior's joint terms (its kept
            URDF damping and rotor inertia, its ``coulomb_friction``) start
            the laws on the joint terms (Composite, Na2015) and the
            estimator, whose estimate the FT controller's joint-term
            feedforward reads; the estimator starts from the prior in any
            case (B_c(0) = eta Phi_0), except beside Na2015, which reads its
            information (drakeft.experiments.dynamic.prior).
    """

    robot: RobotConfig = field(default_factory=_baxter)
    controller: ControllerConfig = field(default_factory=AdaptiveFiniteTime)
    estimator: EstimatorConfig = field(default_factory=DynamicFiniteTime)
    model_reduction: bool = True
    duration: float = 30.0
    time_step: float = 5e-4
    K1: list[float] = field(default_factory=list)
    lambda_: float = 5.0
    saturate: bool = True
    excitation_file: str = ""
    integration_scheme: str = "runge_kutta2"
    log_period: float = 0.01
    base_samples: int = 100
    base_seed: int = 0
    friction: FrictionConfig = field(default_factory=FrictionConfig)
    armature: list[float] = field(default_factory=list)
    sensors: SensorsConfig = field(default_factory=SensorsConfig)
    controller_sensors: bool = False
    simulator: SimulatorConfig | None = None
    prior: str = ""
    # The first layout's flat gain fields, accepted as keyword arguments only
    # (not fields: YAML and yaml_dump_typed know the tagged form): each goes
    # into the config it belongs to if that is the chosen one (FLAT_FIELDS).
    K2: dataclasses.InitVar[list[float] | None] = None
    adaptation_gain: dataclasses.InitVar[float | None] = None
    robust_term: dataclasses.InitVar[str | None] = None
    boundary_layer: dataclasses.InitVar[float | None] = None
    leakage: dataclasses.InitVar[str | None] = None
    slotine_li_gain: dataclasses.InitVar[float | None] = None
    na2015_gain: dataclasses.InitVar[float | None] = None
    na2015_error_gain: dataclasses.InitVar[float | None] = None
    pid_kp: dataclasses.InitVar[list[float] | None] = None
    pid_ki: dataclasses.InitVar[list[float] | None] = None
    pid_kd: dataclasses.InitVar[list[float] | None] = None
    forgetting: dataclasses.InitVar[float | None] = None
    initial_information: dataclasses.InitVar[float | None] = None
    estimator_time_step: dataclasses.InitVar[float | None] = None

    def __post_init__(self, *flat):
        # Python-side shorthands (DynamicExperimentConfig(controller="pid"),
        # dataclasses.replace(config, controller="ft_full")).
        if isinstance(self.robot, str):
            self.robot = RobotConfig(name=self.robot)
        elif isinstance(self.robot, dict):
            self.robot = RobotConfig(**self.robot)
        if isinstance(self.controller, str):
            apply_controller_shorthand(self, self.controller)
        if isinstance(self.estimator, str):
            self.estimator = estimator_from_shorthand(self.estimator)
        elif self.estimator is None:
            self.estimator = NoEstimator()
        given = {k: x for k, x in zip(FLAT_FIELDS, flat, strict=True) if x is not None}
        for key, value in given.items():
            target, name = FLAT_FIELDS[key]
            if target == "estimator":
                config = self.estimator
                ok = isinstance(config, DynamicFiniteTime)
            else:
                config = self.controller
                ok = type(config).__name__ == target.split(":")[1]
            if ok:
                config = dataclasses.replace(config, **{name: value})
                if target == "estimator":
                    self.estimator = config
                else:
                    self.controller = config


def simulator_config(
    config: DynamicExperimentConfig, max_step_size: float | None = None
) -> SimulatorConfig:
    """The run's Drake SimulatorConfig: ``config.simulator`` if set, else the
    shorthand ``integration_scheme`` at a fixed step of ``max_step_size``
    (default ``time_step``; s), no error control, as fast as possible, no
    publish on every step."""
    if config.simulator is not None:
        return config.simulator
    return SimulatorConfig(
        integration_scheme=config.integration_scheme,
        max_step_size=config.time_step if max_step_size is None else max_step_size,
        use_error_control=False,
        target_realtime_rate=0.0,
        publish_every_time_step=False,
    )


def config_record(config: DynamicExperimentConfig) -> dict:
    """``config`` as a JSON-ready dict (dataclasses.asdict), with ``simulator``
    as the mapping of its fields, and left out when it is the shorthand (null):
    the record of a config that does not set it is that of the first layout.
    ``prior``, ``robot.coulomb_friction`` and ``robot.stribeck`` are left out
    when empty."""
    simulator = config.simulator
    record = dataclasses.asdict(dataclasses.replace(config, simulator=None))
    del record["simulator"]
    # Fields added after the first layout are left out at their defaults, so
    # that the record of a config that does not set them is unchanged.
    if not record["prior"]:
        del record["prior"]
    if not record["robot"].get("coulomb_friction"):
        record["robot"].pop("coulomb_friction", None)
    if record["robot"].get("stribeck") is None:
        record["robot"].pop("stribeck", None)
    # An unset velocity window (None) is recorded as DEFAULT_VELOCITY_WINDOW,
    # its value where no rule chooses it (the paper's record stays bitwise); a
    # window the rule chose is in metrics.json's auto_settings.
    record["sensors"]["velocity_window"] = config.sensors.window()
    if simulator is not None:
        record["simulator"] = {
            name: getattr(simulator, name)
            for name in (
                "integration_scheme",
                "max_step_size",
                "accuracy",
                "use_error_control",
                "target_realtime_rate",
                "publish_every_time_step",
            )
        }
    return record


#: Before issue 9 the validator was private; kept for callers of that name.
_validate = validate
