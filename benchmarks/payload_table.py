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
     [--seed S] [--forgetting D] [--prior-radius R] [--time-constant L]
     [--diagnose]  (windowed RMSE and the FT fit's covariance, docs/payload.md)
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


def _diagnose(config, name) -> None:
    """Windowed RMSE (estimate / truth / no payload in the loop) and the FT
    fit's covariance sigma_f^2 l U^-1 (data alone, and with the prior's
    Lambda) every 250 ms: what the measurements say about the payload."""
    import math

    import numpy as np

    import drakeft.payload.estimator as pe
    import drakeft.payload.experiment as ex

    rows = []
    update = pe.PayloadEstimator.update

    def logged(self, q, v, tau):
        out = update(self, q, v, tau)
        if self._k > 0 and self._k % 250 == 0:
            U = self._ft.information_matrix(self._ftstate)
            shift = self._ft.initial_information * self._ft.status(self._ftstate)[1]
            A = U + shift * np.eye(10)
            var = self.residual_variance()
            Ap = A.copy()
            Ap[pe.INERTIA, pe.INERTIA] += self.prior_weight
            sd = np.sqrt(np.diag(var * self._l * np.linalg.inv(A)))
            sdp = np.sqrt(np.diag(var * self._l * np.linalg.inv(Ap)))
            rows.append((self._k, math.sqrt(var), sd, sdp, out.copy()))
        return out

    simulate = ex.simulate_payload
    runs = {}
    try:
        for mode in (True, "truth"):
            pe.PayloadEstimator.update = logged if mode is True else update

            def patched(*a, _mode=mode, **k):
                if k.get("use_estimate") and a[1]:
                    k["use_estimate"] = _mode
                return simulate(*a, **k)

            ex.simulate_payload = patched
            runs[mode] = ex._simulate(config, config.payloads)
        ex.simulate_payload = simulate
        base = ex._simulate(config, [], K=runs[True].K)
    finally:
        pe.PayloadEstimator.update = update
        ex.simulate_payload = simulate

    def rmse(run, a, b):
        sel = (run.t >= a) & (run.t < b)
        return float(np.sqrt(np.mean((run.q[sel] - run.q_d[sel]) ** 2)))

    print(f"\n{name}: windowed RMSE (rad)")
    print("| window s | estimate | truth | no payload |\n|---|---|---|---|")
    for a in np.arange(0.0, config.duration - 1e-9, 0.25):
        print(
            f"| {a:.2f} | {rmse(runs[True], a, a + 0.25):.2e} | "
            f"{rmse(runs['truth'], a, a + 0.25):.2e} | {rmse(base, a, a + 0.25):.2e} |"
        )
    h = config.time_step
    lag = int(round(config.sensors.velocity_window / (2 * h)))
    truth = runs[True].phi_true
    print(
        f"\n{name}: the FT fit's standard deviations (sigma_f^2 l U^-1; I about "
        "the link origin, kg m^2: ixx ixy ixz iyy iyz izz)"
    )
    print(
        "| t s | sigma_f N m | m kg | I, data alone | I, with prior | izz est "
        "| izz true |"
    )
    print("|---|---|---|---|---|---|---|")
    for k, sf, sd, sdp, phi in rows:
        i = min(k + lag, len(truth) - 1)
        print(
            f"| {(k + lag) * h:.2f} | {sf:.1e} | {sd[0]:.1e} | "
            f"{' '.join(f'{x:.1e}' for x in sd[4:])} | "
            f"{' '.join(f'{x:.1e}' for x in sdp[4:])} | {phi[9]:.2e} | "
            f"{truth[i, 9]:.2e} |"
        )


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
    parser.add_argument(
        "--diagnose",
        action="store_true",
        help="instead of the table: windowed (0.25 s) RMSE with the estimate, "
        "the true payload and no payload in the controller, and the FT fit's "
        "own standard deviations of the payload parameters every 250 ms",
    )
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
            if args.diagnose:
                _diagnose(cfg, f"{robot}, {trajectory}")
                continue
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
