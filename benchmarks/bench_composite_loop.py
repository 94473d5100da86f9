"""The composite adaptive controller's closed loop on Baxter (issue 13, item 2).

Builds Baxter (continuous plant, fixed-step RK2 at the control period) +
FourierTrajectorySource (diagrams/dynamic_excitation.yaml) +
CompositeAdaptiveController (the paper's K1, lambda = 5, 2 kHz) + Saturation,
with the prediction-error data from a FilteredRegressor (momentum form, no
acceleration; default) or an AccelerationRegressor (reads the plant's
acceleration), and runs the FT and Slotine-Li loops of
drakeft.experiments.dynamic next to it in the same process. Prints, per
controller, the tracking RMSE over t >= 5 s and the final relative error of the
controller's base-parameter estimate (drakeft.experiments.dynamic.compute_metrics:
the same definitions for all three), and the wall time of each run.

``make_composite_diagram`` is the experiment's diagram
(drakeft.experiments.dynamic.make_dynamic_diagram) with a Composite controller
(also used by tests/systems/test_composite_controller.py).

Run: python benchmarks/bench_composite_loop.py [--duration 30]
     [--regressor filtered|acceleration] [--initial-gain 1] [--forgetting 0.5]
     [--no-baselines]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig

from drakeft.experiments.dynamic import (
    DynamicExperimentResult,
    NoEstimator,
    compute_metrics,
    load_dynamic_config,
    make_dynamic_diagram,
    resolve_gains,
    robot_of,
    run_dynamic_experiment,
)
from drakeft.experiments.dynamic.config import Composite

#: The composite law's settings on Baxter (see CompositeAdaptiveController).
FORGETTING = 5.0  # lambda_0 (1/s)
INITIAL_GAIN = 100.0  # p_0
PREDICTION_WEIGHT = 100.0  # r


def make_composite_diagram(
    config,
    *,
    regressor: str = "filtered",
    time_constant: float = 0.02,
    forgetting: float = FORGETTING,
    initial_gain: float = INITIAL_GAIN,
    max_trace: float | None = None,
    prediction_weight: float = PREDICTION_WEIGHT,
):
    """The composite closed loop, built by the experiment's own builder
    (drakeft.experiments.dynamic.make_dynamic_diagram with a Composite
    controller and no separate estimator); returns (diagram, parts).

    parts (DynamicParts; ``parts["name"]`` works): plant, controller, regressor,
    base, phi_r (true base parameters), effort_limits, logs "state_log",
    "desired_log", "actuation_log", "parameter_log".
    """
    if regressor not in ("filtered", "acceleration"):
        raise ValueError(
            f"regressor must be filtered or acceleration, got {regressor!r}"
        )
    composite = Composite(
        forgetting=forgetting,
        initial_gain=initial_gain,
        max_trace=max_trace,
        prediction_weight=prediction_weight,
        regressor=regressor,
        filter_time_constant=time_constant,
    )
    config = dataclasses.replace(config, controller=composite, estimator=NoEstimator())
    return make_dynamic_diagram(config)


def run_composite(config, **kwargs) -> dict:
    """Simulates make_composite_diagram as the experiments do (fixed-step
    integrator, one step per control period); returns compute_metrics' dict plus
    "wall_time_s", "rejected" and the logs ("t", "rel_error" per log sample)."""
    diagram, parts = make_composite_diagram(config, **kwargs)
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
    t0 = time.perf_counter()
    simulator.AdvanceTo(config.duration)
    wall = time.perf_counter() - t0
    context = simulator.get_context()

    def log(name):
        data = parts[name].FindLog(context)
        return data.sample_times(), data.data().T

    n = parts["plant"].num_positions()
    t, x = log("state_log")
    _, xd = log("desired_log")
    t_tau, tau = log("actuation_log")
    _, phi_hat = log("parameter_log")
    k = min(len(t), len(xd), len(phi_hat))
    base = parts["base"]
    result = DynamicExperimentResult(
        config=config,
        t=t[:k],
        q=x[:k, :n],
        v=x[:k, n:],
        q_d=xd[:k, :n],
        v_d=xd[:k, n:],
        t_tau=t_tau,
        tau=tau,
        phi_hat=phi_hat[:k],
        qb=None,
        excitation=None,
        phi_r=parts["phi_r"],
        base_names=tuple(base.names),
        metrics={},
    )
    m = compute_metrics(result, parts["effort_limits"], min(5.0, 0.5 * config.duration))
    ctrl = parts["controller"]
    m["rejected"] = int(
        ctrl.get_output_port_rejected_count().Eval(ctrl.GetMyContextFromRoot(context))[
            0
        ]
    )
    m["wall_time_s"] = wall
    m["t"] = result.t
    m["rel_error"] = np.linalg.norm(result.phi_hat - result.phi_r, axis=1) / (
        np.linalg.norm(result.phi_r)
    )
    m["tracking_error"] = np.abs(result.q - result.q_d).max(axis=1)
    m["parts"] = parts
    return m


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=30.0, help="simulated s")
    parser.add_argument(
        "--regressor", choices=("filtered", "acceleration"), default="filtered"
    )
    parser.add_argument("--time-constant", type=float, default=0.02, help="l (s)")
    parser.add_argument("--initial-gain", type=float, default=INITIAL_GAIN, help="p_0")
    parser.add_argument(
        "--forgetting", type=float, default=FORGETTING, help="lambda_0 (1/s)"
    )
    parser.add_argument(
        "--prediction-weight", type=float, default=PREDICTION_WEIGHT, help="r"
    )
    parser.add_argument("--no-baselines", action="store_true", help="composite only")
    args = parser.parse_args(argv)
    config = load_dynamic_config(duration=args.duration)
    K1 = resolve_gains(config, robot_of(config)).K1
    print(f"load average before: {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)")
    rows = []
    m = run_composite(
        config,
        regressor=args.regressor,
        time_constant=args.time_constant,
        forgetting=args.forgetting,
        initial_gain=args.initial_gain,
        prediction_weight=args.prediction_weight,
    )
    rows.append((f"composite ({args.regressor} regressor)", m))
    if not args.no_baselines:
        for kind, label in (("ft", "FT (eq. 29)"), ("slotine_li", "Slotine-Li")):
            r = run_dynamic_experiment(
                load_dynamic_config(duration=args.duration, controller=kind)
            )
            rows.append((label, r.metrics))
    print(
        f"\nBaxter, {config.duration:g} s, control period {1e3 * config.time_step:g} "
        f"ms, K1 = {[float(k) for k in K1]}, lambda = {config.lambda_:g}; composite: "
        f"p_0 = {args.initial_gain:g}, lambda_0 = {args.forgetting:g} 1/s, "
        f"r = {args.prediction_weight:g}"
        + (f", l = {args.time_constant:g} s" if args.regressor == "filtered" else "")
    )
    print(
        "| controller | tracking RMSE t >= 5 s (rad) | final rel. base-parameter "
        "error | outside max(1%, 1e-4) | time to 1 % (s) | torque TV (N m/s) | "
        "wall (s) |"
    )
    print("|---|---|---|---|---|---|---|")
    for label, r in rows:
        t1 = r["time_to_rel_error_1pct"]
        print(
            f"| {label} | {r['tracking_rmse_overall']:.3g} | "
            f"{r['final_rel_error']:.3g} | {r['num_outside_tolerance']} | "
            f"{'-' if t1 is None else f'{t1:.2f}'} | {r['torque_tv_per_s']:.4g} | "
            f"{r['wall_time_s']:.1f} |"
        )
    print(f"composite rejected samples: {m['rejected']}")
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
