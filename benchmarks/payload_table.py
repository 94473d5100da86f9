"""Payload pick-up and swap on Panda and Baxter: errors and times (issue 23).

For each robot, a closed-loop run on the shipped excitation trajectory
(drakeft.payload.simulate, 1 kHz, torque noise ``--noise`` N m): pick-up of
the issue's default 2-kg box (centre 5 cm off the flange) at 0.3 s, swap for a
1-kg payload at 2.5 s, end at 4.5 s. Prints, per event, the final mass and
centre-of-mass errors, the relative error of the 3 x 3 inertia about the
centre of mass (Frobenius), the settling times to 2 % / 5 mm, whether the
estimate was physically consistent at every step, and the tracking RMSE in
the last 0.5 s before each event's end next to the same window of the run
without a payload.

Run: python benchmarks/payload_table.py [--robots panda baxter] [--noise 0.05]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from drakeft.payload.simulate import (
    DEFAULT_PAYLOAD,
    PayloadEvent,
    payload_metrics,
    simulate_payload,
)

SWAP = PayloadEvent(2.5, 1.0, [0.03, -0.02, 0.08], [0.002, 0.003, 0.004, 0, 0, 0])
EMPTY = PayloadEvent(0.0, 0.0, [0.0, 0.0, 0.0], [0.0] * 6)


def _I(six):
    ixx, iyy, izz, ixy, ixz, iyz = six
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def _rmse(run, a, b):
    sel = (run.t >= a) & (run.t < b)
    return float(np.sqrt(np.mean((run.q[sel] - run.q_d[sel]) ** 2)))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=["panda", "baxter"])
    parser.add_argument("--noise", type=float, default=0.05)
    args = parser.parse_args(argv)
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    pick = PayloadEvent(0.3, DEFAULT_PAYLOAD.mass, DEFAULT_PAYLOAD.com,
                        DEFAULT_PAYLOAD.inertia)  # fmt: skip
    events = [pick, SWAP]
    for robot in args.robots:
        t0 = time.perf_counter()
        run = simulate_payload(robot, events, duration=4.5, torque_noise=args.noise)
        empty = simulate_payload(robot, [EMPTY], duration=4.5, torque_noise=args.noise)
        wall = time.perf_counter() - t0
        ends = [2.5, 4.5]
        print(f"{robot}: noise {args.noise} N m, wall {wall:.1f} s for both runs")
        lam, raw = run.min_eigenvalue.min(), run.raw_min_eigenvalue.min()
        print(
            f"  physically consistent every step: {lam >= -1e-12} (min eigenvalue "
            f"{lam:.1e}; raw FT estimate {raw:.1e})"
        )
        for m, e, end in zip(payload_metrics(run), events, ends, strict=True):
            k = int(np.searchsorted(run.t, end - 1e-9)) - 1
            _, _, I_hat = run.vendor(k)
            I_true = _I(e.inertia)
            inertia_err = np.linalg.norm(I_hat - I_true) / np.linalg.norm(I_true)
            print(
                f"  event at {e.time} s ({e.mass} kg): final mass error "
                f"{100 * m['final_mass_rel_error']:.3f} %, com error "
                f"{1e3 * m['final_com_error_m']:.2f} mm, inertia error "
                f"{100 * inertia_err:.0f} %; mass within 2 % after "
                f"{m['time_to_mass_2pct_s']} s, com within 5 mm after "
                f"{m['time_to_com_5mm_s']} s"
            )
            print(
                f"    tracking RMSE [{end - 0.5}, {end}) s: "
                f"{_rmse(run, end - 0.5, end):.2e} rad, without payload "
                f"{_rmse(empty, end - 0.5, end):.2e} rad"
            )
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
