"""The composite controller with friction in the plant (issue 20, item 3).

Baxter (or ``--robot panda``), ideal sensors, defaults (controller: !Composite,
estimator: none):
tracking RMSE after 5 s without friction, with friction compensated (the law
on [Phi_r; theta_f]) and with friction uncompensated
(compensate_joint_terms: false), and the controller's friction estimate at the
end against the plant's true values (the oracle).

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=$PWD nice -n 5 \
        python benchmarks/bench_composite_friction.py [--duration 10] [--robot panda]
            [--controller na2015]
"""

from __future__ import annotations

import argparse
import json
import os

import numpy as np

from drakeft.experiments.dynamic import DynamicExperimentConfig
from drakeft.experiments.dynamic.build import robot_of
from drakeft.experiments.dynamic.config import (
    Composite,
    FrictionConfig,
    Na2015,
    NoEstimator,
)
from drakeft.experiments.dynamic.joint_terms import joint_terms
from drakeft.experiments.dynamic.run import run_dynamic_experiment
from drakeft.experiments.robot import RobotConfig

VISCOUS = [1.0, 1.0, 0.5, 0.5, 0.2, 0.2, 0.05]
COULOMB = [0.5, 0.5, 0.3, 0.3, 0.1, 0.1, 0.05]
ARMATURE = [0.05, 0.05, 0.02, 0.02, 0.005, 0.005, 0.005]
FRICTION = FrictionConfig(viscous=VISCOUS, coulomb=COULOMB, coulomb_velocity=0.05)


def settled_rmse(result, start: float = 5.0) -> float:
    k = result.t >= start
    e = result.q[k] - result.q_d[k]
    return float(np.sqrt(np.mean(e**2)))


def run(
    duration: float,
    friction,
    compensate: bool,
    armature=(),
    robot="baxter",
    controller="composite",
) -> dict:
    """One run's figures: tracking RMSE after 5 s and, when compensated, the
    controller's joint-term estimate against the plant's values."""
    kwargs = {} if friction is None else {"friction": friction}
    if armature:
        kwargs["armature"] = list(armature)
    if controller == "na2015":  # reads the default estimator's information
        kwargs["controller"] = Na2015()
    else:
        kwargs["controller"] = Composite(compensate_joint_terms=compensate)
        kwargs["estimator"] = NoEstimator()
    config = DynamicExperimentConfig(
        robot=RobotConfig(name=robot), duration=duration, **kwargs
    )
    held = {}
    result = run_dynamic_experiment(config, monitor=lambda s: held.update(sim=s))
    out = {"tracking_rmse_after_5s": settled_rmse(result)}
    out["final_rel_error_inertial"] = result.metrics.get("final_rel_error")
    sim = held["sim"]
    ctrl = sim.get_system().GetSubsystemByName("controller")
    law = getattr(ctrl, "control_law", None) or ctrl.law
    if law.joint_terms is not None:
        phi = ctrl.get_output_port_full_parameters().Eval(
            ctrl.GetMyContextFromRoot(sim.get_context())
        )
        terms = joint_terms(config, robot_of(config))
        n = terms.model.num_joints
        cols = terms.base.column_indices
        where = [i for i, c in enumerate(cols) if c >= 10 * n]
        est, true = phi[where], terms.phi_r[where]
        out["joint_term_names"] = [terms.base.names[i] for i in where]
        out["friction_names"] = list(law.joint_terms.parameter_names)
        out["friction_estimate"] = est.tolist()
        out["friction_true"] = true.tolist()
        out["friction_rel_error"] = float(
            np.linalg.norm(est - true) / np.linalg.norm(true)
        )
        out["friction_max_abs_error"] = float(np.max(np.abs(est - true)))
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--robot", default="baxter", help="baxter or panda")
    parser.add_argument("--controller", default="composite", help="or na2015")
    args = parser.parse_args()
    d, r, c = args.duration, args.robot, args.controller
    rows = {
        "no friction": run(d, None, True, robot=r, controller=c),
        "friction, compensated": run(d, FRICTION, True, robot=r, controller=c),
    }
    if c != "na2015":  # Na2015 reads the information: no opt-out
        rows["friction, compensate_joint_terms: false"] = run(
            d, FRICTION, False, robot=r
        )
    rows["friction + armature, compensated"] = run(d, FRICTION, True, ARMATURE, r, c)
    base = rows["no friction"]["tracking_rmse_after_5s"]
    for r in rows.values():
        r["ratio_to_frictionless"] = r["tracking_rmse_after_5s"] / base
    rows["load_average"] = os.getloadavg()
    print(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
