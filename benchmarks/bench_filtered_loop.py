"""The acceleration-free FT closed loop against the paper's FT loop (issue 11).

Builds Baxter + AdaptiveFiniteTimeController (paper gains, 2 kHz) +
FilteredRegressor (momentum form, 1/(l s + 1), every control period) +
EstimatorSystem(FiniteTimeEstimator) (250 Hz), optionally with viscous and
Coulomb friction and armature in both the plant and the model, and runs it next
to the current FT loop (drakeft.experiments.dynamic, which reads the plant's
acceleration) in the same process. Prints the final relative base-parameter
error, the count outside max(1 %, 1e-4), and the wall time per control step with
the ratio new/current (CPU time per step, time.process_time, which a loaded
machine distorts less than wall time; both are printed).

``make_filtered_diagram`` is the experiment's diagram
(drakeft.experiments.dynamic.make_dynamic_diagram) with the estimator on the
filtered regressor (also used by tests/experiments/test_filtered_loop.py).

Run: python benchmarks/bench_filtered_loop.py [--duration 30] [--rounds 3]
     [--friction]
"""

from __future__ import annotations

import argparse
import os
import time

# Single-threaded BLAS (a user's setting is kept): numpy's OpenBLAS threads
# spin after each small call and would count as this process's CPU time.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import dataclasses

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig

from drakeft.experiments.dynamic import (
    load_dynamic_config,
    make_dynamic_diagram,
)
from drakeft.experiments.dynamic.auto import resolve_auto_settings
from drakeft.experiments.dynamic.config import FrictionConfig

#: Joint terms of the friction/armature runs (Baxter left arm, s0..w2).
VISCOUS = [1.0, 1.0, 0.5, 0.5, 0.2, 0.2, 0.05]  # N m s/rad
COULOMB = [0.5, 0.5, 0.3, 0.3, 0.1, 0.1, 0.05]  # N m
COULOMB_VELOCITY = 0.05  # rad/s
ARMATURE = [0.05, 0.05, 0.02, 0.02, 0.005, 0.005, 0.005]  # kg m^2 (reflected)


def filtered_config(config, *, friction: bool = False, time_constant=0.02):
    """``config`` with the FT estimator on the FilteredRegressor (time constant
    l), and with FRICTION / ARMATURE in the plant and the model if ``friction``.

    The estimator's forgetting and initial information are those chosen for
    ``config`` itself (the paper's values for the paper's config:
    drakeft.experiments.dynamic.auto), not re-chosen for the friction run, and
    the controller does not compensate the joint terms.
    """
    settings = resolve_auto_settings(config)[0].estimator
    estimator = dataclasses.replace(
        config.estimator,
        regressor="filtered",
        filter_time_constant=time_constant,
        forgetting=settings.forgetting,
        initial_information=settings.initial_information,
    )
    config = dataclasses.replace(config, estimator=estimator)
    if friction:
        config = dataclasses.replace(
            config,
            friction=FrictionConfig(
                viscous=VISCOUS, coulomb=COULOMB, coulomb_velocity=COULOMB_VELOCITY
            ),
            armature=ARMATURE,
            # The controller identifies the inertial parameters only and does
            # not add the estimated joint-term torque (the loop of issue 11).
            controller=dataclasses.replace(
                config.controller, compensate_joint_terms=False
            ),
        )
    return config


def make_filtered_diagram(config, *, friction: bool = False, time_constant=0.02):
    """The FT closed loop on (S_f, tau_f), built by the experiment's own builder
    (drakeft.experiments.dynamic.make_dynamic_diagram of
    :func:`filtered_config`); returns (diagram, parts).

    parts: plant, controller, estimator, model (DynamicRegressor, or the
    InertialRegressor without friction), base (its BaseParameters), phi_r (true
    base parameters of the model), selection (controller base <- model base),
    logs "estimate_log" (the estimator's estimate), "parameter_log", "state_log",
    "desired_log".
    """
    diagram, dynamic = make_dynamic_diagram(
        filtered_config(config, friction=friction, time_constant=time_constant)
    )
    terms = dynamic.joint_terms
    own = terms.model is not None
    base = terms.base if own else dynamic.base
    parts = dict(
        plant=dynamic.plant,
        controller=dynamic.controller,
        estimator=dynamic.estimator,
        model=terms.model if own else dynamic.regressor,
        base=base,
        controller_base=dynamic.base,
        phi_r=terms.phi_r,
        selection=terms.selection if own else np.eye(base.num_base),
        estimate_log=dynamic.estimator_log if own else dynamic.estimate_log,
        parameter_log=dynamic.parameter_log,
        state_log=dynamic.state_log,
        desired_log=dynamic.desired_log,
    )
    return diagram, parts


def errors(estimate, truth) -> tuple[float, int]:
    """(||e|| / ||truth||, number of entries outside max(1 % |truth|, 1e-4))."""
    e = np.abs(estimate - truth)
    tol = np.maximum(0.01 * np.abs(truth), 1e-4)
    return float(np.linalg.norm(e) / np.linalg.norm(truth)), int(np.sum(e > tol))


def simulate(diagram, config):
    """Runs diagram for config.duration as the experiments do (fixed-step
    integrator, one step per control period); returns (context, wall s, CPU s)."""
    simulator = Simulator(diagram)
    ApplySimulatorConfig(
        SimulatorConfig(
            integration_scheme=config.integration_scheme,
            max_step_size=config.time_step,
            use_error_control=False,
            target_realtime_rate=0.0,
            publish_every_time_step=False,
        ),
        simulator,
    )
    simulator.Initialize()
    t0, c0 = time.perf_counter(), time.process_time()
    simulator.AdvanceTo(config.duration)
    return simulator.get_context(), time.perf_counter() - t0, time.process_time() - c0


def run_filtered(config, *, friction=False, time_constant=0.02) -> dict:
    """Simulates make_filtered_diagram; returns metrics (and the logs)."""
    diagram, parts = make_filtered_diagram(
        config, friction=friction, time_constant=time_constant
    )
    context, wall, cpu = simulate(diagram, config)
    est = parts["estimate_log"].FindLog(context)
    ctrl = parts["parameter_log"].FindLog(context)
    phi_r = parts["phi_r"]
    rel, outside = errors(est.data()[:, -1], phi_r)
    rel_c, outside_c = errors(ctrl.data()[:, -1], parts["selection"] @ phi_r)
    x = parts["state_log"].FindLog(context).data()
    xd = parts["desired_log"].FindLog(context).data()
    t = parts["state_log"].FindLog(context).sample_times()
    k = min(x.shape[1], xd.shape[1])
    n = parts["plant"].num_positions()
    window = t[:k] >= min(5.0, 0.5 * config.duration)
    rmse = float(np.sqrt(np.mean((x[:n, :k] - xd[:n, :k])[:, window] ** 2)))
    rejected = (
        parts["estimator"]
        .get_output_port_status()
        .Eval(parts["estimator"].GetMyContextFromRoot(context))[0]
    )
    return dict(
        num_base=parts["base"].num_base,
        rel_error=rel,
        outside=outside,
        controller_rel_error=rel_c,
        controller_outside=outside_c,
        tracking_rmse=rmse,
        rejected=int(rejected),
        wall_time_s=wall,
        cpu_time_s=cpu,
        step_s=wall / round(config.duration / config.time_step),
        cpu_step_s=cpu / round(config.duration / config.time_step),
        t=est.sample_times(),
        estimate=est.data().T,
        phi_r=phi_r,
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3, help="runs per median")
    parser.add_argument("--duration", type=float, default=30.0, help="simulated s")
    parser.add_argument("--friction", action="store_true", help="also friction run")
    parser.add_argument("--time-constant", type=float, default=0.02, help="l (s)")
    args = parser.parse_args(argv)
    config = load_dynamic_config(duration=args.duration)
    steps = round(config.duration / config.time_step)
    print(f"load average before: {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)")
    cur, new, fric = [], [], []
    last = {}
    for _ in range(args.rounds):  # interleaved, so all see the same load
        diagram, parts = make_dynamic_diagram(config)
        context, wall, cpu = simulate(diagram, config)
        cur.append((wall / steps, cpu / steps))
        qb = parts["estimate_log"].FindLog(context).data()[:, -1]
        last["current"] = errors(qb, parts["phi_r"])
        m = run_filtered(config, time_constant=args.time_constant)
        new.append((m["step_s"], m["cpu_step_s"]))
        last["filtered"] = m
        if args.friction:
            m = run_filtered(config, friction=True, time_constant=args.time_constant)
            fric.append((m["step_s"], m["cpu_step_s"]))
            last["friction"] = m
    print(
        f"\n{config.duration:g} s simulated, {steps} steps of "
        f"{1e3 * config.time_step:g} ms, estimator every "
        f"{1e3 * config.estimator.time_step:g} ms, l = {args.time_constant:g} s, "
        f"{args.rounds} interleaved rounds (medians)"
    )
    print(
        "| loop | base params | final rel. error (estimator) | outside "
        "max(1%, 1e-4) | wall us/step | CPU us/step | CPU ratio |"
    )
    print("|---|---|---|---|---|---|---|")
    cw, cc = np.median(cur, axis=0)
    rel, out = last["current"]
    print(
        f"| current FT (reads qddot) | 43 | {rel:.3g} | {out} | {1e6 * cw:.1f} | "
        f"{1e6 * cc:.1f} | 1 |"
    )
    rows = [("filtered FT (no qddot)", new, last["filtered"])]
    if args.friction:
        rows.append(("filtered FT, friction + armature", fric, last["friction"]))
    for name, times, m in rows:
        w, c = np.median(times, axis=0)
        print(
            f"| {name} | {m['num_base']} | {m['rel_error']:.3g} | {m['outside']} | "
            f"{1e6 * w:.1f} | {1e6 * c:.1f} | {c / cc:.2f} |"
        )
    for name, _, m in rows:
        print(
            f"{name}: controller's Phi_hat rel. error {m['controller_rel_error']:.3g} "
            f"({m['controller_outside']} outside), tracking RMSE after 5 s "
            f"{m['tracking_rmse']:.3g} rad, rejected samples {m['rejected']}"
        )
    for name, times in (("current", cur), ("filtered", new), ("friction", fric)):
        if times:
            print(
                f"  {name} per round (wall/CPU us/step): "
                + ", ".join(f"{1e6 * w:.1f}/{1e6 * c:.1f}" for w, c in times)
            )
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
