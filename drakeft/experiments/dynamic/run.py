"""``run_dynamic_experiment(config)``: builds, simulates and measures one run.

Simulation: the plant is a continuous MultibodyPlant; every controller and the
estimator update periodically at their ``time_step`` and hold their outputs
(ZOH). Between updates the plant is integrated by fixed-step explicit RK2 with
step ``time_step`` (one step per control period: the torque is constant over it
and the arm has no stiff element, so a higher order buys nothing the estimator
can see; the estimator samples exact (q, v, vdot, tau) of the simulated arm
whatever the integrator's truncation error). The arm starts on the reference.

Layer: builders.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from drakeft.experiments.dynamic.auto import resolve_auto_settings
from drakeft.experiments.dynamic.build import make_dynamic_diagram, reads_acceleration
from drakeft.experiments.dynamic.composite_settings import resolve_composite_settings
from drakeft.experiments.dynamic.config import (
    DynamicExperimentConfig,
    simulator_config,
)
from drakeft.experiments.dynamic.gains import gain_settings
from drakeft.experiments.dynamic.metrics import (
    compute_metrics,
    regressor_call_time,
    rejected_counts,
)
from drakeft.experiments.robot import robot_label
from drakeft.progress import (
    DivergenceMonitor,
    advance_or_diverge,
    bound_check,
    finite_check,
    port_value,
)

__all__ = [
    "DIVERGENCE_CHECK_PERIOD",
    "DIVERGENCE_TORQUE_FACTOR",
    "DIVERGENCE_TRACKING_ERROR",
    "DynamicExperimentResult",
    "divergence_checks",
    "run_dynamic_experiment",
]

#: Period of the divergence checks during a run (simulated s). One round of
#: checks took 0.1-0.3 ms of wall time on the FT run (loaded machine): about
#: 1 % of the run at 20 rounds per simulated second. A block that meets a
#: non-finite value between checks raises, and that counts as divergence too.
DIVERGENCE_CHECK_PERIOD = 0.05
#: A run has diverged when a joint's tracking error |q_i - q_d,i| exceeds this
#: (rad): half a turn, far outside any tracking controller's working range.
DIVERGENCE_TRACKING_ERROR = math.pi
#: ... or when a commanded torque exceeds this many times the joint's effort
#: limit (before saturation), or any state, torque or estimate is not finite.
DIVERGENCE_TORQUE_FACTOR = 100.0


def divergence_checks(parts) -> list:
    """The checks that stop a diverged run (see DivergenceMonitor): a finite
    plant state and estimate, |q_i - q_d,i| <= DIVERGENCE_TRACKING_ERROR, and a
    commanded |tau_i| <= DIVERGENCE_TORQUE_FACTOR x effort limit_i."""
    plant, controller = parts.plant, parts.controller
    instance, excitation = parts.instance, parts.excitation
    n = parts.robot.num_joints

    def state(root):
        # The state itself: Eval of the state output port costs ~0.2 ms here.
        return plant.GetPositionsAndVelocities(
            plant.GetMyContextFromRoot(root), instance
        )

    def tracking_error(root):
        # q_d from the excitation itself (what `source` outputs), without a
        # Python system evaluation.
        return state(root)[:n] - excitation.evaluate(root.get_time())[0]

    def torque(root):
        return controller.get_output_port_actuation().Eval(
            controller.GetMyContextFromRoot(root)
        )

    checks = [
        finite_check("plant state", state),
        bound_check("q - q_d", "rad", tracking_error, DIVERGENCE_TRACKING_ERROR),
        bound_check(
            "tau",
            "N m",
            torque,
            DIVERGENCE_TORQUE_FACTOR * np.asarray(parts.effort_limits),
        ),
    ]
    if controller.num_parameters:
        checks.append(
            finite_check(
                "estimated parameters",
                port_value(
                    controller.get_output_port_estimated_parameters(), controller
                ),
            )
        )
    return checks


def _errors(estimate, truth) -> tuple[float, int]:
    e = np.abs(np.asarray(estimate) - truth)
    tol = np.maximum(0.01 * np.abs(truth), 1e-4)
    return float(np.linalg.norm(e) / np.linalg.norm(truth)), int(np.sum(e > tol))


def batch_least_squares(S: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The offline least-squares estimate argmin sum_k |y_k - S_k Phi|^2 of K
    samples S (K, N*P row-major N x P) and y (K, N); non-finite samples are
    left out (the estimator rejects them too). Solved by a QR of the stacked
    (K N, P) regressor (not the normal equations, whose condition is squared)."""
    K, n = y.shape
    A = S.reshape(K * n, -1)
    b = y.reshape(K * n)
    ok = np.isfinite(A).all(axis=1) & np.isfinite(b)
    A, b = A[ok], b[ok]
    # Scale the columns (parameters span kg to kg m^2 and N m s): the QR's
    # rank decision then does not depend on units.
    scale = np.linalg.norm(A, axis=0)
    scale[scale == 0] = 1.0
    x, *_ = np.linalg.lstsq(A / scale, b, rcond=None)
    return x / scale


def real_signal_metrics(diagram, parts, context, settled_start: float = 0.0) -> dict:
    """Issue 11's metrics of a run.

    - reads_acceleration: whether any block reads the plant's
      generalized_acceleration (from the diagram's connections);
    - num_estimator_parameters, estimator_final_rel_error,
      estimator_num_outside_tolerance: the estimator's own estimate (with the
      joint-term columns, if any) against its true base parameters;
    - batch_ls_rel_error, batch_ls_num_outside_tolerance: the offline
      least-squares estimate on exactly the estimator's samples (S, y), the
      statistical floor; online_to_batch_ls_ratio: estimator / batch error.
      None for the fused estimator (its samples are not ports).
    - batch_ls_settled_rel_error, online_to_batch_ls_settled_ratio: the same
      least squares on the samples from ``settled_start`` (s) on (the run's
      tracking window): the start-up transient (large accelerations, and a
      delayed velocity estimate's at-rest history) biases a batch that
      weighs it as much as the rest, while the online estimate forgets it.
    """
    m = {"reads_acceleration": reads_acceleration(diagram)}
    if parts.estimator is None:
        return m
    terms = parts.joint_terms
    truth = terms.phi_r if terms is not None else parts.phi_r
    log = parts.estimator_log if parts.estimator_log is not None else parts.estimate_log
    final = log.FindLog(context).data()[:, -1]
    if final.size != truth.size:
        # No model reduction: the estimator runs on the 10 N standard ones.
        truth = terms.phi if terms is not None else parts.phi
    m["num_estimator_parameters"] = int(final.size)
    m["estimator_final_rel_error"], m["estimator_num_outside_tolerance"] = _errors(
        final, truth
    )
    m["batch_ls_rel_error"] = None
    m["batch_ls_num_outside_tolerance"] = None
    m["online_to_batch_ls_ratio"] = None
    if parts.sample_logs is not None:
        S = parts.sample_logs[0].FindLog(context).data().T
        y = parts.sample_logs[1].FindLog(context).data().T
        phi_ls = batch_least_squares(S, y)
        rel, out = _errors(phi_ls, truth)
        m["batch_ls_rel_error"] = rel
        m["batch_ls_num_outside_tolerance"] = out
        m["batch_ls_samples"] = int(len(y))
        m["online_to_batch_ls_ratio"] = (
            m["estimator_final_rel_error"] / rel if rel > 0 else None
        )
        times = parts.sample_logs[1].FindLog(context).sample_times()
        late = times >= settled_start - 1e-9
        if late.sum() * y.shape[1] >= S.shape[1] // y.shape[1]:
            rel, _ = _errors(batch_least_squares(S[late], y[late]), truth)
            m["batch_ls_settled_rel_error"] = rel
            m["online_to_batch_ls_settled_ratio"] = (
                m["estimator_final_rel_error"] / rel if rel > 0 else None
            )
    return m


@dataclasses.dataclass
class DynamicExperimentResult:
    """Logs (numpy arrays) and metrics of one run.

    Attributes:
        config: the configuration run.
        t: log times (s), (K,).
        q, v: joint positions and velocities (K, N).
        q_d, v_d: desired positions and velocities (K, N).
        t_tau: actuation log times (s), (M,).
        tau: commanded torque (M, N) (before saturation).
        phi_hat: the controller's estimate in base-parameter coordinates (K, P),
            or None (PID). Without model reduction it is the projection of the
            10 N-parameter estimate on the base parameters.
        qb: the estimator's Q B_c in base coordinates (K, P), or None.
        excitation: lambda_min(U_c) every 0.1 s (from t = 0), or None.
        phi_r: true base parameters (P,).
        base_names: names of the base parameters.
        metrics: dict (see `compute_metrics`).
    """

    config: DynamicExperimentConfig
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    q_d: np.ndarray
    v_d: np.ndarray
    t_tau: np.ndarray
    tau: np.ndarray
    phi_hat: np.ndarray | None
    qb: np.ndarray | None
    excitation: np.ndarray | None
    phi_r: np.ndarray
    base_names: tuple
    metrics: dict


def run_dynamic_experiment(
    config: DynamicExperimentConfig, monitor=None, meshcat=None
) -> DynamicExperimentResult:
    """Builds and simulates the experiment; returns logs and metrics.

    Args:
        config: the settings.
        monitor: optional callable(simulator) that attaches a progress monitor
            (e.g. ``drakeft.progress.ProgressMonitor(...).attach``).
        meshcat: optional pydrake.geometry.Meshcat that shows the arm.
    """
    # Unset estimator fields chosen from the declared signals (issue 20).
    config, auto_settings = resolve_auto_settings(config)
    config, composite = resolve_composite_settings(config)  # !Composite's
    auto_settings = {**auto_settings, **composite}
    t_build = time.perf_counter()
    diagram, parts = make_dynamic_diagram(config, meshcat=meshcat)
    build_time = time.perf_counter() - t_build
    simulator = Simulator(diagram)
    ApplySimulatorConfig(simulator_config(config), simulator)
    if monitor is not None:
        monitor(simulator)
    # The arm starts on the reference: q(0) = q_d(0), qdot(0) = qdot_d(0).
    # Entries below 1e-12 (rad, rad/s) are rounding of a reference designed to
    # start at rest at 0 (the Fourier sum leaves ~1e-16): they start at exactly 0,
    # as the first layout's plant did.
    q0, v0, _ = parts.excitation.evaluate(0.0)
    q0 = np.where(np.abs(q0) < 1e-12, 0.0, q0)
    v0 = np.where(np.abs(v0) < 1e-12, 0.0, v0)
    plant = parts.plant
    plant_context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    plant.SetPositions(plant_context, parts.instance, q0)
    plant.SetVelocities(plant_context, parts.instance, v0)
    guard = DivergenceMonitor(divergence_checks(parts), DIVERGENCE_CHECK_PERIOD)
    guard.attach(simulator)
    t0 = time.perf_counter()
    advance_or_diverge(simulator, config.duration, guard, config.time_step)
    wall = time.perf_counter() - t0
    context = simulator.get_context()

    n = parts.robot.num_joints
    base = parts.base

    def log(name):
        logger = getattr(parts, name)
        if logger is None:
            return None, None
        data = logger.FindLog(context)
        return data.sample_times(), data.data().T

    t, x = log("state_log")
    _, xd = log("desired_log")
    t_tau, tau = log("actuation_log")
    _, phi_hat = log("parameter_log")
    _, qb = log("estimate_log")
    _, exc = log("excitation_log")
    if not config.model_reduction:
        phi_hat = base.project(phi_hat)
        qb = base.project(qb)
    k = min(len(t), len(xd))
    result = DynamicExperimentResult(
        config=config,
        t=t[:k],
        q=x[:k, :n],
        v=x[:k, n:],
        q_d=xd[:k, :n],
        v_d=xd[:k, n:],
        t_tau=t_tau,
        tau=tau,
        phi_hat=None if phi_hat is None else phi_hat[:k],
        qb=None if qb is None else qb[:k],
        excitation=None if exc is None else exc[:, 0],
        phi_r=parts.phi_r,
        base_names=tuple(base.names),
        metrics={},
    )
    # The paper's window starts after 5 s; shorter (test) runs use their 2nd half.
    tracking_start = min(5.0, 0.5 * config.duration)
    sim_time = context.get_time()
    metrics = compute_metrics(
        result,
        parts.effort_limits,
        tracking_start,
        None if guard.diverged is None else max(sim_time, config.time_step),
    )
    metrics.update(real_signal_metrics(diagram, parts, context, tracking_start))
    metrics["auto_settings"] = {**auto_settings, **gain_settings(config)}
    metrics["tracking_start_s"] = tracking_start
    metrics["sim_time_s"] = sim_time
    if guard.diverged is not None:
        metrics["diverged"] = guard.diverged
    metrics["robot"] = robot_label(config.robot)
    metrics["num_joints"] = n
    metrics["num_base"] = int(base.num_base)
    metrics["gains"] = dict(
        source=parts.gains.source,
        note=parts.gains.note,
        K1=parts.gains.K1.tolist(),
        K2=parts.gains.K2.tolist(),
        adaptation_gain=parts.gains.adaptation_gain,
    )
    timing = {
        "wall_time_s": wall,
        "build_time_s": build_time,
        "realtime_factor": sim_time / wall,
    }
    ctrl, est = parts.controller, parts.estimator
    per_call = regressor_call_time(parts.regressor, result.q, result.v)
    timing["regressor_call_s"] = per_call

    def regressor_time(system):
        # None: the regressor runs inside the update's kernel and is not timed
        # apart; it is then estimated as calls x the kernel's per-call time.
        if "regressor" not in system.timing:
            return 0.0  # a separate regressor block: in drake_overhead_s
        t = system.timing["regressor"]
        return system.timing["calls"] * per_call if t is None else t

    if not hasattr(est, "timing"):  # a block without self-timing
        est_timing = None
    else:
        est_timing = est

    timing["controller_update_s"] = ctrl.timing["update"]
    timing["controller_regressor_s"] = regressor_time(ctrl)
    timing["controller_updates"] = ctrl.timing["calls"]
    if est is not None:
        status = parts.status_port.Eval(
            parts.status_port.get_system().GetMyContextFromRoot(context)
        )
        metrics["estimator_holds"] = int(status[0])
        # Rejected samples of each block (issue 9): the estimator holds its
        # estimate on a sample it rejects; the regressor and sensor blocks
        # (rejected_count ports) skip theirs.
        metrics["rejected_samples"] = {"estimator": int(status[0])}
    else:
        metrics["rejected_samples"] = {}
    metrics["rejected_samples"].update(rejected_counts(diagram, context))
    if est_timing is not None:
        timing["estimator_update_s"] = est.timing["update"]
        timing["estimator_regressor_s"] = regressor_time(est)
        timing["estimator_updates"] = est.timing["calls"]
    else:
        timing["estimator_update_s"] = timing["estimator_regressor_s"] = 0.0
        timing["estimator_updates"] = 0
    timing["drake_overhead_s"] = (
        wall - timing["controller_update_s"] - timing["estimator_update_s"]
    )
    timing["regressor_s"] = (
        timing["controller_regressor_s"] + timing["estimator_regressor_s"]
    )
    metrics.update(timing)
    if hasattr(ctrl, "run_metrics"):  # a controller's own metrics (natural law)
        metrics.update(ctrl.run_metrics(ctrl.GetMyContextFromRoot(context)))
    result.metrics = metrics
    return result
