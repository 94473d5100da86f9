"""The robot layer's figures per registered robot, from the shipped excitations.

For each robot: DOF, base-parameter count (drakeft's BaseParameters and, if
Pinocchio is installed, the rank of its joint-torque regressor), the regressor's
worst relative mismatch against MultibodyPlant inverse dynamics plus gravity over
random states, the excitation's cond(S_r stacked) (recomputed from
diagrams/excitations/NAME.yaml), the default-gains rule (omega_b, Gamma_d) and
the sampled closed loop's spectral radius and damping step ratio along it.

    python benchmarks/robot_table.py [--time-step 5e-4] [--samples 200]
"""

from __future__ import annotations

import argparse
import re
import sys

import numpy as np
from pydrake.multibody.tree import MultibodyForces

from drakeft import stability
from drakeft.excitation import FourierExcitation
from drakeft.robots import ROBOTS, RobotError, load_robot


def regressor_mismatch(model, num: int = 100, seed: int = 0) -> float:
    """max over random states of |S Phi - tau_plant|_inf / |tau_plant|_inf."""
    plant = model.plant
    context = plant.CreateDefaultContext()
    Q, V, A = model.regressor.sample_states(num, seed)
    worst = 0.0
    for q, v, a in zip(Q, V, A, strict=True):
        plant.SetPositions(context, q)
        plant.SetVelocities(context, v)
        tau = plant.CalcInverseDynamics(
            context, a, MultibodyForces(plant)
        ) - plant.CalcGravityGeneralizedForces(context)
        err = np.abs(model.regressor.regressor(q, v, a) @ model.phi - tau).max()
        worst = max(worst, err / np.abs(tau).max())
    return worst


def pinocchio_rank(model) -> int | None:
    try:
        import pinocchio as pin
    except ImportError:
        return None
    pm = pin.buildModelFromUrdf(model.config.urdf)
    if model.config.lock:
        q0 = pin.neutral(pm)
        for joint, value in model.config.lock.items():
            q0[pm.joints[pm.getJointId(joint)].idx_q] = value
        pm = pin.buildReducedModel(
            pm, [pm.getJointId(j) for j in model.config.lock], q0
        )
    data = pm.createData()
    rng = np.random.default_rng(0)
    rows = []
    for _ in range(60):
        q = np.zeros(pm.nq)
        for jm in pm.joints[1:]:
            th = rng.uniform(-np.pi, np.pi)
            if jm.nq == 2:
                q[jm.idx_q : jm.idx_q + 2] = np.cos(th), np.sin(th)
            else:
                q[jm.idx_q] = th
        rows.append(
            pin.computeJointTorqueRegressor(
                pm, data, q, rng.standard_normal(pm.nv), rng.standard_normal(pm.nv)
            )
        )
    W = np.vstack(rows)
    norms = np.linalg.norm(W, axis=0)
    W = W[:, norms > 1e-10 * norms.max()]
    sv = np.linalg.svd(W / np.linalg.norm(W, axis=0), compute_uv=False)
    return int(np.sum(sv > 1e-8 * sv[0]))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--time-step", type=float, default=5e-4, help="h (s)")
    parser.add_argument("--samples", type=int, default=200, help="per period")
    args = parser.parse_args(argv)
    h = args.time_step
    print(
        "| robot | DOF | base (pin) | regressor mismatch | cond(S_r) | omega_b "
        "rad/s | Gamma_d | spectral radius | max h lambda(M^-1 K) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for name in ROBOTS:
        try:
            model = load_robot(name)
        except RobotError as e:
            print(f"| {name} | {e} |")
            continue
        path = model.excitation_file
        traj = FourierExcitation.load(path)
        t = np.linspace(0.0, traj.period, args.samples, endpoint=False)
        Q, V, A = traj.evaluate_batch(t)
        S = model.regressor.regressor_batch(*traj.evaluate_batch(np.linspace(
            0.0, traj.period, 2000, endpoint=False)))  # fmt: skip
        cond = np.linalg.cond(model.base.reduce(S).reshape(-1, model.base.num_base))
        gains = model.default_gains(h, (Q, V, A))
        rho = stability.closed_loop_spectral_radius(
            model, model.regressor, model.base, gains, h, Q, V, A
        )
        ratio = stability.damping_step_ratio(
            model, stability.loop_damping(gains), Q, h
        ).max()
        omega = float(re.search(r"omega_b = ([0-9.e+-]+)", gains.note).group(1))
        pin_rank = pinocchio_rank(model)
        print(
            f"| {name} | {model.num_joints} | {model.base.num_base} "
            f"({pin_rank if pin_rank is not None else 'n/a'}) | "
            f"{regressor_mismatch(model):.2g} | {cond:.4g} | {omega:.4g} | "
            f"{gains.adaptation_gain:.4g} | 1 {rho - 1:+.1e} | {ratio:.3g} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
