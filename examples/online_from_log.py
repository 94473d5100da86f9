"""Drives the Drake-free estimator and controller from a recorded log at 1 kHz.

This is what a real robot's torque callback does (libfranka, ur_rtde, the Baxter
SDK), replayed from a log: at every sample it

1. updates the FT dynamic estimator (eqs. 13, 17-23) with (q, qdot, qddot, tau)
   and reads its parameter target Q B_c;
2. calls ``drakeft.online.AdaptiveFiniteTimeController.torque(t, q, qdot, q_d,
   qdot_d, qddot_d, Q B_c)`` (eqs. 25, 27, 29), here "in shadow": the torque it
   computes is not applied, the log's own torque drives the estimator;

and prints the per-call latency percentiles and the final parameter errors.

The log is an .npz with arrays t (K,), q, v, tau (K, N) and optionally vdot
(K, N) (central differences of v if absent), sampled at 1 kHz. Without --log
the script records one: the paper's FT closed loop simulated in Drake
(drakeft.experiments.dynamic, 2 kHz), logged at 1 kHz, with qddot from the
plant's forward dynamics at the logged (q, qdot, tau) (what an acceleration
sensor would give).

The estimator is drakeft.online.FiniteTimeEstimator, with the regressor formed
per sample (``ProtocolEstimator`` below).

Run: python examples/online_from_log.py [--log FILE] [--duration 10]
     [--discretization sample_rate_aware] [--save-log FILE]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from drakeft.dynamics import slotine_li_kernel
from drakeft.excitation import FourierExcitation
from drakeft.experiments.dynamic import (
    excitation_path,
    flat_settings,
    load_dynamic_config,
    robot_of,
    run_dynamic_experiment,
)
from drakeft.online import AdaptiveFiniteTimeController, FiniteTimeEstimator


class ProtocolEstimator:
    """drakeft.online.FiniteTimeEstimator fed with S_r(q, qdot, qddot) (base
    columns) formed per sample into preallocated arrays; its ``step`` on a
    state this object owns (``update`` would check shapes and copy the estimate
    at every call)."""

    def __init__(self, regressor, base, *, forgetting=2.0, initial_information=1.0,
                 time_step=1e-3):  # fmt: skip
        n, p = regressor.num_joints, base.num_base
        self._est = FiniteTimeEstimator(
            p, n, forgetting=forgetting, initial_information=initial_information
        )
        self._C, self._W, self._YW = regressor.kernel_arguments()
        self._S_full = np.empty((n, 10 * n))
        self._S = np.empty((n, p))
        self._cols = np.ascontiguousarray(base.column_indices, dtype=np.intp)
        self._h = time_step
        self._state = self._est.initial_state()
        self._qb = self._est.estimate(self._state)  # a view
        z = np.zeros(n)  # compile the kernels for these types now
        self.update(z, z, z, z)
        self._state[:] = self._est.initial_state()

    def update(self, q, qdot, qddot, tau) -> np.ndarray:
        slotine_li_kernel(q, qdot, qdot, qddot, self._C, self._S_full, self._W,
                          self._YW)  # fmt: skip
        np.take(self._S_full, self._cols, axis=1, out=self._S)
        self._est.step(self._state, self._h, self._S, tau)
        return self._qb

    def rejected(self) -> int:
        return self._est.rejected(self._state)


def make_estimator(regressor, base, config, time_step: float):
    """The Drake-free FT estimator with the FT gains of the dynamic experiment
    ``config`` (flat_settings), sampled every ``time_step`` (s). Returns
    (estimator, name)."""
    settings = flat_settings(config)
    estimator = ProtocolEstimator(
        regressor,
        base,
        forgetting=settings.forgetting,
        initial_information=settings.initial_information,
        time_step=time_step,
    )
    return estimator, "FiniteTimeEstimator"


def make_controller(regressor, base, config, time_step: float, discretization: str):
    """drakeft.online.AdaptiveFiniteTimeController with the FT gains of the
    dynamic experiment ``config`` (flat_settings), called every ``time_step`` (s)."""
    settings = flat_settings(config)
    return AdaptiveFiniteTimeController(
        regressor,
        base,
        K1=settings.K1,
        K2=settings.K2,
        adaptation_gain=settings.adaptation_gain,
        lambda_=settings.lambda_,
        time_step=time_step,
        robust=settings.robust_term,
        boundary_layer=settings.boundary_layer,
        discretization=discretization,
    )


def record_log(duration: float) -> dict:
    """A 1 kHz log of the paper's FT closed loop (Drake, 2 kHz control)."""
    config = load_dynamic_config(duration=duration, log_period=1e-3)
    result = run_dynamic_experiment(config)
    model = robot_of(config)
    plant = model.plant
    context = plant.CreateDefaultContext()
    step = round(1e-3 / config.time_step)
    tau = result.tau[::step][: len(result.t)]
    vdot = np.empty_like(result.v)
    for k in range(len(result.t)):
        plant.SetPositionsAndVelocities(
            context, np.concatenate([result.q[k], result.v[k]])
        )
        M = plant.CalcMassMatrix(context)
        rhs = (
            tau[k]
            + plant.CalcGravityGeneralizedForces(context)
            - plant.CalcBiasTerm(context)
        )
        vdot[k] = np.linalg.solve(M, rhs)
    return dict(t=result.t, q=result.q, v=result.v, vdot=vdot, tau=tau)


def load_log(path) -> dict:
    data = np.load(path)
    missing = [k for k in ("t", "q", "v", "tau") if k not in data]
    if missing:
        raise ValueError(f"log {path} lacks arrays {missing}")
    log = {k: np.ascontiguousarray(data[k], dtype=float) for k in data.files}
    if "vdot" not in log:
        log["vdot"] = np.gradient(log["v"], log["t"], axis=0)
    return log


def replay(log: dict, discretization: str = "sample_rate_aware") -> dict:
    """Runs estimator + controller over the log; returns per-call times (s) and
    the final estimates."""
    config = load_dynamic_config()
    model = robot_of(config)
    regressor, base = model.regressor, model.base
    t = log["t"]
    h = float(np.median(np.diff(t)))
    estimator, name = make_estimator(regressor, base, config, h)
    controller = make_controller(regressor, base, config, h, discretization)
    excitation = FourierExcitation.load(excitation_path(config))
    Qd, Vd, Ad = excitation.evaluate_batch(t)
    k_max = len(t)
    t_est = np.empty(k_max)
    t_ctrl = np.empty(k_max)
    q, v, vdot, tau = log["q"], log["v"], log["vdot"], log["tau"]
    clock = time.perf_counter
    for k in range(k_max):
        t0 = clock()
        qb = estimator.update(q[k], v[k], vdot[k], tau[k])
        t1 = clock()
        controller.torque(t[k], q[k], v[k], Qd[k], Vd[k], Ad[k], qb)
        t2 = clock()
        t_est[k] = t1 - t0
        t_ctrl[k] = t2 - t1
    phi_r = model.phi_r
    norm = np.linalg.norm(phi_r)
    return dict(
        estimator=name,
        h=h,
        estimator_s=t_est,
        controller_s=t_ctrl,
        qb_rel_error=float(np.linalg.norm(qb - phi_r) / norm),
        phi_rel_error=float(np.linalg.norm(controller.estimate() - phi_r) / norm),
        floor_fallbacks=controller.floor_fallbacks,
    )


PERCENTILES = (50, 90, 99, 99.9)


def percentiles_us(x) -> dict:
    x = 1e6 * np.asarray(x)
    out = {f"p{p:g}": float(np.percentile(x, p)) for p in PERCENTILES}
    out["max"] = float(x.max())
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--log", help="npz log (t, q, v, tau[, vdot]); else record")
    parser.add_argument("--duration", type=float, default=10.0,
                        help="seconds to record when no --log is given")  # fmt: skip
    parser.add_argument("--discretization", default="sample_rate_aware",
                        choices=("explicit", "sample_rate_aware"))  # fmt: skip
    parser.add_argument("--save-log", help="write the recorded log here (npz)")
    args = parser.parse_args(argv)
    if args.log:
        log = load_log(args.log)
    else:
        t0 = time.perf_counter()
        log = record_log(args.duration)
        print(
            f"recorded {len(log['t'])} samples ({log['t'][-1]:.3f} s) of the FT "
            f"closed loop in {time.perf_counter() - t0:.1f} s"
        )
        if args.save_log:
            np.savez(args.save_log, **log)
    r = replay(log, args.discretization)
    print(
        f"replayed {len(log['t'])} samples at {1 / r['h']:.0f} Hz; estimator: "
        f"{r['estimator']}; controller: {args.discretization}"
    )
    print("per-call latency (us):  " + "  ".join(f"{k:>6s}" for k in
          (*(f"p{p:g}" for p in PERCENTILES), "max")))  # fmt: skip
    for label, key in (("estimator update", "estimator_s"),
                       ("controller torque", "controller_s")):  # fmt: skip
        pct = percentiles_us(r[key])
        print(f"  {label:20s}  " + "  ".join(f"{v:6.1f}" for v in pct.values()))
    print(
        f"final relative parameter error: Q B_c {r['qb_rel_error']:.3g}, "
        f"controller Phi_hat {r['phi_rel_error']:.3g}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
