r"""One benchmark cell: a Drake simulation of a pure identification run.

Diagram (one per cell; everything but the estimator is the same for every cell
of one robot, sensor entry and seed)::

    FourierTrajectorySource --desired_state, desired_acceleration-->
        InverseDynamicsController (Drake, exact rigid-body model)
        [+ JointTermFeedforward fed the true friction / armature] --> applied
    applied --[CoulombFriction]--> plant (continuous; joint damping, armature)
    plant state, plant generalized_acceleration, measured torque -->
        AccelerationRegressor | FilteredRegressor --regressor, torque-->
        EstimatorSystem(estimator), BatchLeastSquares (all samples; settled)

A torque-noise-only sensor entry (the first benchmark's): measured torque =
applied torque + sigma * RandomSource (Gaussian, held 1 period;
drakeft.systems.sensors.add_additive_noise), the exact state and acceleration,
the robot's inertial base parameters. Any other entry is declared as the
dynamic experiment declares it (drakeft.campaigns.settings.dynamic_config):
the plant's joint terms and the estimator's model of them are the dynamic
experiment's (drakeft.experiments.dynamic.joint_terms), the measurements its
sensor blocks (drakeft.systems.sensors.add_sensors, seeded by the cell's
seed), the regressor the entry's, and the arm starts on the reference.

The controller is Drake's InverseDynamicsController on the true model, plus
the true joint torques at the reference when the entry declares friction or
armature (the parameters never feed back: the run isolates the estimator; the
FT *controller* of the paper is not in the loop). The plant is continuous,
integrated by fixed-step RK2 at the sensor period (the grid's
sensor_time_step, default the estimator period).

Metrics of a cell (the columns of results.csv):

- ``final_rel_error``: ||Phi_hat(T) - Phi_r|| / ||Phi_r|| over the inertial
  base parameters (with joint terms: the estimate's inertial entries);
- ``estimator_final_rel_error``: the same over all of the estimator's
  parameters (friction, armature included); the convergence curve and the
  settling times are of this error;
- ``batch_ls_settled_rel_error``: the batch least squares of the samples from
  min(SETTLED_START, T/2) on (columns scaled): the cell's floor;
  ``floor_ratio`` = estimator_final_rel_error / that floor;
- ``time_to_rel_error_5pct`` / ``_1pct``: the settling time, the first logged time
  after which the relative error stays at or below 5 % / 1 % until T (NaN if not);
- ``torque_rmse_validation`` (N m): RMS over joints and samples of
  S_val (Phi_hat(T) - Phi_r) on a held-out trajectory: the same Fourier path at
  0.7x speed (period 5/0.7 s; other velocities and accelerations), noise-free;
- ``batch_ls_rel_error``: the relative error of the batch least-squares fit of all
  the samples the estimator saw (the floor of a method that keeps all the data);
- ``update_cost_us``: mean wall time of one EstimatorSystem update event in the
  run: evaluating its inputs (the regressor block, and with it the plant's forward
  dynamics for the acceleration, when no other block did so first in that step)
  and the estimator's step. It includes the machine's load; the estimator step
  alone is measured by benchmarks/bench_estimators.py;
- ``wall_time_s``, ``cpu_time_s``: the cell's wall and CPU time (build,
  simulate, metrics); ``settings``: the chosen settings
  (drakeft.campaigns.settings.settings_text);
- ``diverged``: the final estimate is not finite or its relative error > 10.
"""

from __future__ import annotations

import functools
import math
import time
import traceback
import types

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.controllers import InverseDynamicsController
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from drakeft.campaigns.blocks import BatchLeastSquares
from drakeft.campaigns.config import Cell
from drakeft.campaigns.settings import settings_text
from drakeft.excitation import FourierExcitation
from drakeft.online.registry import make_estimator
from drakeft.resources import data_path
from drakeft.robots import load_robot
from drakeft.systems.estimators import EstimatorSystem
from drakeft.systems.excitation import FourierTrajectorySource
from drakeft.systems.regressors import AccelerationRegressor, FilteredRegressor
from drakeft.systems.sensors import add_additive_noise

__all__ = ["DIVERGED_REL_ERROR", "LOG_PERIOD", "run_cell"]

#: Relative error above which a run counts as diverged.
DIVERGED_REL_ERROR = 10.0
#: Period of the logged estimate (s): the convergence curves and settling times.
LOG_PERIOD = 0.05
#: Inverse-dynamics tracking gains (1/s^2, 1/s): critically damped at 20 rad/s.
KP, KD = 400.0, 40.0
VALIDATION_SPEED = 0.7
#: The settled window starts here (s), or at half a shorter run (the dynamic
#: experiment's tracking window).
SETTLED_START = 5.0
#: lambda of the true joint-term feedforward's reference velocity (1/s).
FEEDFORWARD_LAMBDA = 5.0


@functools.lru_cache(maxsize=16)
def robot_data(robot: str, spec=None, excitation_file: str = ""):
    """(model, excitation, S_validation), built once per worker: the robot's
    drakeft.robots.RobotModel (``spec``, a RobotConfig, or the registered name
    ``robot``), its excitation (``excitation_file``, or the robot's shipped one:
    the paper's for Baxter) and the inertial validation regressor."""
    model = load_robot(robot if spec is None else spec)
    excitation = FourierExcitation.load(_excitation_path(robot, spec, excitation_file))
    if excitation.num_joints != model.num_joints:
        raise ValueError(
            f"the excitation has {excitation.num_joints} joints, robot {robot} has "
            f"{model.num_joints}"
        )
    S_val = model.base.reduce(model.regressor.regressor_batch(*_validation(excitation)))
    return model, excitation, S_val


def _excitation_path(robot, spec, excitation_file: str):
    if excitation_file:
        return excitation_file
    if robot == "baxter" and spec is None:
        return data_path("diagrams/dynamic_excitation.yaml")
    from drakeft.experiments.dynamic.paths import excitation_path

    holder = types.SimpleNamespace(
        robot=robot if spec is None else spec, excitation_file=""
    )
    return str(excitation_path(holder))


def _validation(excitation):
    """(Q, V, A) of the held-out path: the reference at VALIDATION_SPEED."""
    period = excitation.period / VALIDATION_SPEED
    t = np.arange(0.0, period, 5e-3) * VALIDATION_SPEED
    Q, V, A = excitation.evaluate_batch(t)
    return Q, V * VALIDATION_SPEED, A * VALIDATION_SPEED**2


def settling_time(times: np.ndarray, errors: np.ndarray, threshold: float) -> float:
    """First time after which errors stay <= threshold to the end (NaN if never)."""
    above = np.flatnonzero(~(errors <= threshold))
    if above.size == 0:
        return float(times[0])
    if above[-1] == errors.size - 1:
        return math.nan
    return float(times[above[-1] + 1])


def _estimator_model(cell: Cell, model):
    """(config, model, base, truth, selection, coulomb, S_val) of the cell's
    estimator: the robot's inertial base parameters for a torque-noise-only
    entry (config None), else the dynamic experiment's model of the declared
    joint terms (drakeft.experiments.dynamic.joint_terms) and its truth."""
    settings = cell.sensor_settings
    if settings.legacy:
        return None, model.regressor, model.base, model.phi_r, None, None
    from drakeft.campaigns.settings import dynamic_config
    from drakeft.experiments.dynamic.joint_terms import joint_terms
    from drakeft.experiments.robot import experiment_robot

    config = dynamic_config(
        cell.robot if cell.robot_spec is None else cell.robot_spec,
        settings,
        num_joints=int(model.num_joints),
        duration=cell.duration,
        time_step=cell.time_step,
        sensor_step=cell.sensor_step,
        excitation_file=cell.excitation_file,
        seed=int(cell.seed),
    )
    robot = experiment_robot(config.robot, config.base_samples, config.base_seed)
    terms = joint_terms(config, robot)
    if terms.model is None:
        return config, model.regressor, model.base, model.phi_r, None, None
    return config, terms.model, terms.base, terms.phi_r, terms, terms.coulomb


def _add_plant(builder, model, config):
    """The continuous plant (with the declared viscous friction and armature)."""
    if config is None or not (
        any(x > 0 for x in config.friction.viscous)
        or any(x > 0 for x in config.armature)
    ):
        return builder.AddNamedSystem("plant", model.make_plant())
    from pydrake.multibody.plant import MultibodyPlant

    from drakeft.experiments.dynamic.joint_terms import set_plant_joint_terms

    plant = MultibodyPlant(0.0)
    model.add_to(plant)
    set_plant_joint_terms(plant, model, config)
    plant.Finalize()
    return builder.AddNamedSystem("plant", plant)


def _simulate(cell: Cell) -> dict:
    t_wall = time.perf_counter()
    cpu0 = time.process_time()
    model, excitation, S_val = robot_data(
        cell.robot, cell.robot_spec, cell.excitation_file
    )
    config, est_model, est_base, truth, terms, coulomb = _estimator_model(cell, model)
    if terms is not None:
        S_val = est_base.reduce(est_model.regressor_batch(*_validation(excitation)))
    p = truth.size
    h = cell.time_step
    hs = cell.sensor_step
    n_out = model.num_joints
    estimator = make_estimator(
        cell.spec,
        p,
        n_out,
        initial_estimate=(
            cell.initial_fraction * truth if cell.initial_fraction != 0.0 else None
        ),
    )
    # Compile (or load from numba's cache) before the timed run: one throw-away step.
    scratch = estimator.initial_state()
    estimator.step(scratch, h, np.ones((n_out, p)), np.ones(n_out))
    builder = DiagramBuilder()
    plant = _add_plant(builder, model, config)
    n = plant.num_positions()
    source = builder.AddNamedSystem("reference", FourierTrajectorySource(excitation))
    controller = builder.AddNamedSystem(
        "controller",
        InverseDynamicsController(
            model.make_plant(), np.full(n, KP), np.zeros(n), np.full(n, KD), True
        ),
    )
    builder.Connect(
        plant.get_state_output_port(), controller.get_input_port_estimated_state()
    )
    builder.Connect(
        source.GetOutputPort("desired_state"), controller.get_input_port_desired_state()
    )
    builder.Connect(
        source.GetOutputPort("desired_acceleration"),
        controller.get_input_port_desired_acceleration(),
    )
    applied = controller.get_output_port_control()
    if terms is not None:
        applied = _add_joint_term_feedforward(builder, terms, truth, hs, applied)
        for port, name in (
            (plant.get_state_output_port(), "estimated_state"),
            (source.GetOutputPort("desired_state"), "desired_state"),
            (source.GetOutputPort("desired_acceleration"), "desired_acceleration"),
        ):
            builder.Connect(
                port, builder.GetSubsystemByName("true_joint_terms").GetInputPort(name)
            )
    if coulomb is not None:
        from drakeft.systems.friction import CoulombFriction

        block = builder.AddNamedSystem(
            "coulomb_friction",
            CoulombFriction(
                coulomb,
                config.friction.coulomb_velocity,
                num_positions=n,
                num_velocities=plant.num_velocities(),
            ),
        )
        builder.Connect(applied, block.get_input_port_actuation())
        builder.Connect(
            plant.get_state_output_port(), block.get_input_port_estimated_state()
        )
        builder.Connect(
            block.get_output_port_actuation(), plant.get_actuation_input_port()
        )
    else:
        builder.Connect(applied, plant.get_actuation_input_port())
    state = plant.get_state_output_port()
    measured = applied
    if config is None:
        sigma = cell.sensor_settings.torque_noise_sigma
        if sigma > 0:
            measured, _ = add_additive_noise(
                builder, measured, sigma, h, name="torque_noise"
            )
    elif not config.sensors.is_ideal():
        from drakeft.systems.sensors import add_sensors

        signals = add_sensors(
            builder, plant, config.sensors, hs, torque_port=applied, measure_state=False
        )
        state, measured = signals.estimator_state, signals.estimator_torque
    if cell.sensor_settings.regressor == "filtered":
        reg = builder.AddNamedSystem(
            "regressor",
            FilteredRegressor(
                est_model,
                est_base,
                time_constant=cell.filter_time_constant,
                time_step=hs,
            ),
        )
    else:
        reg = builder.AddNamedSystem(
            "regressor", AccelerationRegressor(est_model, est_base)
        )
        builder.Connect(
            plant.get_generalized_acceleration_output_port(),
            reg.get_input_port_generalized_acceleration(),
        )
    builder.Connect(state, reg.get_input_port_estimated_state())
    builder.Connect(measured, reg.get_input_port_actuation())
    est = builder.AddNamedSystem("estimator", EstimatorSystem(estimator, h))
    batch = builder.AddNamedSystem("batch_least_squares", BatchLeastSquares(p, n, h))
    settled_start = min(SETTLED_START, 0.5 * cell.duration)
    settled = builder.AddNamedSystem(
        "settled_least_squares", BatchLeastSquares(p, n, h, start=settled_start)
    )
    for sink in (est, batch, settled):
        builder.Connect(
            reg.get_output_port_regressor(), sink.get_input_port_regressor()
        )
        builder.Connect(reg.get_output_port_torque(), sink.get_input_port_torque())
    logger = LogVectorOutput(
        est.get_output_port_estimated_parameters(), builder, LOG_PERIOD
    )
    diagram = builder.Build()
    simulator = Simulator(diagram)
    ApplySimulatorConfig(
        SimulatorConfig(
            integration_scheme="runge_kutta2",
            max_step_size=hs,
            use_error_control=False,
            target_realtime_rate=0.0,
            publish_every_time_step=False,
        ),
        simulator,
    )
    context = simulator.get_mutable_context()
    diagram.SetRandomContext(context, RandomGenerator(int(cell.seed)))
    if config is not None:
        # The arm starts on the reference (as the dynamic experiment's), so a
        # cell has no start-up transient the reference does not have.
        q0, v0, _ = excitation.evaluate(0.0)
        plant_context = plant.GetMyMutableContextFromRoot(context)
        plant.SetPositions(plant_context, q0)
        plant.SetVelocities(plant_context, v0)
    simulator.Initialize()
    simulator.AdvanceTo(cell.duration)

    log = logger.FindLog(context)
    times = log.sample_times()
    estimates = log.data()  # (P, K)
    norm = np.linalg.norm(truth)
    errors = np.linalg.norm(estimates - truth[:, None], axis=0) / norm
    est_context = est.GetMyContextFromRoot(context)
    final = np.array(est.get_output_port_estimated_parameters().Eval(est_context))
    final_err = float(np.linalg.norm(final - truth) / norm)
    if terms is not None:
        # The inertial base parameters: the controller's (the selected entries).
        inertial = terms.selection @ truth
        inertial_err = float(
            np.linalg.norm(terms.selection @ final - inertial)
            / np.linalg.norm(inertial)
        )
    else:
        inertial_err = final_err
    ls = batch.solve(batch.GetMyContextFromRoot(context))
    ls_settled = settled.solve(settled.GetMyContextFromRoot(context), scaled=True)
    floor = float(np.linalg.norm(ls_settled - truth) / norm)
    rejected = float(est.get_output_port_status().Eval(est_context)[0])
    excitation_value = float(est.get_output_port_excitation().Eval(est_context)[0])
    timing = est.timing
    finite = bool(np.all(np.isfinite(final)))
    diverged = (not finite) or final_err > DIVERGED_REL_ERROR
    row = {
        "final_rel_error": inertial_err if finite else math.inf,
        "time_to_rel_error_5pct": settling_time(times, errors, 0.05),
        "time_to_rel_error_1pct": settling_time(times, errors, 0.01),
        "torque_rmse_validation": (
            float(np.sqrt(np.mean((S_val @ (final - truth)) ** 2)))
            if finite
            else math.inf
        ),
        "batch_ls_rel_error": float(np.linalg.norm(ls - truth) / norm),
        "update_cost_us": 1e6 * timing["update"] / max(timing["calls"], 1),
        "rejected_samples": rejected,
        "excitation": excitation_value,
        "estimator_final_rel_error": final_err if finite else math.inf,
        "batch_ls_settled_rel_error": floor,
        "floor_ratio": (final_err / floor if finite and floor > 0 else math.inf),
        "num_parameters": float(p),
        "settings": settings_text(cell.settings),
        "diverged": diverged,
        "error": (
            f"diverged: final relative error {final_err:.3g}" if diverged else ""
        ),
    }
    row["cpu_time_s"] = time.process_time() - cpu0
    row["wall_time_s"] = time.perf_counter() - t_wall
    curve = np.vstack([times, errors])
    return row, curve


def _add_joint_term_feedforward(builder, terms, truth, time_step, command):
    """The true joint torques at the reference (friction, armature: the
    controller's exact model of the plant, as the InverseDynamicsController's
    of the rigid body), added to ``command``; returns the sum's port. The
    block is the FT controller's JointTermFeedforward, fed the true
    parameters."""
    from pydrake.systems.primitives import Adder, ConstantVectorSource

    from drakeft.systems.controllers import JointTermFeedforward

    block = builder.AddNamedSystem(
        "true_joint_terms",
        JointTermFeedforward(
            terms.model, terms.base, lambda_=FEEDFORWARD_LAMBDA, time_step=time_step
        ),
    )
    values = builder.AddNamedSystem("true_parameters", ConstantVectorSource(truth))
    builder.Connect(values.get_output_port(), block.get_input_port_estimator())
    n = block.law.num_joints
    adder = builder.AddNamedSystem("command", Adder(2, n))
    builder.Connect(command, adder.get_input_port(0))
    builder.Connect(block.get_output_port_actuation(), adder.get_input_port(1))
    return adder.get_output_port()


def run_cell(cell: Cell) -> tuple[dict, np.ndarray | None]:
    """Runs one cell; never raises. Returns (row, curve) where row holds the
    cell's labels and metrics (``error`` = the reason when it failed) and curve is
    [t; relative error] (2, K) at LOG_PERIOD, or None if it failed."""
    t0 = time.perf_counter()
    try:
        metrics, curve = _simulate(cell)
    except Exception as e:  # recorded as a failed cell; the campaign goes on
        last = traceback.extract_tb(e.__traceback__)[-1]
        reason = (
            f"{type(e).__name__}: {e} ({last.filename.split('/')[-1]}:{last.lineno})"
        )
        metrics = {
            "final_rel_error": math.nan,
            "time_to_rel_error_5pct": math.nan,
            "time_to_rel_error_1pct": math.nan,
            "torque_rmse_validation": math.nan,
            "batch_ls_rel_error": math.nan,
            "update_cost_us": math.nan,
            "rejected_samples": math.nan,
            "excitation": math.nan,
            "estimator_final_rel_error": math.nan,
            "batch_ls_settled_rel_error": math.nan,
            "floor_ratio": math.nan,
            "num_parameters": math.nan,
            "settings": settings_text(cell.settings),
            "cpu_time_s": math.nan,
            "diverged": False,
            "error": " ".join(reason.split()),
            "wall_time_s": time.perf_counter() - t0,
        }
        curve = None
    return {**cell.labels, **metrics}, curve
