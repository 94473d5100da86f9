"""Offline payload identification from a synthetic log (issue 23, item 3).

For each robot, a ``--duration``-s synthetic log (drakeft.identification.
synthetic: Drake's inverse dynamics of the URDF arm, SyntheticConfig's noise:
q 1e-5 rad, v 5e-4 rad/s, tau 0.05 N m, plus random joint friction and
armature) with the issue's default payload (a 2-kg box, 10 cm a side, whose
centre is 5 cm off the flange) welded to the flange, through
``drakeft identify LOG --robot R --payload`` (the cut-off chosen by
cross-validation). Prints the mass and centre-of-mass errors, the relative
errors of the principal moments and the Frobenius relative error of the 3 x 3
inertia about the centre of mass, the reported standard deviations, the
condition number and the wall time.

Run: python benchmarks/payload_identify_table.py [--robots baxter panda]
     [--duration 10] [--seed 0]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from drakeft.identification.synthetic import SyntheticConfig, simulate_log
from drakeft.logs import write_npz

MASS = 2.0
COM = np.array([0.0, 0.0, 0.05])
INERTIA = [MASS * 0.02 / 12] * 3 + [0.0, 0.0, 0.0]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robots", nargs="+", default=["baxter", "panda"])
    p.add_argument("--duration", type=float, default=10.0)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    print(
        "| robot | mass error | CoM error (mm) | principal moments error | "
        "inertia error (Frobenius) | std mass (kg) | std CoM (mm) | condition "
        "| wall (s) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    I_true = np.diag(INERTIA[:3])
    for robot in args.robots:
        config = SyntheticConfig(
            duration=args.duration,
            perturbation=0.0,
            seed=args.seed,
            payload=(MASS, COM, INERTIA),
        )
        log = simulate_log(robot, config).log
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "log.npz"
            write_npz(log, path)
            start = time.perf_counter()
            subprocess.run(
                [sys.executable, "-m", "drakeft.cli", "identify", str(path),
                 "--robot", robot, "--payload", "--out", f"{tmp}/out"],
                check=True, env=env, capture_output=True,
            )  # fmt: skip
            wall = time.perf_counter() - start
            data = json.loads(Path(f"{tmp}/out/payload.json").read_text())
        mass = data["mass"]["value"]
        com = np.array(data["com"]["value"])
        inertia = np.array(data["inertia"]["value"])
        moments = np.linalg.eigvalsh(inertia) / INERTIA[0] - 1
        frob = np.linalg.norm(inertia - I_true) / np.linalg.norm(I_true)
        print(
            f"| {robot} | {100 * (mass / MASS - 1):+.3f} % | "
            f"{1e3 * np.linalg.norm(com - COM):.3f} | "
            + ", ".join(f"{100 * x:+.1f} %" for x in moments)
            + f" | {100 * frob:.1f} % | {data['mass']['std']:.2g} | "
            f"{1e3 * np.linalg.norm(data['com']['std']):.3g} | "
            f"{data['excitation']['condition']:.3g} | {wall:.1f} |"
        )


if __name__ == "__main__":
    main()
