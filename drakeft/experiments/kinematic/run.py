"""``run_kinematic_experiment(config)``: builds, simulates and measures one run;
``run_kinematic_experiments`` runs several in worker processes with one progress
line; ``gradient_gain_sweep`` tunes the gradient baseline.

Layer: builders.
"""

from __future__ import annotations

import dataclasses
import math
import multiprocessing
import os
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from drakeft.experiments.kinematic.build import (
    kinematic_chain,
    make_kinematic_diagram,
    resolve_estimator,
    unidentifiable,
)
from drakeft.experiments.kinematic.config import KinematicExperimentConfig
from drakeft.experiments.kinematic.metrics import theorem1_bound
from drakeft.experiments.registry import kinematic_estimator_is_finite_time
from drakeft.experiments.robot import robot_label
from drakeft.kinematics import batch_ls_final_abs_error
from drakeft.progress import (
    DivergenceMonitor,
    ProgressMonitor,
    advance_or_diverge,
    bound_check,
    finite_check,
    port_value,
)

#: Period of the divergence checks during a run (simulated s). One round of
#: checks took 0.1-0.3 ms of wall time on the FT run (loaded machine): about
#: 1 % of the run at 20 rounds per simulated second. A block that meets a
#: non-finite value between checks raises, and that counts as divergence too.
DIVERGENCE_CHECK_PERIOD = 0.05
#: A run has diverged when a joint's tracking error |q_i - q_d,i| exceeds this
#: (rad), or when the state or the estimate is not finite.
DIVERGENCE_TRACKING_ERROR = math.pi


def divergence_checks(handles: dict) -> list:
    """The checks that stop a diverged run (see DivergenceMonitor): a finite
    plant state and estimate, and |q_i - q_d,i| <= DIVERGENCE_TRACKING_ERROR."""
    plant, controller = handles["plant"], handles["controller"]
    estimator, instance = handles["estimator"], handles["instance"]
    n = handles["robot"].num_joints
    desired = controller.get_input_port_desired_state()

    def state(root):
        # The state itself: Eval of the state output port costs ~0.2 ms here.
        return plant.GetPositionsAndVelocities(
            plant.GetMyContextFromRoot(root), instance
        )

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


__all__ = [
    "DIVERGENCE_CHECK_PERIOD",
    "DIVERGENCE_TRACKING_ERROR",
    "divergence_checks",
    "gradient_gain_sweep",
    "run_kinematic_experiment",
    "run_kinematic_experiments",
]


def run_kinematic_experiment(
    config: KinematicExperimentConfig,
    chain=None,
    monitor=None,
    meshcat=None,
) -> dict:
    """Simulates ``config`` and returns logged arrays (key "logs") and metrics.

    Metrics (all from the simulation): final_abs_error (m, the parameters the
    estimator can identify: all but ``unidentifiable``, which names those its
    form cannot see), time_to_1mm (s or None; the same parameters),
    auto_settings ({field: {value, reason}} of the fields chosen because they
    were left empty: the estimator), theorem1_bound (s or None; FT only),
    wall_time_s, sim_time_s, plus
    diagnostics: max_error_growth (largest rise of ||theta_tilde|| above its
    running minimum, m), max_abs_error_after_30s (m, None for shorter runs),
    max_residual (max ||T - D theta|| on the decimated log), rejected_count
    (the estimator's), rejected_samples ({"filter": n, "estimator": n}), and
    diverged (None, or {"time": s, "reason": str} if the run was stopped early:
    the logs and metrics then cover the run up to that time).
    """
    wall_start = time.perf_counter()
    if chain is None:
        chain = kinematic_chain(config.robot)
    config, auto_settings = resolve_estimator(config, chain)
    hidden = unidentifiable(config.estimator, chain)
    diagram, handles = make_kinematic_diagram(config, chain, meshcat=meshcat)
    simulator = Simulator(diagram)
    ApplySimulatorConfig(config.integrator.to_simulator_config(), simulator)
    if monitor is not None:
        monitor(simulator)
    context = simulator.get_mutable_context()
    diagram.SetRandomContext(context, RandomGenerator(int(config.noise_seed)))
    plant = handles["plant"]
    chain = handles["chain"]
    n = handles["robot"].num_joints
    # The arm starts on the reference: q(0) = q_d(0), qdot(0) = qdot_d(0).
    q0, qdot0, _ = handles["source"].evaluate(0.0)
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, handles["instance"], q0)
    plant.SetVelocities(plant_context, handles["instance"], qdot0)
    guard = DivergenceMonitor(divergence_checks(handles), DIVERGENCE_CHECK_PERIOD)
    guard.attach(simulator)
    sim_start = time.perf_counter()
    advance_or_diverge(simulator, config.duration, guard, config.time_step)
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
    # The errors reported are over the parameters the estimator can identify
    # (all of them but ``hidden``); the logs keep every entry.
    seen = np.array([name not in hidden for name in chain.parameter_names])
    err = (theta_hat - theta_true)[:, seen]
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
    finite_time = kinematic_estimator_is_finite_time(config.estimator)
    if finite_time:
        bound, t_e, sigma = theorem1_bound(
            t_log, excitation[:, 0], float(err_norm[0]), config.gain
        )
    else:
        t_e = sigma = None
    logs = dict(
        t_estimate=t_est,
        theta_hat=theta_hat,
        t=t_log,
        q=state[:, :n],
        qdot=state[:, n:],
        q_desired=desired[:, :n],
        qdot_desired=desired[:, n:],
        excitation=excitation[:, 0],
        residual_norm=residual[:, 0],
        true_residual=true_residual,
    )
    if "log_disturbance" in handles:
        t_d, dist = log("log_disturbance")
        logs["t_disturbance"] = t_d
        logs["disturbance"] = dist
    _, sampled_q = log("log_sampled_state")
    _, sampled_x = log("log_sampled_position")
    # Row k >= 1 of the ZOH logs is what the estimator's update k - 1 read
    # (row 0 is the holds' initial value).
    try:
        batch_ls = batch_ls_final_abs_error(chain, sampled_q[1:, :n], sampled_x[1:])
    except ValueError:  # too little excitation (a short run): no floor
        batch_ls = None
    return dict(
        batch_ls_final_abs_error=batch_ls,
        config=config,
        resolved_config=handles["config"],
        robot=robot_label(config.robot),
        num_joints=int(n),
        num_parameters=int(chain.num_parameters),
        logs=logs,
        theta_true=theta_true,
        parameter_names=chain.parameter_names,
        moving_intervals=handles["source"].moving_intervals,
        auto_settings=auto_settings,
        unidentifiable=list(hidden),
        final_abs_error=np.abs(err[-1]),
        time_to_1mm=float(t_est[below[0]]) if below.size else None,
        theorem1_bound=bound,
        theorem1_T_e=t_e,
        # The FT law moves theta_hat at most Gamma per second: a lower bound.
        speed_limit_time_s=(float(err_norm[0] / config.gain) if finite_time else None),
        theorem1_sigma=sigma,
        max_error_growth=growth,
        max_abs_error_after_30s=max_abs_error_after_30s,
        max_residual=float(true_residual.max()),
        rejected_count=int(rejected[-1, 0]),
        # Rejected samples of each block (issue 9): the filter and the
        # estimator hold their state on a sample they reject.
        rejected_samples={
            "filter": 0
            if handles["filter"] is None
            else int(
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
        config.validate()  # fail before any process starts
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
    # Single-threaded BLAS in the workers (see drakeft.experiments.paper.RunPool).
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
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
