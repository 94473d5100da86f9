"""Issue 21's synthetic acceptance cases, measured: identification from logs
with the disturbances of real ones.

For Baxter and Panda, 20-s logs at ~1 kHz with jittery stamps
(drakeft.identification.synthetic), one disturbance each: colored (low-pass)
torque noise, 1 % torque spikes of 20 sigma (least squares and the Huber loss),
stick-slip (Stribeck) friction, 30 % of the samples dropped in bursts; and a
log identified on one trajectory, validated on another of the same arm
(``validate_log``). Each row: the cut-off chosen by cross-validation, and per
method the relative error of the base parameters ||theta - theta*|| / ||theta*||
and the held-out torque RMSE in units of sigma, the RMS of the noise that the
held-out torque carries (log minus the noise-free torque: the white noise's
sigma, the colored noise's, or with 1 % spikes of 20 sigma about 2.2 times
the white sigma, which no prediction can beat), against the measured torque
and against the noise-free torque; and the Stribeck velocity adopted
(drakeft.identification.stribeck; '-' for none).

    PYTHONPATH=$PWD python benchmarks/bench_identify_real.py [--robots baxter]
"""

import argparse
import time

import numpy as np

from drakeft.identification import IdentificationModel, identify
from drakeft.identification.synthetic import SyntheticConfig, simulate_log

CASES = {
    "clean": {},
    "colored noise (10 Hz)": {"tau_noise_cutoff": 10.0},
    "1 % spikes of 20 sigma": {"spike_fraction": 0.01},
    "1 % spikes, Huber": {"spike_fraction": 0.01},
    "stick-slip (+50 %)": {"stick_slip": 0.5},
    "30 % dropped in bursts": {"drop_fraction": 0.3},
    "validate on another trajectory": {},
}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", default="baxter,panda")
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--cases", default="", help="substring of the cases to run")
    args = parser.parse_args()
    print("| robot | case | cut-off (Hz) | method | base error | RMSE / sigma "
          "(measured) | RMSE / sigma (noise-free) | Stribeck v_s | time (s) |"
          )  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|")
    for robot in args.robots.split(","):
        model = IdentificationModel(robot)
        for case, change in CASES.items():
            if args.cases not in case:
                continue
            config = SyntheticConfig(duration=args.duration, **change)
            synthetic = simulate_log(robot, config, model=model)
            other = None
            if case.startswith("validate"):
                config2 = SyntheticConfig(duration=args.duration, trajectory_seed=1)
                other = simulate_log(robot, config2, model=model)
            start = time.perf_counter()
            dut = identify(
                synthetic.log,
                robot,
                model=model,
                robust="huber" if "Huber" in case else None,
                validate_log=None if other is None else other.log,
            )
            wall = time.perf_counter() - start
            val = dut.validation_log
            # the noise-free torque at the held-out stamps
            exact_t = synthetic.log.t
            rows = np.searchsorted(exact_t, val.t)
            clean = synthetic.exact[3][rows]
            sigma = float(np.sqrt(np.mean((val.tau - clean) ** 2)))
            if other is not None:
                sigma_other = float(
                    np.sqrt(np.mean((other.log.tau - other.exact[3]) ** 2))
                )
            stribeck = dut.smoothing.get("stribeck", {}).get("velocity_rad_s")
            for name, m in dut.methods.items():
                err = np.linalg.norm(m.fit.values - synthetic.theta_base) / (
                    np.linalg.norm(synthetic.theta_base)
                )
                measured = m.torque_rmse_overall / sigma
                if other is not None:
                    measured = m.validation_log["torque_rmse_overall"] / sigma_other
                    pred_clean = np.nan
                else:
                    pred_clean = np.sqrt(np.mean((m.predicted - clean) ** 2)) / sigma
                print(
                    f"| {robot} | {case} | {dut.smoothing['cutoff_hz']:g} | {name} | "
                    f"{100 * err:.2f} % | {measured:.3f} | {pred_clean:.3f} | "
                    f"{stribeck or '-'} | {wall:.1f} |",
                    flush=True,
                )


if __name__ == "__main__":
    main()
