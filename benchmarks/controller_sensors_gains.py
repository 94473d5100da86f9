"""Runs with the controller reading the declared sensors (``controller_sensors:
true``) against the same runs reading the plant's state, gains left unset
(issue 20 item 1 for the controller; drakeft.experiments.dynamic.delay_gains).

Each cell: robot (Baxter, Panda, UR5) with joint friction, 17-bit encoders,
a Savitzky-Golay velocity for the estimator (the controller reads the
difference estimate), 0.05 N m torque noise; a controller; controller_sensors
true or false. Printed per cell: finite (or the divergence time), tracking
RMSE after min(5 s, T/2) (rad), final_rel_error (the controller's estimate),
estimator_final_rel_error (FT's estimator), the gains' source, K1[0] and
Gamma_d. Run it from a checkout (PYTHONPATH picks the code: the same script
with PYTHONPATH=<an older checkout> gives the figures before the rule).

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=$PWD nice -n 5 python \
        benchmarks/controller_sensors_gains.py --duration 30 --arms baxter panda ur5 \
        --controllers ft composite slotine_li natural --json /tmp/csens.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
import time
from pathlib import Path

CONTROLLERS = {
    "ft": "controller: !AdaptiveFiniteTime {}",
    "composite": "controller: !Composite {}\nestimator: none",
    "slotine_li": "controller: !SlotineLi {}\nestimator: none",
    "natural": "controller: !NaturalAdaptive {}\nestimator: none",
}
FRICTION = {
    7: ("[1.0, 1.0, 0.5, 0.5, 0.2, 0.2, 0.05]", "[0.5, 0.5, 0.3, 0.3, 0.1, 0.1, 0.05]"),
    6: ("[1.0, 1.0, 0.5, 0.2, 0.2, 0.05]", "[0.5, 0.5, 0.3, 0.1, 0.1, 0.05]"),
}
JOINTS = {"baxter": 7, "panda": 7, "ur5": 6}


def config_text(arm, controller, reads: bool, duration: float, tau=0.0) -> str:
    viscous, coulomb = FRICTION[JOINTS[arm]]
    return f"""robot:
  name: {arm}
{CONTROLLERS[controller]}
duration: {duration}
time_step: 0.0005
friction:
  viscous: {viscous}
  coulomb: {coulomb}
  coulomb_velocity: 0.05
sensors:
  encoder_resolution: 4.7936899621426287e-05
  velocity: savitzky_golay
  velocity_window: 0.005
  velocity_time_constant: {tau}
  torque_noise_sigma: 0.05
controller_sensors: {"true" if reads else "false"}
"""


def run_cell(arm, controller, reads, duration, tmp: Path, tau=0.0) -> dict:
    from drakeft.configs import load_config
    from drakeft.experiments.dynamic import run_dynamic_experiment
    from drakeft.experiments.dynamic.gains import resolve_gains, robot_of

    path = tmp / f"{arm}_{controller}_{int(reads)}.yaml"
    path.write_text(config_text(arm, controller, reads, duration, tau))
    _, config = load_config(path)
    gains = resolve_gains(config, robot_of(config))
    t0 = time.perf_counter()
    m = run_dynamic_experiment(config).metrics
    wall = time.perf_counter() - t0
    diverged = m.get("diverged")
    rel = m.get("final_rel_error")
    return dict(
        arm=arm,
        controller=controller,
        controller_sensors=reads,
        finite=diverged is None
        and math.isfinite(m["tracking_rmse_overall"] or math.nan),
        diverged_at=None if diverged is None else diverged.get("time"),
        tracking_rmse=m["tracking_rmse_overall"],
        final_rel_error=rel,
        estimator_final_rel_error=m.get("estimator_final_rel_error"),
        source=gains.source,
        K1_0=float(gains.K1[0]),
        gamma=float(gains.adaptation_gain),
        auto_settings=sorted(m.get("auto_settings", {})),
        wall_s=wall,
    )


def _g(x) -> str:
    return "-" if x is None else format(x, ".3g")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--arms", nargs="+", default=list(JOINTS), choices=JOINTS)
    parser.add_argument(
        "--controllers", nargs="+", default=["ft"], choices=list(CONTROLLERS)
    )
    parser.add_argument(
        "--reads", nargs="+", default=["true", "false"], choices=["true", "false"]
    )
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument(
        "--velocity-time-constant", type=float, default=0.0,
        help="sensors.velocity_time_constant (s) of every cell",
    )  # fmt: skip
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f}", flush=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for arm in args.arms:
            for controller in args.controllers:
                for reads in args.reads:
                    try:
                        r = run_cell(arm, controller, reads == "true",
                                     args.duration, Path(tmp),
                                     args.velocity_time_constant)  # fmt: skip
                    except ValueError as e:
                        r = dict(arm=arm, controller=controller,
                                 controller_sensors=reads == "true", finite=False,
                                 error=str(e).splitlines()[0])  # fmt: skip
                    rows.append(r)
                    print(json.dumps(r), flush=True)
                    if args.json:  # whole file or none: a temporary, renamed
                        tmp = args.json.with_name(f".{args.json.name}.partial")
                        tmp.write_text(json.dumps(rows, indent=1))
                        os.replace(tmp, args.json)
    print(
        "| arm | controller | controller_sensors | finite | tracking RMSE (rad) "
        "| final_rel_error | gains |"
    )
    print("|---|---|---|---|---:|---:|---|")
    for r in rows:
        ok = "yes" if r["finite"] else f"no ({r.get('diverged_at') or r.get('error')})"
        rel = r.get("final_rel_error")
        print(
            f"| {r['arm']} | {r['controller']} | {r['controller_sensors']} | {ok} | "
            f"{_g(r.get('tracking_rmse'))} | {_g(rel)} | {r.get('source', '-')} |"
        )
    print(f"load average {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
