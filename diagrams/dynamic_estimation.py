"""Dynamic estimation and adaptive control of the Baxter arm (Figs. 16-25, Table III).

Runs the paper's setup (Section V-B; diagrams/dynamic_estimation.yaml) with the
FT controller and estimator, the adaptive law after [26], the Slotine-Li
gradient law, a PID controller, the FT law without model reduction (70
parameters), and the FT law with the literal sign robust term (chattering
comparison). Writes to --out:

- fig16..fig22_tracking_joint*.png, fig23_tracking_rmse.png,
  fig24_parameters.png, fig25_parameter_rmse.png, robust_term_chattering.png;
- table3.md, table3.csv (every base parameter: real, FT, adaptive, Slotine-Li);
- metrics.json, logs.npz, config.yaml.

    python diagrams/dynamic_estimation.py --out results/dynamic [--duration 30]
"""

import argparse
import sys
import time
from pathlib import Path

from drakeft.experiments.dynamic import load_dynamic_config
from drakeft.experiments.paper import DYNAMIC_RUNS, reproduce_dynamic
from drakeft.io import atomic_output_dir

HERE = Path(__file__).resolve().parent
DEFAULT_CONFIG = HERE / "dynamic_estimation.yaml"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        help="simulated time per run (s); default from the config",
    )
    parser.add_argument("--config", type=Path, default=DEFAULT_CONFIG)
    parser.add_argument(
        "--runs",
        nargs="*",
        default=list(DYNAMIC_RUNS),
        help=f"subset of {list(DYNAMIC_RUNS)} (ft is always run)",
    )
    args = parser.parse_args(argv)
    unknown = [k for k in args.runs if k not in DYNAMIC_RUNS]
    if unknown:
        parser.error(f"unknown runs {unknown}; choose from {list(DYNAMIC_RUNS)}")
    overrides = {} if args.duration is None else {"duration": args.duration}
    config = load_dynamic_config(args.config, **overrides)

    t_start = time.perf_counter()
    with atomic_output_dir(args.out) as tmp:
        metrics = reproduce_dynamic(config, tmp, args.runs)
    for name, m in metrics["controllers"].items():
        print(
            f"{name:10s} tracking RMSE {m['tracking_rmse_overall']:.3g} rad, rel. "
            f"param error {m['final_rel_error']}, wall {m['wall_time_s']:.1f} s "
            f"({m['realtime_factor']:.2f}x realtime)",
            file=sys.stderr,
        )
    print(f"wrote {args.out} in {time.perf_counter() - t_start:.1f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
