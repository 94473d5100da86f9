r"""One benchmark cell: a Drake simulation of a pure identification run.

Diagram (one per cell; everything but the estimator is the same for every cell)::

    FourierTrajectorySource --desired_state, desired_acceleration-->
        InverseDynamicsController (Drake, exact model) --actuation--> plant
    plant state, plant generalized_acceleration, measured torque -->
        AccelerationRegressor --regressor, torque--> EstimatorSystem(estimator)
                                                 --> BatchLeastSquares
    measured torque = applied torque + sigma * RandomSource (Gaussian, held 1 period;
        drakeft.systems.sensors.add_additive_noise)

The controller is Drake's InverseDynamicsController on the true model (the
parameters never feed back: the run isolates the estimator; the FT *controller*
of the paper is not in the loop). The plant is continuous, integrated by fixed-step
RK2 at the estimator period. The torque the estimator sees is the applied torque
plus the sensor noise; its acceleration is the plant's (exact).

Metrics of a cell (the columns of results.csv):

- ``final_rel_error``: ||Phi_hat(T) - Phi_r|| / ||Phi_r||;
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
- ``wall_time_s``: the cell's wall time (build, simulate, metrics);
- ``diverged``: the final estimate is not finite or its relative error > 10.
"""

from __future__ import annotations

import functools
import math
import time
import traceback

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.controllers import InverseDynamicsController
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from drakeft.campaigns.blocks import BatchLeastSquares
from drakeft.campaigns.config import Cell
from drakeft.excitation import FourierExcitation
from drakeft.online.registry import make_estimator
from drakeft.resources import data_path
from drakeft.robots import load_robot
from drakeft.systems.estimators import EstimatorSystem
from drakeft.systems.excitation import FourierTrajectorySource
from drakeft.systems.regressors import AccelerationRegressor
from drakeft.systems.sensors import add_additive_noise

__all__ = ["DIVERGED_REL_ERROR", "LOG_PERIOD", "run_cell"]

#: Relative error above which a run counts as diverged.
DIVERGED_REL_ERROR = 10.0
#: Period of the logged estimate (s): the convergence curves and settling times.
LOG_PERIOD = 0.05
#: Inverse-dynamics tracking gains (1/s^2, 1/s): critically damped at 20 rad/s.
KP, KD = 400.0, 40.0
VALIDATION_SPEED = 0.7


@functools.lru_cache(maxsize=4)
def robot_data(robot: str):
    """(model, excitation, S_validation), built once per worker: the robot's
    drakeft.robots.RobotModel (Baxter only for now, on the paper's excitation)."""
    if robot != "baxter":
        raise ValueError(f"unknown robot {robot!r}")
    model = load_robot(robot)
    regressor, base = model.regressor, model.base
    excitation = FourierExcitation.load(data_path("diagrams/dynamic_excitation.yaml"))
    period = excitation.period / VALIDATION_SPEED
    t = np.arange(0.0, period, 5e-3) * VALIDATION_SPEED
    Q, V, A = excitation.evaluate_batch(t)
    V, A = V * VALIDATION_SPEED, A * VALIDATION_SPEED**2
    S_val = base.reduce(regressor.regressor_batch(Q, V, A))
    return model, excitation, S_val


def settling_time(times: np.ndarray, errors: np.ndarray, threshold: float) -> float:
    """First time after which errors stay <= threshold to the end (NaN if never)."""
    above = np.flatnonzero(~(errors <= threshold))
    if above.size == 0:
        return float(times[0])
    if above[-1] == errors.size - 1:
        return math.nan
    return float(times[above[-1] + 1])


def _simulate(cell: Cell) -> dict:
    t_wall = time.perf_counter()
    model, excitation, S_val = robot_data(cell.robot)
    regressor, base, phi_r = model.regressor, model.base, model.phi_r
    p = base.num_base
    h = cell.time_step
    estimator = make_estimator(
        cell.spec,
        p,
        regressor.num_joints,
        initial_estimate=(
            cell.initial_fraction * phi_r if cell.initial_fraction != 0.0 else None
        ),
    )
    # Compile (or load from numba's cache) before the timed run: one throw-away step.
    scratch = estimator.initial_state()
    n_out = regressor.num_joints
    estimator.step(scratch, h, np.ones((n_out, p)), np.ones(n_out))
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", model.make_plant())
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
    builder.Connect(
        controller.get_output_port_control(), plant.get_actuation_input_port()
    )
    sigma = cell.sensor_settings.torque_noise_sigma
    measured = controller.get_output_port_control()
    if sigma > 0:
        measured, _ = add_additive_noise(
            builder, measured, sigma, h, name="torque_noise"
        )
    reg = builder.AddNamedSystem("regressor", AccelerationRegressor(regressor, base))
    builder.Connect(plant.get_state_output_port(), reg.get_input_port_estimated_state())
    builder.Connect(
        plant.get_generalized_acceleration_output_port(),
        reg.get_input_port_generalized_acceleration(),
    )
    builder.Connect(measured, reg.get_input_port_actuation())
    est = builder.AddNamedSystem("estimator", EstimatorSystem(estimator, h))
    batch = builder.AddNamedSystem("batch_least_squares", BatchLeastSquares(p, n, h))
    for sink in (est, batch):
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
            max_step_size=h,
            use_error_control=False,
            target_realtime_rate=0.0,
            publish_every_time_step=False,
        ),
        simulator,
    )
    context = simulator.get_mutable_context()
    diagram.SetRandomContext(context, RandomGenerator(int(cell.seed)))
    simulator.Initialize()
    simulator.AdvanceTo(cell.duration)

    log = logger.FindLog(context)
    times = log.sample_times()
    estimates = log.data()  # (P, K)
    norm = np.linalg.norm(phi_r)
    errors = np.linalg.norm(estimates - phi_r[:, None], axis=0) / norm
    est_context = est.GetMyContextFromRoot(context)
    final = np.array(est.get_output_port_estimated_parameters().Eval(est_context))
    final_err = float(np.linalg.norm(final - phi_r) / norm)
    ls = batch.solve(batch.GetMyContextFromRoot(context))
    rejected = float(est.get_output_port_status().Eval(est_context)[0])
    excitation_value = float(est.get_output_port_excitation().Eval(est_context)[0])
    timing = est.timing
    finite = bool(np.all(np.isfinite(final)))
    diverged = (not finite) or final_err > DIVERGED_REL_ERROR
    row = {
        "final_rel_error": final_err if finite else math.inf,
        "time_to_rel_error_5pct": settling_time(times, errors, 0.05),
        "time_to_rel_error_1pct": settling_time(times, errors, 0.01),
        "torque_rmse_validation": (
            float(np.sqrt(np.mean((S_val @ (final - phi_r)) ** 2)))
            if finite
            else math.inf
        ),
        "batch_ls_rel_error": float(np.linalg.norm(ls - phi_r) / norm),
        "update_cost_us": 1e6 * timing["update"] / max(timing["calls"], 1),
        "rejected_samples": rejected,
        "excitation": excitation_value,
        "diverged": diverged,
        "error": (
            f"diverged: final relative error {final_err:.3g}" if diverged else ""
        ),
    }
    row["wall_time_s"] = time.perf_counter() - t_wall
    curve = np.vstack([times, errors])
    return row, curve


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
            "diverged": False,
            "error": " ".join(reason.split()),
            "wall_time_s": time.perf_counter() - t0,
        }
        curve = None
    return {**cell.labels, **metrics}, curve
