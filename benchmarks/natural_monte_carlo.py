"""Monte Carlo of the natural and the Euclidean adaptive laws in closed loop (issue 23).

Baxter (continuous MultibodyPlant, the control loop at 1 kHz with a zero-order
hold), the shipped excitation trajectory, Slotine-Li control
tau = S_r Phi_hat - K s with all 70 standard parameters adapted by

- natural: drakeft.online.natural.NaturalAdaptiveLaw (exponential-map step),
- euclidean: Phi_hat+ = Phi_hat - (h / gamma) S_r^T s (the same gain),

from random physically consistent initial guesses (each link's true
pseudo-inertia moved as a rigid body, T P T^T with T a random rotation of
about ``--spread`` rad and a shift of ``--shift`` m per axis, and scaled by a
random factor in [1/(1 + spread), 1 + spread]), at two levels of Gaussian
noise on the measured q and qdot. Per law and level: the fraction of control
steps at which any link's smallest pseudo-inertia eigenvalue is <= 0, the
tracking RMSE and the final relative parameter error (median over runs).

Measured (100 runs of 0.5 s each, two noise levels, session 20):

- ``--runs 100 --duration 0.5 --gamma 20`` (Baxter, noise 0 and 1e-3; load
  average 1.2-3.2, wall 111 s): natural 0.00 % of steps with a non-positive
  pseudo-inertia (0/100 runs) at both levels, Euclidean 98.34 % (100/100);
  tracking RMSE median 0.217 rad (natural) and 0.047 rad (Euclidean), final
  relative parameter error 0.172 and 0.168.
- ``--runs 100 --duration 0.5 --gamma 200 --robot panda --noise 0 1e-2``
  (load average 5.5-6.2, wall 89 s): natural 0.00 % (0/100) at both levels,
  Euclidean 91.7 % (100/100); tracking RMSE median 0.0243 rad (natural) and
  0.0228 rad (Euclidean), final parameter error 0.195 for both.

Baxter's loop tracks poorly for both laws: with the parameters frozen at a
guess 10 % off, the default gains (K1 of the wrist 0.02 N m s/rad) already
give 0.13 rad, and the natural law's rate P B P / gamma is largest on the
heavy links. Panda's loop tracks; there both laws track alike.

Run: python benchmarks/natural_monte_carlo.py [--runs 100] [--duration 1.0]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from pydrake.systems.analysis import Simulator

from drakeft.excitation import FourierExcitation
from drakeft.online.natural import (
    NaturalAdaptiveLaw,
    phi_from_pseudo_inertia,
    pseudo_inertia,
)
from drakeft.robots import load_robot


def run_once(model, law, guess, noise, duration, gamma, K, lam, seed, h=1e-3):
    plant = model.plant
    regressor = model.regressor
    n = regressor.num_joints
    excitation = FourierExcitation.load(model.excitation_file)
    sim = Simulator(plant)
    ctx = sim.get_mutable_context()
    sim.get_mutable_integrator().set_target_accuracy(1e-6)
    q0, v0, _ = excitation.evaluate(0.0)
    plant.SetPositions(ctx, q0)
    plant.SetVelocities(ctx, v0)
    rng = np.random.default_rng(seed)
    natural = NaturalAdaptiveLaw(n, gamma) if law == "natural" else None
    P = np.ascontiguousarray(pseudo_inertia(guess.reshape(n, 10)))
    phi = guess.copy()
    bad = 0
    err2 = 0.0
    steps = int(round(duration / h))
    port = plant.get_actuation_input_port()
    for k in range(steps):
        t = k * h
        if k:
            sim.AdvanceTo(t)
        q = plant.GetPositions(ctx) + noise * rng.standard_normal(n)
        v = plant.GetVelocities(ctx) + noise * rng.standard_normal(n)
        q_d, v_d, a_d = excitation.evaluate(t)
        v_r = v_d - lam * (q - q_d)
        a_r = a_d - lam * (v - v_d)
        s = v - v_r
        S = regressor.slotine_li(q, v, v_r, a_r)
        if natural is not None:
            phi = phi_from_pseudo_inertia(P).reshape(-1)
        port.FixValue(ctx, S @ phi - K * s)
        if natural is not None:
            natural.update(P, S, s, h)
            lam_min = np.linalg.eigvalsh(P)[:, 0].min()
        else:
            phi = phi - (h / gamma) * (S.T @ s)
            lam_min = np.linalg.eigvalsh(pseudo_inertia(phi.reshape(n, 10)))[:, 0].min()
        bad += int(not lam_min > 0)
        err2 += float(np.sum((plant.GetPositions(ctx) - q_d) ** 2))
    if natural is not None:
        phi = phi_from_pseudo_inertia(P).reshape(-1)
    rel = np.linalg.norm(phi - model.phi) / np.linalg.norm(model.phi)
    return bad / steps, np.sqrt(err2 / (steps * n)), rel


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--duration", type=float, default=1.0)
    parser.add_argument("--gamma", type=float, default=0.05)
    parser.add_argument("--noise", type=float, nargs=2, default=[0.0, 1e-3])
    parser.add_argument("--robot", default="baxter")
    parser.add_argument("--spread", type=float, default=0.3)
    parser.add_argument("--shift", type=float, default=0.01, help="m")
    args = parser.parse_args(argv)
    model = load_robot(args.robot)
    n = model.num_joints
    K = np.asarray(model.default_gains(1e-3).K1, float)
    P_true = pseudo_inertia(model.phi.reshape(n, 10))
    rng = np.random.default_rng(0)
    guesses = []
    for _ in range(args.runs):
        T = np.zeros((n, 4, 4))
        T[:, 3, 3] = 1.0
        for i in range(n):
            W = args.spread * rng.standard_normal((3, 3))
            T[i, :3, :3], _ = np.linalg.qr(np.eye(3) + W - W.T)  # a small rotation
            T[i, :3, 3] = args.shift * rng.standard_normal(3)
        scale = np.exp(rng.uniform(-1, 1, n) * np.log(1 + args.spread))[:, None, None]
        guesses.append(
            phi_from_pseudo_inertia(
                scale * T @ P_true @ np.swapaxes(T, -1, -2)
            ).reshape(-1)
        )
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    print(
        f"{args.robot}, {args.runs} runs of {args.duration} s at 1 kHz, gamma "
        f"{args.gamma}, K = default_gains K1, lambda 5"
    )
    t0 = time.perf_counter()
    for noise in args.noise:
        for law in ("natural", "euclidean"):
            rows = np.array([
                run_once(model, law, g, noise, args.duration, args.gamma, K, 5.0, i)
                for i, g in enumerate(guesses)
            ])  # fmt: skip
            print(
                f"  noise {noise:g} rad, rad/s  {law:9s}  steps with a non-positive "
                f"pseudo-inertia: {100 * rows[:, 0].mean():.2f} % (runs with any: "
                f"{int(np.sum(rows[:, 0] > 0))}/{args.runs}); tracking RMSE median "
                f"{np.median(rows[:, 1]):.2e} rad; final parameter error median "
                f"{np.median(rows[:, 2]):.3f}"
            )
    print(f"wall {time.perf_counter() - t0:.0f} s")
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
