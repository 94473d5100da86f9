"""``drakeft design-excitation``: a Fourier excitation for any robot, written as
YAML.
"""

from __future__ import annotations

import sys

import numpy as np


def design_excitation(args) -> int:
    """Designs a Fourier excitation for any robot (drakeft.excitation) and writes
    it, with its condition number and closed-loop spectral radius, as YAML.

    --out follows drakeft.io's file rules (an existing file only with --force,
    no folder, /proc, /sys or path under a file), checked before the search and
    written atomically."""
    from drakeft.excitation import check_time_step, design_excitation, minimum_samples
    from drakeft.io import OutputError, atomic_output_file, check_output_file
    from drakeft.robots import RobotError, load_robot

    def fail(message: str) -> int:
        print(f"drakeft: design-excitation: {message}", file=sys.stderr)
        return 2

    try:
        model = load_robot(args.robot)
        check_output_file(args.out, args.force, "--out")
    except (OutputError, RobotError) as e:
        return fail(str(e).splitlines()[0])
    if args.samples < minimum_samples(model):
        return fail(
            f"--samples {args.samples}: expected >= {minimum_samples(model)} for "
            f"{model.name} ({model.base.num_base} base parameters, "
            f"{model.num_joints} joints)"
        )
    try:
        check_time_step(model, args.time_step)
    except ValueError as e:
        return fail(f"--time-step {args.time_step:g}: {e}")
    try:
        design = design_excitation(
            model,
            time_step=args.time_step,
            period=args.period,
            num_harmonics=args.harmonics,
            num_random=args.random,
            num_refine=args.refine,
            num_samples=args.samples,
            seed=args.seed,
        )
        with atomic_output_file(args.out, args.force, "--out") as tmp:
            design.save(tmp)
    except (OutputError, RobotError, ValueError, RuntimeError) as e:
        return fail(str(e).splitlines()[0])
    d = design
    print(
        f"{model.name}: cond(S_r stacked) = {d.cond_fine:.4g} (2000 samples), "
        f"closed-loop spectral radius {d.closed_loop_spectral_radius:.6g} at h = "
        f"{d.time_step:g} s (default gains, Gamma_d = "
        f"{d.gains.adaptation_gain:.4g}), max h lambda_max(M^-1 K) = "
        f"{d.max_damping_step_ratio:.3g}, min axis distance "
        f"{d.min_axis_distance:.3g}; {d.evaluations} candidates in "
        f"{d.wall_time:.1f} s",
        file=sys.stderr,
    )
    np.set_printoptions(precision=3, suppress=True)
    print(f"  q range  {d.q_min}\n           {d.q_max}", file=sys.stderr)
    print(f"  max |qdot|/limit {d.velocity_fraction}", file=sys.stderr)
    print(f"  max |tau|/limit  {d.effort_fraction}", file=sys.stderr)
    print(f"drakeft design-excitation: wrote {args.out}", file=sys.stderr)
    return 0
