"""`drakeft identify` on 20-s, ~1 kHz, 7-joint synthetic logs: accuracy and time.

For Baxter and Panda: a synthetic log (drakeft.identification.synthetic, default
config: jittery 0.7-1.3 ms steps with 1 % gaps up to 9 ms, noise sigma_tau =
0.05 N m, sigma_v = 5e-4 rad/s) is written as NPZ, CSV and a ROS 2 bag and
identified by the CLI in a fresh process (as a user runs it: imports and numba's
cache load included). Prints, per robot, format and method: the relative error
of the base parameters ||theta_r - theta_r,true|| / ||theta_r,true||, the
held-out torque RMSE (in units of sigma_tau and vs the nominal URDF) and the
wall time; and a yardstick measured in the same run (20000 MultibodyPlant
CalcInverseDynamics calls) so that times can be compared across machines.

    python benchmarks/bench_identify.py [--repeats 3] [--robots baxter panda]
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from pydrake.multibody.tree import MultibodyForces

from drakeft.identification import IdentificationModel
from drakeft.identification.synthetic import SyntheticConfig, simulate_log
from drakeft.logs import write_bag, write_csv, write_npz


def yardstick(model: IdentificationModel, calls: int = 20000) -> float:
    plant = model.plant
    context = plant.CreateDefaultContext()
    forces = MultibodyForces(plant)
    Q, V, A = model.regressor.sample_states(100, seed=0)
    start = time.perf_counter()
    for k in range(calls):
        plant.SetPositions(context, Q[k % 100])
        plant.SetVelocities(context, V[k % 100])
        plant.CalcInverseDynamics(context, A[k % 100], forces)
    return time.perf_counter() - start


def run_cli(log: Path, robot: str, out: Path) -> tuple[float, dict]:
    start = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "drakeft.cli", "identify", str(log), "--robot", robot,
         "--out", str(out)],
        check=True,
        capture_output=True,
    )  # fmt: skip
    wall = time.perf_counter() - start
    return wall, json.loads((out / "identification.json").read_text())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="NPZ runs per robot")
    parser.add_argument("--robots", nargs="+", default=["baxter", "panda"])
    args = parser.parse_args()
    rows = []
    sticks = []
    for robot in args.robots:
        model = IdentificationModel(robot)
        sticks.append(yardstick(model))
        synthetic = simulate_log(robot, SyntheticConfig(duration=20.0), model=model)
        sigma = synthetic.config.tau_noise
        truth = synthetic.theta_base
        with tempfile.TemporaryDirectory() as tmp:
            tmp = Path(tmp)
            write_npz(synthetic.log, tmp / "log.npz")
            write_csv(synthetic.log, tmp / "log.csv")
            write_bag(synthetic.log, tmp / "bag")
            runs = [("npz", tmp / "log.npz")] * args.repeats
            runs += [("csv", tmp / "log.csv"), ("bag", tmp / "bag")]
            for i, (fmt, path) in enumerate(runs):
                wall, data = run_cli(path, robot, tmp / f"out{i}")
                nominal = data["nominal_validation"]["torque_rmse_overall"]
                for method, m in data["methods"].items():
                    values = np.array(m["base_parameters"]["values"])
                    rows.append(
                        dict(
                            robot=robot,
                            format=fmt,
                            method=method,
                            rel=np.linalg.norm(values - truth) / np.linalg.norm(truth),
                            rmse=m["validation"]["torque_rmse_overall"] / sigma,
                            better=nominal / m["validation"]["torque_rmse_overall"],
                            time=m["wall_time_s"],
                            pre=data["preprocessing_wall_time_s"],
                            total=wall,
                            samples=data["log"]["samples"],
                        )
                    )
        sticks.append(yardstick(model))
    print(
        f"yardstick (20000 CalcInverseDynamics): median {np.median(sticks):.2f} s "
        f"(min {min(sticks):.2f}, max {max(sticks):.2f})\n"
    )
    print(
        "| robot | format | method | rel. error base params | held-out RMSE / sigma "
        "| vs nominal | method time (s) | smoothing + regressor (s) "
        "| whole command (s) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    keys = sorted({(r["robot"], r["format"], r["method"]) for r in rows})
    order = {"npz": 0, "csv": 1, "bag": 2, "batch": 0, "physical": 1, "online": 2}
    keys.sort(key=lambda k: (k[0], order[k[1]], order[k[2]]))
    for key in keys:
        sel = [r for r in rows if (r["robot"], r["format"], r["method"]) == key]

        def med(f, sel=sel):
            return float(np.median([r[f] for r in sel]))

        print(
            f"| {key[0]} | {key[1]} | {key[2]} | {100 * med('rel'):.3f} % | "
            f"{med('rmse'):.3f} | {med('better'):.1f}x | {med('time'):.2f} | "
            f"{med('pre'):.2f} | {med('total'):.1f} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
