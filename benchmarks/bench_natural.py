"""Per-call latency of the natural adaptive law's step, next to the FT step (issue 23).

Baxter (7 links, 70 standard parameters for the natural law, 43 base
parameters for the FT estimator), in the same run and on the same samples as
benchmarks/bench_online.py, each call timed individually (time.perf_counter):

- natural_step_{exponential,mirror}: ``NaturalAdaptiveLaw.update`` alone (y_i
  = S_r,i^T s, the 4 x 4 duals and the step of all 7 pseudo-inertias) on a
  precomputed S_r;
- natural_call_{exponential,mirror}: S_r(q, qdot, qdot_r, qddot_r) (one
  Newton-Euler pass) plus that update, what a controller's estimate costs;
- ft_estimator_update: bench_online's estimator update, S_r plus one step of
  the FT dynamic estimator (43 x 43 information matrix and its Cholesky
  solve);
- regressor_call: the bare Newton-Euler pass (yardstick).

The issue's budget is 100 us at p99 for 7 links on the 2-core machine.
Percentiles are per round; the JSON holds their medians over rounds. The load
average is printed before and after (on a shared machine the high percentiles
measure preemption as much as the code).

Run: python benchmarks/bench_natural.py [--rounds 5] [--calls 5000] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_online import PERCENTILES, make_estimator, samples, time_calls  # noqa: E402

from drakeft.experiments.dynamic import load_dynamic_config, robot_of  # noqa: E402
from drakeft.online.natural import NaturalAdaptiveLaw, pseudo_inertia  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--calls", type=int, default=5000, help="calls per round")
    parser.add_argument("--json", help="write the results here")
    args = parser.parse_args(argv)
    if args.rounds < 1 or args.calls < 10:
        raise SystemExit("--rounds must be >= 1 and --calls >= 10")
    config = load_dynamic_config()
    model = robot_of(config)
    regressor, base = model.regressor, model.base
    n = regressor.num_joints
    h = 1e-3
    Q, V, A, tau, Qd, Vd = samples(config, args.calls)
    lam = 5.0
    # qdot_r = qdot_d - lambda e_q, s = qdot - qdot_r (small errors as in bench_online)
    Vr = np.ascontiguousarray(Vd - lam * (Q - Qd))
    Sl = np.ascontiguousarray(V - Vr)
    load_before = os.getloadavg()
    print(f"load average before: {load_before[0]:.2f} ({os.cpu_count()} cores)")

    estimator, estimator_name = make_estimator(regressor, base, config, h)
    laws = {
        step: NaturalAdaptiveLaw(n, 1.0, step=step)
        for step in ("exponential", "mirror")
    }
    P0 = np.ascontiguousarray(pseudo_inertia(model.phi.reshape(n, 10)))
    S_full = np.empty((n, 10 * n))
    S_pre = [
        regressor.slotine_li_unchecked(Q[i], V[i], Vr[i], A[i]).copy()
        for i in range(args.calls)
    ]

    def natural_step(law, P):
        def call(i):
            law.update(P, S_pre[i], Sl[i], h)

        return call

    def natural_call(law, P):
        def call(i):
            regressor.slotine_li_unchecked(Q[i], V[i], Vr[i], A[i], S_full)
            law.update(P, S_full, Sl[i], h)

        return call

    def estimator_call(i):
        estimator.update(Q[i], V[i], A[i], tau[i])

    def regressor_call(i):
        regressor.slotine_li_unchecked(Q[i], V[i], Vr[i], A[i], S_full)

    names = (
        "natural_step_exponential",
        "natural_step_mirror",
        "natural_call_exponential",
        "natural_call_mirror",
        "ft_estimator_update",
        "regressor_call",
    )
    per_round = {name: [] for name in names}
    for _ in range(args.rounds):
        fns = (
            natural_step(laws["exponential"], P0.copy()),
            natural_step(laws["mirror"], P0.copy()),
            natural_call(laws["exponential"], P0.copy()),
            natural_call(laws["mirror"], P0.copy()),
            estimator_call,
            regressor_call,
        )
        for name, fn in zip(names, fns, strict=True):
            us = 1e6 * time_calls(fn, args.calls)
            per_round[name].append([np.percentile(us, p) for p in PERCENTILES])
    load_after = os.getloadavg()

    results = {
        "links": n,
        "estimator": estimator_name,
        "num_base_parameters": int(base.num_base),
        "rounds": args.rounds,
        "calls_per_round": args.calls,
        "load_average_before": load_before[0],
        "load_average_after": load_after[0],
        "natural_status": {k: law.status.tolist() for k, law in laws.items()},
    }
    print(
        f"Baxter, {n} links, {args.rounds} rounds of {args.calls} calls; "
        f"FT estimator on {base.num_base} base parameters"
    )
    print("  per call (us), medians over rounds of per-round percentiles:")
    for name in names:
        med = np.median(np.asarray(per_round[name]), axis=0)
        for p, v in zip(PERCENTILES, med, strict=True):
            results[f"{name}_p{p:g}_us".replace(".", "_")] = float(v)
        cells = (f"p{p:g} {v:7.2f}" for p, v in zip(PERCENTILES, med, strict=True))
        print(f"    {name:26s} " + "  ".join(cells))
    print(
        "  natural law counters [capped, halved/fallback, held]:",
        results["natural_status"],
    )
    print(f"load average after: {load_after[0]:.2f}")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
