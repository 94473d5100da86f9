"""Finite-time kinematic estimation of the Baxter DH lengths (paper Figs. 4-13).

Runs five simulations of the kinematic-estimation diagram with the paper's
setup (diagrams/kinematic_estimation.yaml): the FT estimator, the gradient
baseline, and the FT estimator with measurement noise sigma in {0.005, 0.01,
0.02}. Writes to --out: PNG figures (fig04..fig13), metrics.json, logs.npz and
the config used (config.yaml). With --gradient-sweep it first runs the gradient
baseline over a gain grid and writes gradient_sweep.json (the YAML's
gradient_gain is the best of that sweep).

    python diagrams/kinematic_estimation.py --out results/kinematic [--duration 40]
"""

import argparse
import sys
import time
from pathlib import Path

from drakeft.experiments.kinematic import load_kinematic_config
from drakeft.experiments.paper import reproduce_kinematic
from drakeft.io import atomic_output_dir

HERE = Path(__file__).resolve().parent
DEFAULT_CONFIG = HERE / "kinematic_estimation.yaml"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument(
        "--duration", type=float, default=None, help="simulated seconds (default: YAML)"
    )
    parser.add_argument("--config", type=Path, default=DEFAULT_CONFIG)
    parser.add_argument(
        "--jobs", type=int, default=2, help="worker processes for the runs"
    )
    parser.add_argument(
        "--gradient-sweep",
        action="store_true",
        help="also sweep the gradient gain (writes gradient_sweep.json)",
    )
    args = parser.parse_args(argv)

    start = time.perf_counter()
    overrides = {} if args.duration is None else {"duration": args.duration}
    config = load_kinematic_config(args.config, overrides)
    with atomic_output_dir(args.out) as tmp:
        metrics = reproduce_kinematic(config, tmp, args.jobs, args.gradient_sweep)
    for name, r in metrics["runs"].items():
        print(
            f"{name:16s} max|err| {max(r['final_abs_error']):.2e} m  "
            f"t<1mm {r['time_to_1mm']}  bound {r['theorem1_bound']}  "
            f"wall {r['wall_time_s']:.1f} s",
            file=sys.stderr,
        )
    print(f"total {time.perf_counter() - start:.1f} s -> {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
