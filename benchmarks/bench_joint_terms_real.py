"""The adaptive controllers that read an estimate, with friction, under
realistic sensors (issue 20, item 3).

For each arm (Baxter, Panda, UR5), sensor set (the two of
diagrams/benchmark_real_signals.yaml), regressor (``filtered``,
``acceleration``) and controller (``ft``: !AdaptiveFiniteTime, ``composite``:
!Composite, ``na2015``: !Na2015), with the default estimator beside it
(DynamicFiniteTime, its settings chosen by the rule of
drakeft.experiments.dynamic.auto), three runs of the same sensors:

- ``frictionless``: no friction in the plant or the model;
- ``compensated``: friction in the plant and the model, the controller
  compensating it (the default);
- ``uncompensated``: the same with ``compensate_joint_terms: false`` (FT and
  composite; Na2015 reads the estimator's information, which has the
  friction columns: it has no opt-out).

Figures of each run: tracking RMSE after 5 s (and its ratio to the
frictionless run of the same cell; also over the last 2 s),
``final_rel_error`` (the controller's inertial base parameters),
``estimator_final_rel_error`` (every estimator parameter, friction
included), ``batch_ls_settled_rel_error``, and two consistency checks read
from the final context: ``fed_back_mismatch``, the largest difference
between the estimate the JointTermFeedforward reads and the estimator's
estimate port (FT), and ``reported_mismatch``, between that port and the
last logged estimate that metrics.json reports
(``estimator_final_rel_error``). A run that raises or ends non-finite is
``diverged``.

Rows are appended to --out (JSON lines) as they finish (a cut run keeps its
cells; cells already in the file are skipped), and the table is printed at
the end (and by --table FILE alone).

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=$PWD nice -n 5 \
        python benchmarks/bench_joint_terms_real.py --duration 10 \
            --robots baxter panda ur5 --sensor-sets enc17 enc14 \
            --regressors filtered acceleration --controllers ft composite na2015 \
            --out /tmp/joint_terms_real.jsonl
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
import traceback
from pathlib import Path

import numpy as np

from drakeft.experiments.dynamic import DynamicExperimentConfig
from drakeft.experiments.dynamic.config import (
    AdaptiveFiniteTime,
    Composite,
    DynamicFiniteTime,
    FrictionConfig,
    Na2015,
)
from drakeft.experiments.dynamic.run import run_dynamic_experiment
from drakeft.experiments.robot import RobotConfig
from drakeft.systems.sensors import SensorsConfig

#: The friction of diagrams/real_signals_baxter.yaml (7 joints); UR5 (6
#: joints) takes the first six.
VISCOUS = [1.0, 1.0, 0.5, 0.5, 0.2, 0.2, 0.05]
COULOMB = [0.5, 0.5, 0.3, 0.3, 0.1, 0.1, 0.05]
JOINTS = {"baxter": 7, "panda": 7, "ur5": 6}

#: The two sensor sets of diagrams/benchmark_real_signals.yaml.
SENSOR_SETS = {
    "enc17": dict(
        encoder_resolution=2.0 * math.pi / 2**17,
        velocity="savitzky_golay",
        velocity_window=0.004,
        torque_noise_sigma=0.05,
    ),
    "enc14": dict(
        encoder_resolution=2.0 * math.pi / 2**14,
        velocity="savitzky_golay",
        velocity_window=0.01,
        torque_noise_sigma=0.15,
        delay_steps=2,
    ),
}
RUNS = ("frictionless", "compensated", "uncompensated")


def controller_config(kind: str, regressor: str, compensate: bool):
    if kind == "ft":
        return AdaptiveFiniteTime(compensate_joint_terms=compensate)
    if kind == "composite":
        return Composite(regressor=regressor, compensate_joint_terms=compensate)
    if kind == "na2015":
        return Na2015()
    raise ValueError(f"unknown controller {kind!r}")


def make_config(robot, sensors, regressor, controller, run, duration, seed=0):
    n = JOINTS[robot]
    kwargs = {}
    if run != "frictionless":
        kwargs["friction"] = FrictionConfig(
            viscous=VISCOUS[:n], coulomb=COULOMB[:n], coulomb_velocity=0.05
        )
    return DynamicExperimentConfig(
        robot=RobotConfig(name=robot),
        controller=controller_config(controller, regressor, run != "uncompensated"),
        estimator=DynamicFiniteTime(regressor=regressor),
        sensors=SensorsConfig(**SENSOR_SETS[sensors], seed=seed),
        duration=duration,
        **kwargs,
    )


def settled_rmse(result, start: float = 5.0) -> float:
    k = result.t >= start
    e = result.q[k] - result.q_d[k]
    return float(np.sqrt(np.mean(e**2)))


def consistency(sim, result) -> dict:
    """The estimate fed back (the feedforward's input) against the
    estimator's port, and that port against the last logged estimate."""
    diagram, root = sim.get_system(), sim.get_context()
    out = {"fed_back_mismatch": None, "reported_mismatch": None}
    names = {s.get_name(): s for s in diagram.GetSystems()}
    est = names.get("estimator")
    if est is None:
        return out
    port = est.get_output_port_estimated_parameters()
    value = port.Eval(est.GetMyContextFromRoot(root))
    ff = names.get("joint_term_feedforward")
    if ff is not None:
        fed = ff.get_input_port_estimator().Eval(ff.GetMyContextFromRoot(root))
        out["fed_back_mismatch"] = float(np.max(np.abs(fed - value)))
    # the logs of that port: what metrics.json's estimator_final_rel_error
    # reads (its last sample)
    index = port.get_index()
    for (sink, _), (source, k) in diagram.connection_map().items():
        if source is est and k == index and hasattr(sink, "FindLog"):
            data = sink.FindLog(root).data()  # FindLog takes the root context
            mismatch = float(np.max(np.abs(data[:, -1] - value)))
            out["reported_mismatch"] = max(out["reported_mismatch"] or 0.0, mismatch)
    return out


def run_cell(robot, sensors, regressor, controller, run, duration) -> dict:
    row = dict(robot=robot, sensors=sensors, regressor=regressor, controller=controller)
    row["run"] = run
    config = make_config(robot, sensors, regressor, controller, run, duration)
    held = {}
    t0 = time.perf_counter()
    try:
        result = run_dynamic_experiment(config, monitor=lambda s: held.update(sim=s))
    except Exception as err:  # a diverged run is a result of this table
        row.update(diverged=True, error=f"{type(err).__name__}: {err}".splitlines()[0])
        traceback.print_exc()
        return row
    m = result.metrics
    row["wall_s"] = time.perf_counter() - t0
    row["load_average"] = os.getloadavg()[0]
    row["tracking_rmse_after_5s"] = settled_rmse(result)
    row["tracking_rmse_last_2s"] = settled_rmse(result, duration - 2.0)
    for key in (
        "final_rel_error",
        "estimator_final_rel_error",
        "batch_ls_settled_rel_error",
        "num_estimator_parameters",
    ):
        row[key] = m.get(key)
    row["has_feedforward"] = "joint_term_feedforward" in {
        s.get_name() for s in held["sim"].get_system().GetSystems()
    }
    row.update(consistency(held["sim"], result))
    finite = [
        row["tracking_rmse_after_5s"],
        row["final_rel_error"],
        row["estimator_final_rel_error"],
    ]
    row["diverged"] = not all(x is None or math.isfinite(x) for x in finite)
    return row


def key(row) -> tuple:
    return tuple(row[k] for k in ("robot", "sensors", "regressor", "controller", "run"))


def fmt(x, spec=".2e") -> str:
    return "-" if x is None else format(x, spec)


def _rmse(r):
    if r is None:
        return None
    if r.get("diverged"):
        return "diverged"
    return r["tracking_rmse_after_5s"]


def _with_ratio(r, base) -> str:
    x = _rmse(r)
    if x is None or isinstance(x, str):
        return x or "-"
    if isinstance(base, float) and base > 0:
        return f"{x:.2e} ({x / base:.2f}x)"
    return f"{x:.2e}"


def table(rows) -> str:
    by = {key(r): r for r in rows}
    lines = [
        "| arm | sensors | regressor | controller | frictionless RMSE | "
        "compensated RMSE (ratio) | uncompensated RMSE (ratio) | final_rel_error "
        "| estimator_final_rel_error | batch floor (settled) |",
        "|---|---|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    cells = sorted({k[:4] for k in by})
    for cell in cells:
        free, comp, unc = (by.get(cell + (r,)) for r in RUNS)

        base = _rmse(free)
        c = comp or {}
        lines.append(
            f"| {cell[0]} | {cell[1]} | {cell[2]} | {cell[3]} | "
            f"{base if isinstance(base, str) else fmt(base)} | "
            f"{_with_ratio(comp, base)} | {_with_ratio(unc, base)} | "
            f"{fmt(c.get('final_rel_error'))} | "
            f"{fmt(c.get('estimator_final_rel_error'))} | "
            f"{fmt(c.get('batch_ls_settled_rel_error'))} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--robots", nargs="+", default=["baxter", "panda", "ur5"])
    parser.add_argument("--sensor-sets", nargs="+", default=list(SENSOR_SETS))
    parser.add_argument("--regressors", nargs="+", default=["filtered", "acceleration"])
    parser.add_argument(
        "--controllers", nargs="+", default=["ft", "composite", "na2015"]
    )
    parser.add_argument("--runs", nargs="+", default=list(RUNS))
    parser.add_argument("--out", default="/tmp/joint_terms_real.jsonl")
    parser.add_argument("--table", help="print the table of this file and exit")
    args = parser.parse_args()
    if args.table:
        rows = [json.loads(x) for x in Path(args.table).read_text().splitlines()]
        print(table(rows))
        return
    out = Path(args.out)
    done = set()
    if out.exists():
        done = {key(json.loads(x)) for x in out.read_text().splitlines() if x}
    for robot in args.robots:
        for sensors in args.sensor_sets:
            for regressor in args.regressors:
                for controller in args.controllers:
                    for run in args.runs:
                        if run == "uncompensated" and controller == "na2015":
                            continue
                        k = (robot, sensors, regressor, controller, run)
                        if k in done:
                            continue
                        row = run_cell(*k, args.duration)
                        print(json.dumps(row), flush=True)
                        with out.open("a") as f:
                            f.write(json.dumps(row) + "\n")
    rows = [json.loads(x) for x in out.read_text().splitlines() if x]
    print(table(rows))


if __name__ == "__main__":
    main()
