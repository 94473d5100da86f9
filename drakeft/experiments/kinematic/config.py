"""Settings of the kinematic estimation experiment (Section V-A), as dataclasses.

diagrams/kinematic_estimation.yaml holds the paper's setup; every field equals
the dataclass default. Load files with ``drakeft.configs.load_config`` (or
:func:`load_kinematic_config`).

``estimator:`` is a tagged union (``estimator: !KinematicFiniteTime {gain:
0.025}``, drakeft.experiments.kinematic.estimators); the first layout's strings
(``estimator: ft``) and flat gain fields are its shorthands and its stored form.
The integrator is Drake's SimulatorConfig, whose fields ``integrator:`` holds
(:class:`IntegratorConfig`, :meth:`IntegratorConfig.to_simulator_config`).

Layer: builders (plain dataclasses).
"""

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import SimulatorConfig

from drakeft import schema as v
from drakeft.experiments.kinematic.chain import chain_num_parameters
from drakeft.experiments.kinematic.estimators import (
    KinematicEstimatorConfig,
    KinematicFiniteTime,
    KinematicGradient,
    KinematicPosition,
    KinematicRls,
    flatten_estimator,
    normalize_kinematic,
)
from drakeft.experiments.loader import load_mapping, read_mapping
from drakeft.experiments.robot import RobotConfig, load_robot
from drakeft.systems.sensors import SensorsConfig
from drakeft.systems.trajectories import PAPER_INTERVAL_EXCITATION

__all__ = [
    "ESTIMATORS",
    "PAPER_INITIAL_ESTIMATE",
    "IntegratorConfig",
    "KinematicEstimatorConfig",
    "KinematicExperimentConfig",
    "KinematicFiniteTime",
    "KinematicGradient",
    "KinematicPosition",
    "KinematicRls",
    "SENSOR_FIELDS_WITHOUT_EFFECT",
    "TrajectoryConfig",
    "check_sensors",
    "load_kinematic_config",
    "normalize_kinematic",
    "validate",
]

#: Names accepted by KinematicExperimentConfig.estimator (the built-ins).
ESTIMATORS = ("ft", "gradient", "position", "rls")
#: Fields of SensorsConfig that model the joint torque, which the kinematic
#: experiment does not measure: anything but 0 is a config error.
SENSOR_FIELDS_WITHOUT_EFFECT = ("torque_noise_sigma", "torque_bias")
#: theta_hat(0) = [a1, a3, a5, d3, d5, d7] (m) of Section V-A.
PAPER_INITIAL_ESTIMATE = (0.05, 0.05, 0.05, 0.2, 0.19, 0.1)


@dataclass
class TrajectoryConfig:
    """The interval-excitation reference q_di = a_i cos(omega s(t) + b_i pi) + c_i.

    amplitude, phase and offset left empty are the robot's: the paper's
    (Section V-A) for Baxter; on another arm c_i = the ready pose, b_i = 2 i/N
    and a_i = min(1 rad, 0.2 range_i, the room to the nearer limit less 5 % of
    the range). Measured: lambda_min of the position form's D over one period
    is 1.5e-4 (Panda) and 6.2e-3 (UR5) with these, 1.3e-7 and 5.0e-6 with
    a_i = 0.3 rad, b_i = i/N.
    """

    #: a_i (rad); Section V-A.
    amplitude: list[float] = field(default_factory=list)
    #: b_i (units of pi); Section V-A.
    phase: list[float] = field(default_factory=list)
    #: c_i (rad); Section V-A.
    offset: list[float] = field(default_factory=list)
    #: omega (rad/s); 0.3 in the paper.
    frequency: float = PAPER_INTERVAL_EXCITATION["frequency"]
    #: (start, end) (s) of the moving intervals; the paper moves 0-12 s and 18-24 s.
    moving_intervals: list[list[float]] = field(
        default_factory=lambda: [
            list(i) for i in PAPER_INTERVAL_EXCITATION["moving_intervals"]
        ]
    )


@dataclass
class IntegratorConfig:
    """The Simulator's integrator (fields of pydrake's SimulatorConfig).

    With the discrete plant the only continuous state is the controller's PID
    integral (ki = 0 by default), so a fixed 1 ms explicit Euler step is exact
    enough and cheapest; with plant_time_step = 0 use e.g. runge_kutta3 with
    error control.
    """

    #: Drake integration scheme name.
    integration_scheme: str = "explicit_euler"
    #: Largest (or fixed) step (s).
    max_step_size: float = 1e-3
    #: Target accuracy with error control.
    accuracy: float = 1e-6
    #: Error-controlled steps.
    use_error_control: bool = False

    def to_simulator_config(self) -> SimulatorConfig:
        return SimulatorConfig(
            integration_scheme=self.integration_scheme,
            max_step_size=self.max_step_size,
            accuracy=self.accuracy,
            use_error_control=self.use_error_control,
            target_realtime_rate=0.0,
            publish_every_time_step=False,
        )


@dataclass
class KinematicExperimentConfig:
    """Every setting of the kinematic estimation run. Defaults: the paper's setup.

    Fields that depend on the arm (kp, kd, ki, initial_estimate, the
    trajectory's amplitude, phase, offset) left empty take the robot's values:
    the paper's for Baxter (``PAPER_*``), else the rules on each field.
    """

    #: The arm: a registered name or a mapping with the fields of RobotConfig.
    #: Baxter's parameters are the paper's DH lengths (BAXTER_DH); another arm's
    #: are the identifiable combinations of its joint-frame translations
    #: (drakeft.kinematics.JointFrameChain).
    robot: RobotConfig = field(default_factory=lambda: RobotConfig(name="baxter"))
    #: Which estimator: a registered name (drakeft.experiments.registry):
    #: "ft" (eq. 12 on the filtered velocity form), "gradient" (the Fig. 5
    #: baseline), "position" (eq. 12 on the position x = W theta + x0 itself:
    #: no filter; also identifies the base translation, which no velocity can
    #: see) or "rls" (recursive least squares on the position). Empty (unset):
    #: "ft" when the filtered form identifies every parameter of the robot's
    #: chain (Baxter's DH lengths: the paper), else "position"
    #: (drakeft.kinematics.velocity_unidentifiable; e.g. Panda and UR5, whose
    #: base translation no velocity sees). The choice is printed by
    #: ``drakeft run`` and recorded in metrics.json (``auto_settings``).
    #: A tagged estimator (KinematicFiniteTime, KinematicGradient,
    #: KinematicPosition, KinematicRls; drakeft.experiments.kinematic.estimators)
    #: is stored as its name, its gains in their fields here.
    estimator: str = ""
    #: Simulated time (s); 40 s in the paper's figures.
    duration: float = 40.0
    #: Period of the filter and estimator updates (s); 1 kHz control rate.
    time_step: float = 1e-3
    #: Gamma of eq. (12) (m/s); 0.025 in the paper.
    gain: float = 0.025
    #: vartheta, forgetting factor of eq. (10) (1/s); 0.015 in the paper.
    forgetting: float = 0.015
    #: l1, time constant of the filters of eq. (9) (s); 0.01 in the paper.
    filter_time_constant: float = 0.01
    #: theta_hat(0) (m); empty: the paper's [a1, a3, a5, d3, d5, d7] = [0.05,
    #: 0.05, 0.05, 0.2, 0.19, 0.1] for Baxter (Section V-A), the true values
    #: plus 0.05 m on every entry on another arm (at most 0.05 sqrt(H) m off,
    #: within reach of Gamma t).
    initial_estimate: list[float] = field(default_factory=list)
    #: Discretization of eq. (12): "implicit" (chattering-free) or "explicit".
    discretization: str = "implicit"
    #: Gamma_g of the gradient baseline (s): the best (smallest final
    #: ||theta_tilde|| at 40 s) of the sweep 10, 30, ..., 1e7 run by
    #: ``diagrams/kinematic_estimation.py --gradient-sweep`` (the backward-Euler
    #: step is stable at any gain; explicit Euler would diverge at this one).
    gradient_gain: float = 300000.0
    #: sigma of the measurement noise d = sigma w, w of power 1 dBW; 0 = off.
    noise_sigma: float = 0.0
    #: Seed of the diagram's random context (noise source).
    noise_seed: int = 0
    #: Seconds between noise samples (held in between).
    noise_sample_period: float = 1e-3
    #: Position gains of the InverseDynamicsController (1/s^2), per joint;
    #: empty: 100 on every joint.
    kp: list[float] = field(default_factory=list)
    #: Velocity gains of the InverseDynamicsController (1/s), per joint;
    #: empty: 20 on every joint.
    kd: list[float] = field(default_factory=list)
    #: Integral gains of the InverseDynamicsController (1/s^3), per joint;
    #: empty: 0 on every joint.
    ki: list[float] = field(default_factory=list)
    #: Time step of the simulated MultibodyPlant (s). 1 ms: a discrete plant
    #: stepped at the control rate, like the robot's servo loop; 0: a
    #: continuous plant integrated with ``integrator`` (about 5x slower).
    plant_time_step: float = 1e-3
    #: Enforce the model's joint position limits (the discrete plant does).
    #: The paper's reference drives e1 (joint 4) to -0.4 rad, 0.35 rad below
    #: Baxter's -0.05 rad limit; its Fig. 6 shows small tracking errors, so its
    #: simulation had no limit there. False (default) follows the paper; with
    #: True joint 4 rests on its limit and the inverse-dynamics coupling makes
    #: tracking errors of up to 0.3 rad on the other joints (the estimate
    #: still converges: T = D theta holds for any motion).
    enforce_joint_limits: bool = False
    #: Knot spacing (s) of the spline that feeds the reference to a C++
    #: TrajectorySource (q_d error ~1e-13 rad at 10 ms); 0: evaluate the exact
    #: IntervalExcitationSource LeafSystem in Python at every step instead.
    reference_knot_spacing: float = 0.01
    #: Period of the decimated logs used for figures (s).
    log_period: float = 0.01
    #: The joint sensors the estimation reads (drakeft.systems.sensors,
    #: wired by ``add_sensors`` between the plant and the KinematicRegressor);
    #: default ideal (the paper: exact q and qdot). ``encoder_resolution``
    #: (rad per count, a number or one per joint; 0 = exact) quantizes the q
    #: of W(q) and x0(q) while the measured x stays the true arm's, so the
    #: regression sees the encoder error as x(q) - x(q_m); ``velocity``
    #: (true | "difference", with ``velocity_time_constant`` s) is the qdot
    #: of the KinematicRegressor's ``velocity_regressor`` R = dW/dt, which
    #: no estimator of today reads (the filtered form takes R_f from
    #: differences of W: drakeft/systems/kinematic.py), so it changes no
    #: estimate unless the controller reads it too (controller_sensors);
    #: ``delay_steps`` = d (+ ``jitter_steps``) delays q, not x:
    #: the estimator's sample k pairs x_k with q_k-1-d (SampleDelay's own
    #: sampling adds a period; d = 0 without jitter adds no sampler), and
    #: ``seed`` draws the jitter (+ 1). The batch
    #: floor is computed on the same measured q. The position noise keeps its
    #: own fields (noise_sigma, noise_seed). The torque fields
    #: (SENSOR_FIELDS_WITHOUT_EFFECT) must stay 0. The controller reads the
    #: plant's exact state unless ``controller_sensors``.
    sensors: SensorsConfig = field(default_factory=SensorsConfig)
    #: The InverseDynamicsController reads the measured state of ``sensors``
    #: too (true), so quantized q and a differenced velocity change the
    #: motion, or the plant's exact state (false, default: the robot's own
    #: servo loop, as in the paper).
    controller_sensors: bool = False
    #: The reference trajectory.
    trajectory: TrajectoryConfig = field(default_factory=TrajectoryConfig)
    #: Integrator of the continuous states (see IntegratorConfig).
    integrator: IntegratorConfig = field(default_factory=lambda: IntegratorConfig())

    def __post_init__(self):
        if isinstance(self.estimator, KinematicEstimatorConfig):
            # A tagged estimator: its name, its gains in the flat fields.
            self.estimator, values = flatten_estimator(self.estimator)
            for name, value in values.items():
                setattr(self, name, value)
        if isinstance(self.robot, str):
            self.robot = RobotConfig(name=self.robot)
        elif isinstance(self.robot, dict):
            self.robot = RobotConfig(**self.robot)
        if isinstance(self.sensors, dict):
            self.sensors = SensorsConfig(**self.sensors)

    def validate(
        self, num_joints: int | None = None, num_parameters: int | None = None
    ) -> None:
        """Raises ValueError naming the offending field (see :func:`validate`)."""
        validate(self, num_joints, num_parameters)


def validate(
    config: KinematicExperimentConfig,
    num_joints: int | None = None,
    num_parameters: int | None = None,
) -> None:
    """Checks every field of ``config``; a config that passes builds and runs.

    Vectors that are set must have ``num_joints`` entries (default: the
    robot's, which this loads); initial_estimate ``num_parameters`` (default:
    the robot's chain's).

    Raises:
        drakeft.validation.FieldError (a ValueError): the first bad field, as
            ``FIELD: expected ..., got ...``.
        drakeft.robots.RobotError: a robot that does not load.
    """
    from pydrake.systems.analysis import GetIntegrationSchemes

    from drakeft.experiments.registry import kinematic_estimators

    if num_joints is None:
        num_joints = load_robot(config.robot).num_joints
    n = num_joints
    if config.estimator != "":  # empty: the robot's default (see the field)
        v.choice("estimator", config.estimator, kinematic_estimators())
    for name in (
        "duration",
        "time_step",
        "gain",
        "forgetting",
        "filter_time_constant",
        "gradient_gain",
        "noise_sample_period",
        "log_period",
    ):
        v.positive(name, getattr(config, name))
    for name in ("reference_knot_spacing", "plant_time_step", "noise_sigma"):
        v.nonnegative(name, getattr(config, name))
    v.integer("noise_seed", config.noise_seed, low=0, high=2**32)
    v.choice("discretization", config.discretization, ("implicit", "explicit"))
    if not isinstance(config.enforce_joint_limits, bool):
        raise v.FieldError(
            "enforce_joint_limits", "true or false", config.enforce_joint_limits
        )

    def optional_vector(field, value, size, **kw):
        # Empty: the robot's value (see the field).
        if not (isinstance(value, list | tuple) and len(value) == 0):
            v.vector(field, value, size, **kw)

    # InverseDynamicsController: kp, kd > 0; the integral gains >= 0.
    optional_vector("kp", config.kp, n, low=0.0)
    optional_vector("kd", config.kd, n, low=0.0)
    optional_vector("ki", config.ki, n, low=0.0, strict=False)
    if config.initial_estimate:
        if num_parameters is None:
            num_parameters = chain_num_parameters(config.robot)
        v.vector("initial_estimate", config.initial_estimate, num_parameters)
    traj = config.trajectory
    for name in ("amplitude", "phase", "offset"):
        optional_vector(f"trajectory.{name}", getattr(traj, name), n)
    v.positive("trajectory.frequency", traj.frequency)
    intervals = traj.moving_intervals
    expected = "sorted, disjoint [start, end] pairs (s) with 0 <= start < end"
    if not isinstance(intervals, list):
        raise v.FieldError("trajectory.moving_intervals", expected, intervals)
    previous_end = 0.0
    for i, pair in enumerate(intervals):
        field_i = f"trajectory.moving_intervals[{i}]"
        if not isinstance(pair, list | tuple) or len(pair) != 2:
            raise v.FieldError(field_i, "a [start, end] pair (s)", pair)
        start = v.nonnegative(f"{field_i}[0]", pair[0])
        end = v.number(f"{field_i}[1]", pair[1])
        if not end > start:
            raise v.FieldError(field_i, "start < end", list(pair))
        if start < previous_end:
            raise v.FieldError(field_i, "to start after the previous end", list(pair))
        previous_end = end
    check_sensors(config.sensors, load_robot(config.robot))
    if not isinstance(config.controller_sensors, bool):
        raise v.FieldError(
            "controller_sensors", "true or false", config.controller_sensors
        )
    integ = config.integrator
    schemes = [s for s in GetIntegrationSchemes() if s != "cenic"]
    v.choice("integrator.integration_scheme", integ.integration_scheme, schemes)
    v.positive("integrator.max_step_size", integ.max_step_size)
    v.positive("integrator.accuracy", integ.accuracy)
    if not isinstance(integ.use_error_control, bool):
        raise v.FieldError(
            "integrator.use_error_control", "true or false", integ.use_error_control
        )


def check_sensors(sensors: SensorsConfig, model) -> None:
    """Checks the ``sensors:`` block against the robot (a RobotModel).

    Raises:
        drakeft.validation.FieldError: the first bad field, e.g.
            ``sensors.encoder_resolution[3]: expected at most the range of
            joint 'left_e1' (2.67), got 3.0`` (a quantization coarser than
            a joint's range), or a torque field that is not 0.
    """
    if not isinstance(sensors, SensorsConfig):
        raise v.FieldError("sensors", "a mapping of SensorsConfig fields", sensors)
    n = int(model.num_joints)
    for name in SENSOR_FIELDS_WITHOUT_EFFECT:
        value = getattr(sensors, name)
        values = value if isinstance(value, list | tuple) else [value]
        if not all(isinstance(x, int | float) and x == 0 for x in values):
            raise v.FieldError(
                f"sensors.{name}",
                "0 (the kinematic experiment measures no joint torque)",
                value,
            )
    res = sensors.encoder_resolution
    if isinstance(res, list | tuple):
        res = v.vector(
            "sensors.encoder_resolution", list(res), n, low=0.0, strict=False
        )
    else:
        res = [v.nonnegative("sensors.encoder_resolution", res)] * n
    span = np.asarray(model.position_upper, float) - np.asarray(
        model.position_lower, float
    )
    for i, (r, s) in enumerate(zip(res, span, strict=True)):
        if np.isfinite(s) and r > s:
            field_i = (
                f"sensors.encoder_resolution[{i}]"
                if isinstance(sensors.encoder_resolution, list | tuple)
                else "sensors.encoder_resolution"
            )
            raise v.FieldError(
                field_i,
                f"at most the range of joint '{model.joint_names[i]}' ({s:.3g})",
                r,
            )
    if sensors.velocity is not True and sensors.velocity != "difference":
        raise v.FieldError("sensors.velocity", "true or 'difference'", sensors.velocity)
    v.nonnegative("sensors.velocity_time_constant", sensors.velocity_time_constant)
    v.integer("sensors.delay_steps", sensors.delay_steps, low=0)
    v.integer("sensors.jitter_steps", sensors.jitter_steps, low=0)
    v.integer("sensors.seed", sensors.seed, low=0, high=2**63 - 1)


def load_kinematic_config(
    filename: str | Path | None = None, overrides: dict | None = None
) -> KinematicExperimentConfig:
    """Loads a KinematicExperimentConfig from YAML through the one experiment
    loader (drakeft.experiments.loader, as ``drakeft.configs.load_config``
    does), then applies field overrides."""
    if filename is not None:
        try:
            return load_mapping(
                read_mapping(filename),
                filename,
                KinematicExperimentConfig,
                validate,
                normalize_kinematic,
                **(overrides or {}),
            )
        except ValueError as e:  # a ConfigError: keep the plain message
            raise ValueError(str(e)) from e
    config = KinematicExperimentConfig()
    if overrides:
        config = dataclasses.replace(config, **overrides)
    config.validate()
    return config
