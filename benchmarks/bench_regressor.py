"""Benchmark of drakeft.dynamics on the Baxter left arm (issue 3).

Prints, in one run, the median time per call of the regressors, the per-sample
time of the batch forms at K = 1000, and MultibodyPlant.CalcInverseDynamics timed
the same way (a new state every call) as the yardstick, with the ratios. Also the
numba start-up cost: compiling from scratch (in a subprocess with an empty cache)
and loading from the on-disk cache.

Run: python benchmarks/bench_regressor.py [--rounds 15] [--calls 500]
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time

import numba
import numpy as np
from pydrake.multibody.tree import MultibodyForces

_STARTUP = """
import time
t0 = time.perf_counter()
import numpy as np
from drakeft.dynamics import BaseParameters, InertialRegressor
from drakeft.models import make_baxter_plant
dut = InertialRegressor(make_baxter_plant())
t1 = time.perf_counter()
z = np.zeros(7)
dut.regressor(z, z, z)
t2 = time.perf_counter()
dut.regressor_batch(np.zeros((2, 7)), np.zeros((2, 7)), np.zeros((2, 7)))
t3 = time.perf_counter()
print(t2 - t1, t3 - t2)
"""


_NO_JIT = """
import time
import numpy as np
from drakeft.dynamics import InertialRegressor
from drakeft.models import make_baxter_plant
dut = InertialRegressor(make_baxter_plant())
Q, V, A = dut.sample_states(20, seed=1)
times = []
for _ in range(3):
    t0 = time.perf_counter()
    for k in range(20):
        dut.slotine_li(Q[k], V[k], V[k], A[k])
    times.append((time.perf_counter() - t0) / 20)
print(np.median(times))
"""


def _startup(cache_dir: str) -> tuple[float, float]:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    out = subprocess.run(
        [sys.executable, "-c", _STARTUP], env=env, check=True, capture_output=True,
        text=True,
    )  # fmt: skip
    single, batch = (float(x) for x in out.stdout.split())
    return single, batch


def _median_per_call(fn, args_list, rounds: int) -> tuple[float, float]:
    """(median, best) over rounds of (time of one pass over args_list) / len, s."""
    times = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for args in args_list:
            fn(*args)
        times.append((time.perf_counter() - t0) / len(args_list))
    return float(np.median(times)), float(np.min(times))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=15, help="timing rounds")
    parser.add_argument("--calls", type=int, default=500, help="states per round")
    parser.add_argument("--batch", type=int, default=1000, help="K of the batch forms")
    args = parser.parse_args(argv)

    # numba start-up, measured in fresh interpreters: empty cache, then warm cache.
    with tempfile.TemporaryDirectory() as cache:
        cold_single, cold_batch = _startup(cache)
        warm_single, warm_batch = _startup(cache)

    from drakeft.dynamics import BaseParameters, InertialRegressor
    from drakeft.models import make_baxter_plant

    plant = make_baxter_plant()
    context = plant.CreateDefaultContext()
    dut = InertialRegressor(plant)
    base = BaseParameters.from_regressor(dut, num_samples=100, seed=0)
    n = dut.num_joints
    Q, V, A = dut.sample_states(max(args.calls, args.batch), seed=1)
    rng = np.random.default_rng(2)
    Vr = rng.standard_normal(Q.shape)
    Ar = rng.standard_normal(Q.shape)
    m = args.calls
    states = [(Q[k], V[k], Vr[k], Ar[k]) for k in range(m)]
    forces = MultibodyForces(plant)

    X = [np.concatenate([q, v]) for q, v, _, _ in states]
    id_states = [(x, a) for x, (_, _, _, a) in zip(X, states, strict=True)]

    def inverse_dynamics(x, a):
        plant.SetPositionsAndVelocities(context, x)
        return plant.CalcInverseDynamics(context, a, forces)

    def inverse_dynamics_only(x, a):
        return plant.CalcInverseDynamics(context, a, forces)

    out = np.empty((n, 10 * n))
    R = args.rounds
    K = args.batch
    QK, VK, AK, VrK, ArK = Q[:K], V[:K], A[:K], Vr[:K], Ar[:K]
    SK = dut.slotine_li_batch(QK, VK, VrK, ArK)

    def regressor(q, v, vr, a):
        return dut.regressor(q, v, a)

    def unchecked(q, v, vr, a):
        return dut.slotine_li_unchecked(q, v, vr, a, out=out)

    def reduced(q, v, vr, a):
        return base.reduce(dut.slotine_li(q, v, vr, a))

    # (label, (median, best) of one pass, calls per pass item)
    rows = [
        ("CalcInverseDynamics, new state each call (yardstick)",
         _median_per_call(inverse_dynamics, id_states, R), 1),
        ("CalcInverseDynamics alone (same state, cached kinematics)",
         _median_per_call(inverse_dynamics_only, id_states, R), 1),
        ("regressor(q, v, vdot)", _median_per_call(regressor, states, R), 1),
        ("slotine_li(q, v, v_r, vdot_r)",
         _median_per_call(dut.slotine_li, states, R), 1),
        ("slotine_li_unchecked(..., out=)", _median_per_call(unchecked, states, R), 1),
        (f"base.reduce(slotine_li(...)) (7 x {base.num_base})",
         _median_per_call(reduced, states, R), 1),
        (f"regressor_batch, K = {K}, per sample",
         _median_per_call(dut.regressor_batch, [(QK, VK, AK)], R), K),
        (f"slotine_li_batch, K = {K}, per sample",
         _median_per_call(dut.slotine_li_batch, [(QK, VK, VrK, ArK)], R), K),
        (f"base.reduce on (K, 7, 70), K = {K}, per sample",
         _median_per_call(base.reduce, [(SK,)], R), K),
    ]  # fmt: skip
    t_id = rows[0][1][0]
    # The same code run by the Python interpreter (NUMBA_DISABLE_JIT=1).
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    t_py = float(
        subprocess.run(
            [sys.executable, "-c", _NO_JIT], env=env, check=True, capture_output=True,
            text=True,
        ).stdout
    )  # fmt: skip
    rows.append(("slotine_li without numba (NUMBA_DISABLE_JIT=1)", (t_py, t_py), 1))

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f
                       if line.startswith("model name"))  # fmt: skip
    except (OSError, StopIteration):
        pass
    print(f"# drakeft regressor benchmark: Baxter left arm, N = {n}, 70 parameters")
    print(
        f"# CPU: {cpu}; Python {platform.python_version()}, numpy {np.__version__},"
        f" numba {numba.__version__}; median of {args.rounds} rounds of {m} states"
    )
    print()  # fmt: skip
    print("| operation | median | best round | median / CalcInverseDynamics |")
    print("|---|---:|---:|---:|")
    for label, (t, best), per in rows:
        t, best = t / per, best / per
        print(f"| {label} | {t * 1e6:.2f} us | {best * 1e6:.2f} us | {t / t_id:.2f} |")
    print()
    print("numba start-up in a fresh interpreter (first call, s):")
    print("| kernel | compile (empty cache) | load from cache |")
    print("|---|---:|---:|")
    print(f"| single-sample | {cold_single:.2f} | {warm_single:.3f} |")
    print(f"| batch | {cold_batch:.2f} | {warm_batch:.3f} |")


if __name__ == "__main__":
    main()
