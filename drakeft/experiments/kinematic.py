"""Finite-time kinematic estimation of the Baxter DH lengths (Section V-A, Figs. 4-13).

``KinematicExperimentConfig`` holds every setting (defaults = the paper's setup),
``make_kinematic_diagram`` wires the Drake diagram, ``run_kinematic_experiment``
simulates it and returns the logged arrays and metrics, ``write_kinematic_figures``
draws the figures. The YAML holding the paper's gains is
``diagrams/kinematic_estimation.yaml``; load it with :func:`load_kinematic_config`.

Diagram (DESIGN.md):

    IntervalExcitationSource --desired_state, desired_acceleration-->
        InverseDynamicsController --generalized force--> Baxter MultibodyPlant
    plant state --> KinematicRegressor --position_regressor--> KinematicFilter
    plant state --> EndEffectorPositionSensor (+ RandomSource noise) --> KinematicFilter
    KinematicFilter --filtered_regressor, filtered_velocity--> estimator

Layer: builders. Imports systems and numerics.
"""

import dataclasses
import math
import multiprocessing
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.common.yaml import yaml_load_typed
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.controllers import InverseDynamicsController
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource

from drakeft import models
from drakeft.kinematics import BAXTER_DH, DHChain
from drakeft.progress import (
    DivergenceMonitor,
    ProgressMonitor,
    advance_or_diverge,
    bound_check,
    finite_check,
    port_value,
)
from drakeft.systems.kinematic import (
    FiniteTimeKinematicEstimator,
    GradientKinematicEstimator,
    KinematicFilter,
    KinematicRegressor,
)
from drakeft.systems.sensors import (
    EndEffectorPositionSensor,
    add_position_noise,
)
from drakeft.systems.trajectories import (
    PAPER_INTERVAL_EXCITATION,
    IntervalExcitationSource,
    interval_excitation_trajectory,
)
from drakeft.visualization import add_meshcat_visualizer

__all__ = [
    "ESTIMATORS",
    "IntegratorConfig",
    "KinematicExperimentConfig",
    "TrajectoryConfig",
    "gradient_gain_sweep",
    "load_kinematic_config",
    "make_kinematic_diagram",
    "run_kinematic_experiment",
    "run_kinematic_experiments",
    "theorem1_bound",
    "write_kinematic_figures",
]

#: Names accepted by KinematicExperimentConfig.estimator.
ESTIMATORS = ("ft", "gradient")


@dataclass
class TrajectoryConfig:
    """The interval-excitation reference q_di = a_i cos(omega s(t) + b_i pi) + c_i."""

    #: a_i (rad); Section V-A.
    amplitude: list[float] = field(
        default_factory=lambda: list(PAPER_INTERVAL_EXCITATION["amplitude"])
    )
    #: b_i (units of pi); Section V-A.
    phase: list[float] = field(
        default_factory=lambda: list(PAPER_INTERVAL_EXCITATION["phase"])
    )
    #: c_i (rad); Section V-A.
    offset: list[float] = field(
        default_factory=lambda: list(PAPER_INTERVAL_EXCITATION["offset"])
    )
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
    """Every setting of the kinematic estimation run. Defaults: the paper's setup."""

    #: Which estimator: "ft" (eq. 12) or "gradient" (the Fig. 5 baseline).
    estimator: str = "ft"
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
    #: theta_hat(0) = [a1, a3, a5, d3, d5, d7] (m); Section V-A.
    initial_estimate: list[float] = field(
        default_factory=lambda: [0.05, 0.05, 0.05, 0.2, 0.19, 0.1]
    )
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
    #: Position gains of the InverseDynamicsController (1/s^2), per joint.
    kp: list[float] = field(default_factory=lambda: [100.0] * 7)
    #: Velocity gains of the InverseDynamicsController (1/s), per joint.
    kd: list[float] = field(default_factory=lambda: [20.0] * 7)
    #: Integral gains of the InverseDynamicsController (1/s^3), per joint.
    ki: list[float] = field(default_factory=lambda: [0.0] * 7)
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
    #: The reference trajectory.
    trajectory: TrajectoryConfig = field(default_factory=TrajectoryConfig)
    #: Integrator of the continuous states (see IntegratorConfig).
    integrator: IntegratorConfig = field(default_factory=lambda: IntegratorConfig())

    def validate(self) -> None:
        """Raises ValueError naming the offending field (see :func:`validate`)."""
        validate(self)


#: Period of the divergence checks during a run (simulated s). One round of
#: checks took 0.1-0.3 ms of wall time on the FT run (loaded machine): about
#: 1 % of the run at 20 rounds per simulated second. A block that meets a
#: non-finite value between checks raises, and that counts as divergence too.
DIVERGENCE_CHECK_PERIOD = 0.05
#: A run has diverged when a joint's tracking error |q_i - q_d,i| exceeds this
#: (rad), or when the state or the estimate is not finite.
DIVERGENCE_TRACKING_ERROR = math.pi


def validate(config: KinematicExperimentConfig) -> None:
    """Checks every field of ``config``; a config that passes builds and runs.

    Raises:
        drakeft.validation.FieldError (a ValueError): the first bad field, as
            ``FIELD: expected ..., got ...``.
    """
    from pydrake.systems.analysis import GetIntegrationSchemes

    from drakeft import validation as v

    n = len(models.BAXTER_JOINTS)
    v.choice("estimator", config.estimator, ESTIMATORS)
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
    for name in ("enforce_joint_limits",):
        if not isinstance(getattr(config, name), bool):
            raise v.FieldError(name, "true or false", getattr(config, name))
    # InverseDynamicsController: kp, kd > 0; the integral gains >= 0.
    v.vector("kp", config.kp, n, low=0.0)
    v.vector("kd", config.kd, n, low=0.0)
    v.vector("ki", config.ki, n, low=0.0, strict=False)
    v.vector("initial_estimate", config.initial_estimate, BAXTER_DH.num_parameters)
    traj = config.trajectory
    for name in ("amplitude", "phase", "offset"):
        v.vector(f"trajectory.{name}", getattr(traj, name), n)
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
    integ = config.integrator
    schemes = [s for s in GetIntegrationSchemes() if s != "cenic"]
    v.choice("integrator.integration_scheme", integ.integration_scheme, schemes)
    v.positive("integrator.max_step_size", integ.max_step_size)
    v.positive("integrator.accuracy", integ.accuracy)
    if not isinstance(integ.use_error_control, bool):
        raise v.FieldError(
            "integrator.use_error_control", "true or false", integ.use_error_control
        )


def load_kinematic_config(
    filename: str | Path | None = None, overrides: dict | None = None
) -> KinematicExperimentConfig:
    """Loads a KinematicExperimentConfig from YAML, then applies field overrides."""
    if filename is None:
        config = KinematicExperimentConfig()
    else:
        config = yaml_load_typed(
            schema=KinematicExperimentConfig, filename=str(filename)
        )
    if overrides:
        config = dataclasses.replace(config, **overrides)
    config.validate()
    return config


def make_kinematic_diagram(
    config: KinematicExperimentConfig, chain: DHChain = BAXTER_DH, meshcat=None
) -> tuple[Diagram, dict]:
    """Builds the kinematic-estimation diagram of ``config``.

    With a ``meshcat`` (pydrake.geometry.Meshcat), the plant is registered with a
    SceneGraph and a MeshcatVisualizer shows the arm.

    Returns:
        (diagram, handles): handles holds the subsystems ("plant", "controller",
        "sensor", "regressor", "filter", "estimator"), the exact reference
        "source" (an IntervalExcitationSource, in the diagram only if
        reference_knot_spacing = 0), and the
        loggers ("log_state", "log_desired", "log_estimate", "log_excitation",
        "log_residual", "log_information", "log_disturbance" if noisy,
        "log_rejected").
    """
    config.validate()
    builder = DiagramBuilder()
    if meshcat is None:
        plant = builder.AddNamedSystem("plant", MultibodyPlant(config.plant_time_step))
    else:
        plant, scene_graph = AddMultibodyPlantSceneGraph(
            builder, time_step=config.plant_time_step
        )
    instance = models.add_baxter(plant)
    if not config.enforce_joint_limits:
        for index in plant.GetJointIndices(instance):
            joint = plant.get_mutable_joint(index)
            if joint.num_positions() == 1:
                joint.set_position_limits([-np.inf], [np.inf])
    plant.Finalize()
    if meshcat is not None:
        add_meshcat_visualizer(builder, scene_graph, meshcat)
    # The paper's "internal position controller": inverse dynamics on the model.
    controller_plant = models.make_baxter_plant()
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
    builder.Connect(
        plant.get_state_output_port(), controller.get_input_port_estimated_state()
    )
    builder.Connect(desired_state, controller.get_input_port_desired_state())
    builder.Connect(
        desired_acceleration, controller.get_input_port_desired_acceleration()
    )
    builder.Connect(
        controller.get_output_port_control(), plant.get_actuation_input_port()
    )

    sensor = builder.AddNamedSystem(
        "sensor",
        EndEffectorPositionSensor(plant, models.DH_FRAME_0, models.END_EFFECTOR),
    )
    builder.Connect(plant.get_state_output_port(), sensor.get_input_port_state())
    measured = sensor.get_output_port_position()
    handles: dict = {}
    if config.noise_sigma > 0:
        measured, disturbance = add_position_noise(
            builder, measured, config.noise_sigma, config.noise_sample_period
        )
        handles["log_disturbance"] = LogVectorOutput(
            disturbance, builder, config.log_period
        )

    h = chain.num_parameters
    regressor = builder.AddNamedSystem("regressor", KinematicRegressor(chain))
    builder.Connect(
        plant.get_state_output_port(), regressor.get_input_port_estimated_state()
    )
    filt = builder.AddNamedSystem(
        "filter",
        KinematicFilter(h, config.filter_time_constant, config.time_step),
    )
    builder.Connect(
        regressor.get_output_port_position_regressor(),
        filt.get_input_port_position_regressor(),
    )
    builder.Connect(measured, filt.get_input_port_measured_position())
    if config.estimator == "ft":
        estimator = FiniteTimeKinematicEstimator(
            h,
            config.gain,
            config.forgetting,
            config.initial_estimate,
            config.time_step,
            config.discretization,
        )
    else:
        estimator = GradientKinematicEstimator(
            h,
            config.gradient_gain,
            config.forgetting,
            config.initial_estimate,
            config.time_step,
        )
    builder.AddNamedSystem("estimator", estimator)
    builder.Connect(
        filt.get_output_port_filtered_regressor(),
        estimator.get_input_port_filtered_regressor(),
    )
    builder.Connect(
        filt.get_output_port_filtered_velocity(),
        estimator.get_input_port_filtered_velocity(),
    )

    lp = config.log_period
    handles.update(
        plant=plant,
        controller_plant=controller_plant,
        source=source,
        controller=controller,
        sensor=sensor,
        regressor=regressor,
        filter=filt,
        estimator=estimator,
        log_state=LogVectorOutput(plant.get_state_output_port(), builder, lp),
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


def theorem1_bound(
    t: np.ndarray, lambda_min: np.ndarray, initial_error: float, gain: float
) -> tuple[float | None, float | None, float | None]:
    """Evaluates Theorem 1's bound t_a <= ||theta_tilde(0)|| lambda_max(Gamma^-1)
    / sigma + T_e on a logged run.

    For each candidate T_e on the log grid, sigma(T_e) = min over t in
    [T_e, t_end] of lambda_min(D(t)) (so D >= sigma I holds after T_e on this
    run); returns the smallest bound over T_e and its (T_e, sigma), or Nones if
    D never becomes positive definite.
    """
    lam = np.asarray(lambda_min, float)
    t = np.asarray(t, float)
    suffix_min = np.minimum.accumulate(lam[::-1])[::-1]
    ok = suffix_min > 0
    if not np.any(ok):
        return None, None, None
    bound = np.full(t.shape, np.inf)
    bound[ok] = initial_error / (gain * suffix_min[ok]) + t[ok]
    k = int(np.argmin(bound))
    return float(bound[k]), float(t[k]), float(suffix_min[k])


def divergence_checks(handles: dict) -> list:
    """The checks that stop a diverged run (see DivergenceMonitor): a finite
    plant state and estimate, and |q_i - q_d,i| <= DIVERGENCE_TRACKING_ERROR."""
    plant, controller = handles["plant"], handles["controller"]
    estimator = handles["estimator"]
    n = plant.num_positions()
    desired = controller.get_input_port_desired_state()

    def state(root):
        # The state itself: Eval of the state output port costs ~0.2 ms here.
        return plant.GetPositionsAndVelocities(plant.GetMyContextFromRoot(root))

    def tracking_error(root):
        x = state(root)
        xd = desired.Eval(controller.GetMyContextFromRoot(root))
        return x[:n] - xd[:n]

    return [
        finite_check("plant state", state),
        bound_check("q - q_d", "rad", tracking_error, DIVERGENCE_TRACKING_ERROR),
        finite_check(
            "estimated parameters",
            port_value(estimator.get_output_port_estimated_parameters(), estimator),
        ),
    ]


def run_kinematic_experiment(
    config: KinematicExperimentConfig,
    chain: DHChain = BAXTER_DH,
    monitor=None,
    meshcat=None,
) -> dict:
    """Simulates ``config`` and returns logged arrays (key "logs") and metrics.

    Metrics (all from the simulation): final_abs_error (m), time_to_1mm (s or
    None), theorem1_bound (s or None; FT only), wall_time_s, sim_time_s, plus
    diagnostics: max_error_growth (largest rise of ||theta_tilde|| above its
    running minimum, m), max_abs_error_after_30s (m, None for shorter runs),
    max_residual (max ||T - D theta|| on the decimated log), rejected_count
    (the estimator's), rejected_samples ({"filter": n, "estimator": n}), and
    diverged (None, or {"time": s, "reason": str} if the run was stopped early:
    the logs and metrics then cover the run up to that time).
    """
    wall_start = time.perf_counter()
    diagram, handles = make_kinematic_diagram(config, chain, meshcat=meshcat)
    simulator = Simulator(diagram)
    ApplySimulatorConfig(config.integrator.to_simulator_config(), simulator)
    if monitor is not None:
        monitor(simulator)
    context = simulator.get_mutable_context()
    diagram.SetRandomContext(context, RandomGenerator(int(config.noise_seed)))
    plant = handles["plant"]
    q0, qdot0, _ = handles["source"].evaluate(0.0)
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, q0)
    plant.SetVelocities(plant_context, qdot0)
    guard = DivergenceMonitor(divergence_checks(handles), DIVERGENCE_CHECK_PERIOD)
    guard.attach(simulator)
    sim_start = time.perf_counter()
    advance_or_diverge(simulator, config.duration, guard)
    sim_time = time.perf_counter() - sim_start

    def log(name):
        data = handles[name].FindLog(context)
        return data.sample_times().copy(), data.data().T.copy()

    t_est, theta_hat = log("log_estimate")
    t_log, state = log("log_state")
    _, desired = log("log_desired")
    _, excitation = log("log_excitation")
    _, residual = log("log_residual")
    _, information = log("log_information")
    _, rejected = log("log_rejected")
    theta_true = chain.theta
    err = theta_hat - theta_true
    err_norm = np.linalg.norm(err, axis=1)
    below = np.flatnonzero(err_norm < 1e-3)
    h = chain.num_parameters
    D = information[:, : h * h].reshape(-1, h, h)
    T = information[:, h * h :]
    true_residual = np.linalg.norm(T - D @ theta_true, axis=1)
    growth = float(np.max(err_norm - np.minimum.accumulate(err_norm)))
    after_30 = t_est >= 30.0 - 1e-9
    max_abs_error_after_30s = (
        float(np.abs(err[after_30]).max()) if np.any(after_30) else None
    )
    bound = None
    if config.estimator == "ft":
        bound, t_e, sigma = theorem1_bound(
            t_log, excitation[:, 0], float(err_norm[0]), config.gain
        )
    else:
        t_e = sigma = None
    logs = dict(
        t_estimate=t_est,
        theta_hat=theta_hat,
        t=t_log,
        q=state[:, :7],
        qdot=state[:, 7:],
        q_desired=desired[:, :7],
        qdot_desired=desired[:, 7:],
        excitation=excitation[:, 0],
        residual_norm=residual[:, 0],
        true_residual=true_residual,
    )
    if "log_disturbance" in handles:
        t_d, dist = log("log_disturbance")
        logs["t_disturbance"] = t_d
        logs["disturbance"] = dist
    return dict(
        config=config,
        logs=logs,
        theta_true=theta_true,
        parameter_names=chain.parameter_names,
        moving_intervals=handles["source"].moving_intervals,
        final_abs_error=np.abs(err[-1]),
        time_to_1mm=float(t_est[below[0]]) if below.size else None,
        theorem1_bound=bound,
        theorem1_T_e=t_e,
        # The FT law moves theta_hat at most Gamma per second: a lower bound.
        speed_limit_time_s=(
            float(err_norm[0] / config.gain) if config.estimator == "ft" else None
        ),
        theorem1_sigma=sigma,
        max_error_growth=growth,
        max_abs_error_after_30s=max_abs_error_after_30s,
        max_residual=float(true_residual.max()),
        rejected_count=int(rejected[-1, 0]),
        # Rejected samples of each block (issue 9): the filter and the
        # estimator hold their state on a sample they reject.
        rejected_samples={
            "filter": int(
                handles["filter"]
                .get_output_port_rejected_count()
                .Eval(handles["filter"].GetMyContextFromRoot(context))[0]
            ),
            "estimator": int(
                handles["estimator"]
                .get_output_port_rejected_count()
                .Eval(handles["estimator"].GetMyContextFromRoot(context))[0]
            ),
        },
        diverged=guard.diverged,
        sim_time_s=float(t_est[-1]),
        wall_time_s=time.perf_counter() - wall_start,
        simulate_wall_time_s=sim_time,
    )


_shared_progress = None


def _init_worker(progress) -> None:
    global _shared_progress
    _shared_progress = progress


def _run_worker(index: int, config: KinematicExperimentConfig) -> dict:
    """One run in a worker process; reports its simulated time if asked."""

    def attach(simulator):
        calls = [0]

        def monitor(context):
            calls[0] += 1
            if calls[0] % 200 == 0:
                _shared_progress[index] = context.get_time()

        simulator.set_monitor(monitor)

    result = run_kinematic_experiment(
        config, monitor=attach if _shared_progress is not None else None
    )
    if _shared_progress is not None:
        _shared_progress[index] = config.duration
    return result


def _draw_group_progress(label, progress, total, stop, stream) -> None:
    start = time.perf_counter()
    line = ProgressMonitor(label, total, stream=stream, force=True).line
    while not stop.wait(0.25):
        done = float(sum(progress[:]))
        stream.write("\r" + line(done, time.perf_counter() - start) + "\x1b[K")
        stream.flush()
    stream.write("\n")
    stream.flush()


def run_kinematic_experiments(
    configs: dict[str, KinematicExperimentConfig],
    jobs: int = 1,
    progress: bool = False,
    meshcat=None,
) -> dict[str, dict]:
    """Runs several configs, in ``jobs`` worker processes if jobs > 1.

    Each result's wall_time_s is measured in its own process. With ``progress``
    a live line (simulated time of all runs, realtime factor, ETA) goes to
    stderr; the workers report through shared memory. With a ``meshcat`` the
    runs go in this process, one after the other, so the arm can be shown.
    """
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs must be an integer >= 1, got {jobs!r}")
    for config in configs.values():
        config.validate()
    if jobs == 1 or len(configs) == 1 or meshcat is not None:
        results = {}
        for name, config in configs.items():
            monitor = ProgressMonitor(
                f"kinematic {name}", config.duration, force=progress
            )
            results[name] = run_kinematic_experiment(
                config, monitor=monitor.attach if progress else None, meshcat=meshcat
            )
            monitor.finish()
        return results
    context = multiprocessing.get_context("spawn")
    shared = context.Array("d", len(configs), lock=False) if progress else None
    stop = threading.Event()
    drawer = None
    if progress:
        total = sum(c.duration for c in configs.values())
        label = f"kinematic ({len(configs)} runs, {jobs} processes)"
        drawer = threading.Thread(
            target=_draw_group_progress, args=(label, shared, total, stop, sys.stderr)
        )
        drawer.start()
    try:
        pool = ProcessPoolExecutor(
            max_workers=jobs,
            mp_context=context,
            initializer=_init_worker,
            initargs=(shared,),
        )
        try:
            futures = {
                name: pool.submit(_run_worker, i, c)
                for i, (name, c) in enumerate(configs.items())
            }
            results = {name: f.result() for name, f in futures.items()}
        except BaseException:
            # Ctrl-C, SIGTERM, a failed run: stop the workers now instead of
            # waiting for their runs to end.
            for process in list(getattr(pool, "_processes", {}).values()):
                process.terminate()
            pool.shutdown(wait=True, cancel_futures=True)
            raise
        pool.shutdown(wait=True)
        return results
    finally:
        stop.set()
        if drawer is not None:
            drawer.join()


def gradient_gain_sweep(
    config: KinematicExperimentConfig, gains, jobs: int = 1
) -> dict:
    """Runs the gradient baseline for each gain; returns the table and the best.

    Best = smallest final ||theta_hat - theta|| (ties: the smaller gain).
    """
    configs = {
        f"{g:g}": dataclasses.replace(config, estimator="gradient", gradient_gain=g)
        for g in gains
    }
    results = run_kinematic_experiments(configs, jobs)
    rows = []
    for g, (name, r) in zip(gains, results.items(), strict=True):
        e = np.linalg.norm(r["logs"]["theta_hat"] - r["theta_true"], axis=1)
        rows.append(
            dict(
                gradient_gain=float(g),
                final_error_norm=float(e[-1]),
                final_max_abs_error=float(r["final_abs_error"].max()),
                time_to_1mm=r["time_to_1mm"],
                wall_time_s=r["wall_time_s"],
                name=name,
            )
        )
    best = min(rows, key=lambda row: (row["final_error_norm"], row["gradient_gain"]))
    return dict(
        duration=config.duration,
        criterion="smallest final ||theta_hat - theta||",
        rows=rows,
        best_gain=best["gradient_gain"],
    )


def write_kinematic_figures(
    results: dict[str, dict], out_dir: str | Path
) -> list[Path]:
    """Draws Figs. 4-13 equivalents from results keyed by run name; returns files.

    Expects run "ft" (and optionally "gradient" and "ft_sigma_<s>" runs).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    files: list[Path] = []

    def save(fig, name):
        path = out_dir / name
        fig.savefig(path, dpi=110)
        plt.close(fig)
        files.append(path)

    ft = results["ft"]
    logs = ft["logs"]
    names = ft["parameter_names"]
    intervals = ft["moving_intervals"]

    def shade(ax):
        for a, b in intervals:
            ax.axvspan(a, min(b, logs["t"][-1]), color="0.9", zorder=0)

    # Fig. 4: joint velocities with the excitation intervals shaded.
    fig, ax = plt.subplots(figsize=(8, 4))
    shade(ax)
    for i in range(7):
        ax.plot(logs["t"], logs["qdot"][:, i], label=f"$\\dot q_{i + 1}$")
    ax.set(
        xlabel="t (s)", ylabel="joint velocity (rad/s)", title="Fig. 4: inputs with IE"
    )
    ax.legend(ncol=4, fontsize=8)
    save(fig, "fig04_joint_velocities.png")

    # Fig. 5: each DH estimate vs true, FT and gradient.
    fig, axes = plt.subplots(3, 2, figsize=(9, 8), sharex=True)
    for k, ax in enumerate(axes.T.ravel()):
        shade(ax)
        for key, style in (("ft", "-"), ("gradient", "-.")):
            if key in results:
                r = results[key]
                ax.plot(
                    r["logs"]["t_estimate"],
                    r["logs"]["theta_hat"][:, k],
                    style,
                    label="FT" if key == "ft" else "gradient",
                )
        ax.axhline(ft["theta_true"][k], color="k", ls="--", lw=1, label="true")
        ax.set_ylabel(f"{names[k]} (m)")
    axes[0, 0].legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle("Fig. 5: DH estimates, FT vs gradient")
    fig.tight_layout()
    save(fig, "fig05_estimates_ft_vs_gradient.png")

    # Fig. 5 (log scale): estimation error norm.
    fig, ax = plt.subplots(figsize=(8, 4))
    shade(ax)
    for key, r in results.items():
        e = np.linalg.norm(r["logs"]["theta_hat"] - r["theta_true"], axis=1)
        ax.semilogy(r["logs"]["t_estimate"], np.maximum(e, 1e-16), label=key)
    ax.axhline(1e-3, color="k", ls=":", lw=1)
    ax.set(xlabel="t (s)", ylabel="||theta_hat - theta|| (m)", title="Estimation error")
    ax.legend(fontsize=8)
    save(fig, "fig05b_error_norm.png")

    # Fig. 6: joint tracking errors.
    fig, ax = plt.subplots(figsize=(8, 4))
    shade(ax)
    for i in range(7):
        ax.plot(
            logs["t"], logs["q_desired"][:, i] - logs["q"][:, i], label=f"$e_{i + 1}$"
        )
    ax.set(xlabel="t (s)", ylabel="q_d - q (rad)", title="Fig. 6: tracking errors")
    ax.legend(ncol=4, fontsize=8)
    save(fig, "fig06_tracking_errors.png")

    # Fig. 7: lambda_min(D).
    fig, ax = plt.subplots(figsize=(8, 4))
    shade(ax)
    ax.plot(logs["t"], logs["excitation"])
    ax.set(xlabel="t (s)", ylabel="lambda_min(D)", title="Fig. 7: min eigenvalue of D")
    save(fig, "fig07_lambda_min_D.png")

    # Figs. 8-13: disturbance and estimates for each sigma.
    fig_no = 8
    for key in sorted(k for k in results if k.startswith("ft_sigma_")):
        r = results[key]
        sigma = key.removeprefix("ft_sigma_")
        lg = r["logs"]
        fig, ax = plt.subplots(figsize=(8, 4))
        for i, axis in enumerate("xyz"):
            ax.plot(lg["t_disturbance"], lg["disturbance"][:, i], lw=0.5, label=axis)
        ax.set(
            xlabel="t (s)",
            ylabel="d (m)",
            title=f"Fig. {fig_no}: disturbance, sigma = {sigma}",
        )
        ax.legend(fontsize=8)
        save(fig, f"fig{fig_no:02d}_disturbance_sigma_{sigma}.png")
        fig, axes = plt.subplots(3, 2, figsize=(9, 8), sharex=True)
        for k, ax in enumerate(axes.T.ravel()):
            shade(ax)
            ax.plot(lg["t_estimate"], lg["theta_hat"][:, k], label="FT")
            ax.axhline(r["theta_true"][k], color="k", ls="--", lw=1, label="true")
            ax.set_ylabel(f"{names[k]} (m)")
        axes[0, 0].legend(fontsize=8)
        for ax in axes[-1]:
            ax.set_xlabel("t (s)")
        fig.suptitle(f"Fig. {fig_no + 1}: DH estimates, sigma = {sigma}")
        fig.tight_layout()
        save(fig, f"fig{fig_no + 1:02d}_estimates_sigma_{sigma}.png")
        fig_no += 2
    return files
