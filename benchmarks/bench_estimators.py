"""Cost per update of the online dynamic estimators (issue 13), P = 43, N = 7.

Steps each estimator of drakeft.online.registry along Baxter's base regressor on
the Fourier excitation of diagrams/dynamic_excitation.yaml (1 kHz, noise-free,
y = S Phi_r), through its public ``step`` (Python call included, as the LeafSystem
wrapper pays it), and prints the median time per update over rounds, next to the
yardstick measured in the same run: one InertialRegressor.regressor call (the
Newton-Euler regressor the estimators consume at the same rate).

Run: python benchmarks/bench_estimators.py [--rounds 7] [--samples 2000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from drakeft.dynamics import BaseParameters, InertialRegressor
from drakeft.excitation import FourierExcitation
from drakeft.models import make_baxter_plant, models_dir
from drakeft.online.registry import ESTIMATORS, make_estimator


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--samples", type=int, default=2000)
    args = parser.parse_args(argv)

    plant = make_baxter_plant()
    regressor = InertialRegressor(plant)
    base = BaseParameters.from_regressor(regressor)
    phi_r = base.project(regressor.parameters(plant.CreateDefaultContext()))
    excitation = FourierExcitation.load(
        models_dir().parent / "diagrams" / "dynamic_excitation.yaml"
    )
    h = 1e-3
    Q, V, A = excitation.evaluate_batch(np.arange(args.samples) * h)
    S = np.ascontiguousarray(base.reduce(regressor.regressor_batch(Q, V, A)))
    Y = np.ascontiguousarray(S @ phi_r)
    p, n = S.shape[2], S.shape[1]

    def median_us(fn) -> float:
        fn()  # warm (numba cache load / compile)
        times = []
        for _ in range(args.rounds):
            t0 = time.perf_counter()
            fn()
            times.append((time.perf_counter() - t0) / args.samples * 1e6)
        return float(np.median(times))

    def run_regressor():
        for k in range(args.samples):
            regressor.regressor(Q[k], V[k], A[k])

    yardstick = median_us(run_regressor)
    print(f"P = {p}, N = {n}, {args.samples} updates x {args.rounds} rounds (median)")
    print(f"{'yardstick: regressor()':28s} {yardstick:8.2f} us   1.00x")
    for kind in ESTIMATORS:
        try:
            dut = make_estimator({"kind": kind}, p, n)
        except (ImportError, ValueError) as e:
            print(f"{kind:28s} unavailable: {e}")
            continue
        state = dut.initial_state()

        def run(dut=dut, state=state):
            for k in range(args.samples):
                dut.step(state, h, S[k], Y[k])

        us = median_us(run)
        print(f"{kind:28s} {us:8.2f} us   {us / yardstick:.2f}x")


if __name__ == "__main__":
    main()
