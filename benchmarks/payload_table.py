"""Payload acceptance table (issue 23): Panda and Baxter, realistic sensors.

For each robot and motion, ``experiment: payload`` as shipped
(diagrams/payload_ROBOT.yaml: 17-bit encoders, lag-free Savitzky-Golay
velocity for the estimator, 0.05 N m torque noise, viscous and Coulomb
friction; pick-up of the 2-kg box at 0.5 s, swap for a 1-kg payload at 3 s,
release at 5.5 s, 7 s) on the shipped excitation and on the pick-and-place
motion (``trajectory: pick_and_place``). Prints per event: the final mass,
centre-of-mass and inertia errors, the times to 2 % / 5 mm, and the tracking
RMSE from 1 s after the event to the next next to the same run without any
payload (the same gains); then whether the estimate was physically consistent
at every step. ``--law natural`` runs the natural-law payload estimator;
``--frobenius`` the Frobenius projection on the cone instead of the
information-metric one (the comparison of docs/payload.md).

Run: python benchmarks/payload_table.py [--robots panda baxter]
     [--trajectories excitation pick_and_place] [--law finite_time]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

from drakeft.configs import load_config
from drakeft.payload.experiment import run_payload_experiment
from drakeft.resources import diagrams_dir


def _fmt(x, scale=1.0, digits=2):
    return "never" if x is None else f"{scale * x:.{digits}f}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=["panda", "baxter"])
    parser.add_argument(
        "--trajectories", nargs="+", default=["excitation", "pick_and_place"]
    )
    parser.add_argument("--law", default="finite_time")
    parser.add_argument("--frobenius", action="store_true")
    parser.add_argument("--prior-radius", type=float, default=None)
    parser.add_argument("--change-threshold", type=float, default=None)
    parser.add_argument("--forgetting", type=float, default=None)
    parser.add_argument("--time-constant", type=float, default=None)
    parser.add_argument("--seed", type=int, default=None)
    args = parser.parse_args(argv)
    print(f"load average before: {os.getloadavg()}")
    for robot in args.robots:
        _, config = load_config(diagrams_dir() / f"payload_{robot}.yaml")
        estimator = dataclasses.replace(config.estimator, law=args.law)
        if args.forgetting is not None:
            estimator = dataclasses.replace(estimator, forgetting=args.forgetting)
        if args.change_threshold is not None:
            estimator = dataclasses.replace(
                estimator, change_threshold=args.change_threshold
            )
        if args.time_constant is not None:
            estimator = dataclasses.replace(estimator, time_constant=args.time_constant)
        if args.seed is not None:
            config = dataclasses.replace(
                config, sensors=dataclasses.replace(config.sensors, seed=args.seed)
            )
        if args.prior_radius is not None:
            estimator = dataclasses.replace(estimator, prior_radius=args.prior_radius)
        for trajectory in args.trajectories:
            cfg = dataclasses.replace(
                config, trajectory=trajectory, estimator=estimator
            )
            t0 = time.perf_counter()
            if args.frobenius:
                import drakeft.payload.estimator as est

                est.weighted_projection = lambda p, W, n, s: (
                    *est.project_to_cone(p),
                    None,
                )
            m = run_payload_experiment(cfg)["metrics"]
            wall = time.perf_counter() - t0
            print(
                f"\n{robot}, {trajectory}, law {args.law}, prior radius "
                f"{estimator.prior_radius} m, change threshold "
                f"{estimator.change_threshold}, forgetting {estimator.forgetting}, "
                f"l {estimator.time_constant} s, seed {config.sensors.seed}: "
                f"wall {wall:.0f} s (both "
                f"runs), diverged {m['diverged']}"
            )
            print(
                "| event | mass kg | mass err % | com err mm | inertia err % | "
                "t mass 2 % s | t com 5 mm s | tracking rad | without payload rad "
                "| ratio |"
            )
            print("|---|---|---|---|---|---|---|---|---|---|")
            for p in m["payloads"]:
                print(
                    f"| {p['time']} s | {p['mass']} | "
                    f"{_fmt(p['final_mass_rel_error'], 100, 3)} | "
                    f"{_fmt(p['final_com_error_m'], 1e3)} | "
                    f"{_fmt(p['final_inertia_rel_error'], 100, 0)} | "
                    f"{_fmt(p['time_to_mass_2pct_s'])} | "
                    f"{_fmt(p['time_to_com_5mm_s'])} | "
                    f"{_fmt(p['tracking_rmse'], 1, 5)} | "
                    f"{_fmt(p['tracking_rmse_without_payload'], 1, 5)} | "
                    f"{_fmt(p['tracking_ratio'])} |"
                )
            print(
                f"physically consistent every step: "
                f"{m['physically_consistent_every_step']} (min eigenvalue "
                f"{m['min_pseudo_inertia_eigenvalue']:.1e}; raw FT estimate off the "
                f"cone on {m['raw_estimate_left_the_cone_steps']} steps); tracking "
                f"RMSE overall {m['tracking_rmse_overall']:.2e} rad, without payload "
                f"{m['tracking_rmse_overall_without_payload']:.2e} rad; detected "
                f"changes at {m['detected_changes_s']} s"
            )
    print(f"\nload average after: {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
