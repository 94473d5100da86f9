"""Per-sample cost of the payload estimator (issue 23): PayloadEstimator.update.

Panda (7 joints) holding the 2-kg box, samples along the shipped excitation at
1 kHz: q, qdot from the trajectory, the torque from Drake's inverse dynamics of
the plant with the box (MultibodyPlant.CalcInverseDynamics plus gravity) and
0.05 N m of white noise. Each call (momentum filter, FT step on the 10
payload columns, and the projection on the pseudo-inertia cone) is timed
individually, after 300 warm-up samples (the filter's start, then the
estimate converges). Rows: the shipped information-metric projection
(``consistent=True``: 8 Gauss-Newton iterations warm-started from the
previous sample's factor), the Frobenius projection (for comparison) and none
(``consistent=False``), and "shipped": the information projection with the
experiment's inertia prior (0.1 m) and change detection (kappa 4); with the
fraction of samples the projection moved.
The load average is printed before and after.

Run: python benchmarks/payload_step.py [--samples 3000]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from pydrake.multibody.tree import MultibodyForces

import drakeft.payload.estimator as est_module
from drakeft.dynamics import InertialRegressor
from drakeft.excitation import FourierExcitation
from drakeft.payload.estimator import PayloadEstimator, project_to_cone
from drakeft.payload.simulate import DEFAULT_PAYLOAD, _spatial, build_payload_plant


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=3000)
    parser.add_argument("--robot", default="panda")
    args = parser.parse_args(argv)
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    model, plant, body, _ = build_payload_plant(args.robot)
    regressor = InertialRegressor(plant)
    ctx = plant.CreateDefaultContext()
    phi_arm = regressor.parameters(ctx)
    body.SetSpatialInertiaInBodyFrame(ctx, _spatial(DEFAULT_PAYLOAD))
    excitation = FourierExcitation.load(model.excitation_file)
    h = 1e-3
    k = args.samples + 300
    Q, V, A = excitation.evaluate_batch(np.arange(k) * h)
    rng = np.random.default_rng(0)
    forces = MultibodyForces(plant)
    tau = np.empty_like(Q)
    for i in range(k):
        plant.SetPositions(ctx, Q[i])
        plant.SetVelocities(ctx, V[i])
        plant.CalcForceElementsContribution(ctx, forces)
        tau[i] = plant.CalcInverseDynamics(ctx, A[i], forces)
    tau += 0.05 * rng.standard_normal(tau.shape)
    weighted = est_module.weighted_projection
    for name in ("information", "shipped", "frobenius", "none"):
        est_module.weighted_projection = (
            weighted
            if name != "frobenius"
            else (lambda p, W, n, s: (*project_to_cone(p), None))
        )
        est = PayloadEstimator(
            regressor, phi_arm, time_step=h, time_constant=0.1, forgetting=12.0,
            consistent=name != "none",
            prior_radius=0.1 if name == "shipped" else 0.0,
            change_threshold=4.0 if name == "shipped" else 0.0,
        )  # fmt: skip
        times = np.empty(args.samples)
        for i in range(k):
            t0 = time.perf_counter()
            est.update(Q[i], V[i], tau[i - 1] if i else tau[0])
            if i >= 300:
                times[i - 300] = time.perf_counter() - t0
        us = 1e6 * times
        print(
            f"  {name:12s} p50 {np.percentile(us, 50):7.1f} us  p99 "
            f"{np.percentile(us, 99):7.1f} us  projected on "
            f"{100 * est.projected / k:.0f} % of samples"
        )
    est_module.weighted_projection = weighted
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
