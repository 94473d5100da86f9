"""Designs the excitation trajectory of the dynamic experiment (Section V-B).

Searches the coefficients of a 5-harmonic Fourier series (Swevers et al., the
paper's [15]) with q(0) = qdot(0) = qddot(0) = 0 for the best-conditioned
stacked base regressor S_r over one period, within the Baxter arm's position
limits (minus a margin), 80% of its velocity limits, and with the inverse
dynamics torque within 70% of its effort limits. Writes the coefficients as
YAML (diagrams/dynamic_excitation.yaml by default), which the dynamic
experiment loads. The search is seeded and deterministic.

    python diagrams/design_excitation.py [--out diagrams/dynamic_excitation.yaml]

With ``--robot NAME`` it designs for any robot instead (around its ready pose,
with the stability constraints of drakeft.excitation.design_excitation), as
``drakeft design-excitation --robot NAME --out FILE.yaml`` does; the default
(no --robot) is the paper's Baxter design above, which reproduces the shipped
diagrams/dynamic_excitation.yaml coefficient for coefficient.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from drakeft.dynamics import BaseParameters, InertialRegressor
from drakeft.excitation import FourierExcitation, search_excitation
from drakeft.models import make_baxter_plant

HERE = Path(__file__).resolve().parent

#: Margin kept from each position limit (rad); e1's lower limit is -0.05 rad,
#: only 0.05 rad below the required q(0) = 0, so it keeps 0.02 rad.
POSITION_MARGIN = 0.1
E1_LOWER_MARGIN = 0.02
VELOCITY_FRACTION = 0.8
EFFORT_FRACTION = 0.7


def excitation_metrics(traj: FourierExcitation, regressor, base, phi, num: int):
    """(cond of stacked S_r, max |tau|/effort limit per joint) over one period."""
    t = np.linspace(0.0, traj.period, num, endpoint=False)
    Q, V, A = traj.evaluate_batch(t)
    S = regressor.regressor_batch(Q, V, A)
    tau = S @ phi
    Sr = base.reduce(S).reshape(-1, base.num_base)
    return float(np.linalg.cond(Sr)), tau


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=HERE / "dynamic_excitation.yaml")
    parser.add_argument("--period", type=float, default=5.0, help="T_f (s)")
    parser.add_argument("--harmonics", type=int, default=5)
    parser.add_argument("--random", type=int, default=200)
    parser.add_argument("--refine", type=int, default=600)
    parser.add_argument(
        "--samples",
        type=int,
        default=200,
        help="samples per period for cond(S_r stacked)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--robot", default=None, help="design for this robot (drakeft.robots)"
    )
    parser.add_argument("--time-step", type=float, default=5e-4, help="with --robot")
    args = parser.parse_args(argv)
    if args.robot is not None:
        from drakeft import cli

        out = args.out if "--out" in (argv or sys.argv) else Path(f"{args.robot}.yaml")
        return cli.main(
            ["design-excitation", "--robot", args.robot, "--out", str(out)]
            + ["--time-step", str(args.time_step), "--period", str(args.period)]
            + ["--harmonics", str(args.harmonics), "--random", str(args.random)]
            + ["--refine", str(args.refine), "--samples", str(args.samples)]
            + ["--seed", str(args.seed)]
        )

    plant = make_baxter_plant()
    regressor = InertialRegressor(plant)
    base = BaseParameters.from_regressor(regressor)
    phi = regressor.parameters(plant.CreateDefaultContext())
    lower = regressor.position_lower_limits
    upper = regressor.position_upper_limits
    lo = lower + np.where(
        lower > -2 * POSITION_MARGIN, E1_LOWER_MARGIN, POSITION_MARGIN
    )
    hi = upper - POSITION_MARGIN
    joints = regressor.joints
    vel = VELOCITY_FRACTION * np.array([j.velocity_upper_limits()[0] for j in joints])
    effort = np.array(
        [
            plant.get_joint_actuator(i).effort_limit()
            for i in plant.GetJointActuatorIndices()
        ]
    )

    def cost(traj):
        c, tau = excitation_metrics(traj, regressor, base, phi, args.samples)
        if np.any(np.abs(tau).max(axis=0) > EFFORT_FRACTION * effort):
            return np.inf
        return c

    t0 = time.perf_counter()
    best, best_cost = search_excitation(
        cost,
        num_joints=regressor.num_joints,
        num_harmonics=args.harmonics,
        period=args.period,
        position_lower=lo,
        position_upper=hi,
        velocity_limit=vel,
        num_random=args.random,
        num_refine=args.refine,
        seed=args.seed,
    )
    c_fine, tau = excitation_metrics(best, regressor, base, phi, 2000)
    q, qd, qdd = best.evaluate_batch(np.linspace(0, best.period, 4001))
    print(
        f"search: {time.perf_counter() - t0:.1f} s, cond(S_r stacked, "
        f"{args.samples} samples) = {best_cost:.2f}, 2000 samples: {c_fine:.2f}"
    )
    print("q range", q.min(0).round(3), q.max(0).round(3))
    print(
        "max |qdot|",
        np.abs(qd).max(0).round(3),
        "max |tau|/effort",
        (np.abs(tau).max(0) / effort).round(3),
    )
    note = (
        f"design_excitation.py --period {args.period} --harmonics {args.harmonics} "
        f"--random {args.random} --refine {args.refine} --samples {args.samples} "
        f"--seed {args.seed}; limits: position margin {POSITION_MARGIN} rad "
        f"(e1 lower {E1_LOWER_MARGIN}), {VELOCITY_FRACTION:.0%} of velocity limits, "
        f"|tau_ID| <= {EFFORT_FRACTION:.0%} of effort limits"
    )
    best.save(args.out, cond_stacked_base_regressor=c_fine, note=note)
    print("wrote", args.out)


if __name__ == "__main__":
    sys.exit(main())
