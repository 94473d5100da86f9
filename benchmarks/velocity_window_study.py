"""Which velocity estimate, window and momentum-filter constant l serve
identification from 17-bit encoders (README "Real signals", issue 11).

One closed-loop run of diagrams/real_signals_baxter.yaml with ideal sensors is
logged at the control rate (q, qdot, the applied torque); the study then replays
it: encoder quantization, the seed-0 torque noise of GaussianNoiseSource, a
velocity estimate, drakeft's MomentumFilter (the FilteredRegressor's numerics)
and FiniteTimeEstimator (the estimator's), every 8th sample as in the diagram.
It prints the online and the all-sample batch least-squares relative error of
the 57 base parameters at the end. A replay of one run, one seed: it ranks the
options; the 10-seed closed-loop figures come from ``drakeft run --seeds 10``.

    OPENBLAS_NUM_THREADS=1 python benchmarks/velocity_window_study.py
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np

from drakeft.configs import load_config
from drakeft.dynamics import MomentumFilter
from drakeft.experiments.dynamic import run_dynamic_experiment
from drakeft.experiments.dynamic.build import joint_terms, robot_of
from drakeft.experiments.dynamic.run import batch_least_squares
from drakeft.online.estimators import FiniteTimeEstimator
from drakeft.resources import data_path
from drakeft.systems.sensors import SensorsConfig, derivative_stencil, seeded_normal

EVERY = 8  # control periods per estimator update (0.004 s / 0.0005 s)


def logged_run(config):
    """q(t_k), qdot(t_k) and the torque held over [t_k, t_k+1) of one run."""
    ideal = dataclasses.replace(
        config, sensors=SensorsConfig(), log_period=config.time_step
    )
    r = run_dynamic_experiment(ideal)
    effort = np.asarray(robot_of(config).model.effort_limit, float)
    # The actuation log at t_k holds the torque applied over [t_k-1, t_k).
    tau = np.clip(r.tau, -effort, effort)
    tau = np.vstack([tau[1:], tau[-1:]])
    k = min(len(r.q), len(tau))
    return r.q[:k], r.v[:k], tau[:k]


def stencil_velocity(q, weights, h):
    m = (len(weights) - 1) // 2
    v = np.zeros_like(q)
    for i, w in enumerate(weights):
        v[m:-m] += w * q[i : len(q) - 2 * m + i]
    v[:m], v[-m:] = v[m], v[-m - 1]
    return v / h


def lagged_difference(q, h, time_constant):
    """The VelocityEstimator's output as the regressor reads it (one period
    late): v_k = a v_k-1 + (1 - a)(q_k - q_k-1)/h."""
    a = math.exp(-h / time_constant)
    v = np.zeros_like(q)
    for k in range(1, len(q)):
        v[k] = a * v[k - 1] + (1 - a) * (q[k] - q[k - 1]) / h
    return np.vstack([v[:1], v[:-1]])


def replay(terms, q, v, tau, h, l, forgetting, eta):
    """(online, batch) relative errors: tau[k] is held over [t_k, t_k+1)."""
    f = MomentumFilter(terms.model, terms.base, time_constant=l, time_step=h)
    state = f.initial_state()
    n = q.shape[1]
    est = FiniteTimeEstimator(
        f.num_parameters, n, forgetting=forgetting, initial_information=eta
    )
    es = est.initial_state()
    S_all, y_all = [], []
    for k in range(len(q)):
        if k % EVERY == 0:  # the estimator reads the filter before its update
            S = np.ascontiguousarray(f.regressor(state))
            y = np.ascontiguousarray(f.torque(state))
            S_all.append(S.ravel().copy())
            y_all.append(y.copy())
            est.step(es, EVERY * h, S, y)
        previous = tau[k - 1] if k else np.zeros(n)
        f.step(state, q[k].copy(), v[k].copy(), previous.copy())
    truth = terms.phi_r
    norm = np.linalg.norm(truth)
    batch = batch_least_squares(np.array(S_all), np.array(y_all))
    return (
        np.linalg.norm(est.estimate(es) - truth) / norm,
        np.linalg.norm(batch - truth) / norm,
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--config", default=str(data_path("diagrams/real_signals_baxter.yaml"))
    )
    parser.add_argument("--duration", type=float, default=None)
    args = parser.parse_args(argv)
    overrides = {} if args.duration is None else {"duration": args.duration}
    _, config = load_config(args.config, **overrides)
    robot = robot_of(config)
    terms = joint_terms(config, robot)
    e = config.estimator
    h = config.time_step
    q, v, tau = logged_run(config)
    delta = float(np.asarray(config.sensors.encoder_resolution))
    qm = delta * np.floor(q / delta + 0.5)
    n = q.shape[1]
    noise = np.array(
        [
            float(np.asarray(config.sensors.torque_noise_sigma))
            * seeded_normal(0, k, n)
            for k in range(len(q))
        ]
    )
    taum = tau + noise
    cases = [("difference + 5-ms low-pass", lagged_difference(qm, h, 0.005))]
    for scheme, window, degree in (
        ("savitzky_golay", 0.005, 1),
        ("savitzky_golay", 0.010, 1),
        ("savitzky_golay", 0.010, 3),
        ("central", 0.005, 1),
    ):
        m = round(window / (2 * h))
        w = derivative_stencil(scheme, m, degree)
        label = f"{scheme} degree {degree}, {window * 1e3:g}-ms window"
        cases.append((label, stencil_velocity(qm, w, h)))
    cases.append(("true velocity", v))
    print(
        f"online / batch relative error (forgetting {e.forgetting}, "
        f"eta {e.initial_information}), by l:"
    )
    for label, vm in cases:
        row = []
        for l in (0.1, 0.3, 1.0):
            on, batch = replay(
                terms, qm, vm, taum, h, l, e.forgetting, e.initial_information
            )
            row.append(f"l={l:g}: {100 * on:.2f} / {100 * batch:.2f} %")
        print(f"  {label:40s} " + "   ".join(row), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
