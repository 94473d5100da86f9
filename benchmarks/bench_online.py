"""Per-call latency of the Drake-free estimator and controller (issue 14).

Baxter, 43 base parameters. Each round times every call individually
(time.perf_counter around the call, as a robot callback would see it) over
samples along the excitation trajectory with small tracking errors:

- estimator update: S_r(q, qdot, qddot) (base columns) and one step of the FT
  dynamic estimator (eqs. 13, 17-23: accumulation and Cholesky solve of the
  43 x 43 information matrix), drakeft.online.FiniteTimeEstimator
  (examples/online_from_log.py, ``ProtocolEstimator``);
- controller call: ``drakeft.online.AdaptiveFiniteTimeController.torque`` with
  ``discretization="sample_rate_aware"`` (controller_call_*) and "explicit"
  (controller_explicit_call_*).

Percentiles are computed per round; the JSON holds their medians over rounds.
Yardstick in the same run: the bare compiled regressor (one Newton-Euler pass,
``InertialRegressor.slotine_li_unchecked``), timed the same way. The machine's
load average is printed before and after: on a shared machine the high
percentiles measure preemption as much as the code.

Run: python benchmarks/bench_online.py [--rounds 5] [--calls 5000] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))

from online_from_log import make_controller, make_estimator  # noqa: E402

from drakeft.excitation import FourierExcitation  # noqa: E402
from drakeft.experiments.dynamic import (  # noqa: E402
    excitation_path,
    load_dynamic_config,
    robot_of,
)

PERCENTILES = (50, 99, 99.9)


def samples(config, k: int, seed: int = 0):
    """k states along the excitation, with 1e-3 rad (rad/s) tracking errors, and
    torques tau = S(q, qdot, qddot) Phi (exact data)."""
    model = robot_of(config)
    excitation = FourierExcitation.load(excitation_path(config))
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0.0, excitation.period, k))
    Qd, Vd, Ad = excitation.evaluate_batch(t)
    Q = Qd + 1e-3 * rng.standard_normal(Qd.shape)
    V = Vd + 1e-3 * rng.standard_normal(Vd.shape)
    tau = model.regressor.regressor_batch(Q, V, Ad) @ model.phi
    return [np.ascontiguousarray(a) for a in (Q, V, Ad, tau, Qd, Vd)]


def time_calls(fn, k: int) -> np.ndarray:
    out = np.empty(k)
    clock = time.perf_counter
    for i in range(k):
        t0 = clock()
        fn(i)
        out[i] = clock() - t0
    return out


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
    h = 1e-3
    Q, V, A, tau, Qd, Vd = samples(config, args.calls)
    load_before = os.getloadavg()
    print(f"load average before: {load_before[0]:.2f} ({os.cpu_count()} cores)")

    estimator, estimator_name = make_estimator(regressor, base, config, h)
    controllers = {
        disc: make_controller(regressor, base, config, h, disc)
        for disc in ("sample_rate_aware", "explicit")
    }
    qb = np.ascontiguousarray(model.phi_r)
    S_full = np.empty((regressor.num_joints, 10 * regressor.num_joints))

    def estimator_call(i):
        estimator.update(Q[i], V[i], A[i], tau[i])

    def controller_call(ctrl, offset):
        def call(i):
            ctrl.torque(offset + i * h, Q[i], V[i], Qd[i], Vd[i], A[i], qb)

        return call

    def regressor_call(i):
        regressor.slotine_li_unchecked(Q[i], V[i], V[i], A[i], S_full)

    names = ("estimator_update", "controller_call", "controller_explicit_call",
             "regressor_call")  # fmt: skip
    per_round = {name: [] for name in names}
    for r in range(args.rounds):
        offset = r * args.calls * h
        fns = (
            estimator_call,
            controller_call(controllers["sample_rate_aware"], offset),
            controller_call(controllers["explicit"], offset),
            regressor_call,
        )
        for name, fn in zip(names, fns, strict=True):
            us = 1e6 * time_calls(fn, args.calls)
            per_round[name].append([np.percentile(us, p) for p in PERCENTILES])
    load_after = os.getloadavg()

    results = {
        "estimator": estimator_name,
        "num_parameters": int(base.num_base),
        "rounds": args.rounds,
        "calls_per_round": args.calls,
        "load_average_before": load_before[0],
        "load_average_after": load_after[0],
    }
    print(
        f"Baxter, {base.num_base} base parameters, {args.rounds} rounds of "
        f"{args.calls} calls; estimator: {estimator_name}"
    )
    print("  per call (us), medians over rounds of per-round percentiles:")
    for name in names:
        med = np.median(np.asarray(per_round[name]), axis=0)
        for p, v in zip(PERCENTILES, med, strict=True):
            results[f"{name}_p{p:g}_us".replace(".", "_")] = float(v)
        cells = (f"p{p:g} {v:7.2f}" for p, v in zip(PERCENTILES, med, strict=True))
        print(f"    {name:26s} " + "  ".join(cells))
    print(f"load average after: {load_after[0]:.2f}")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
