"""`search_excitation`: random search, then stochastic hill climbing, for
Fourier coefficients that minimize a cost (e.g. the condition number of the
stacked base regressor), kept inside position and velocity limits by a
per-joint scale (q(t) - q_start is linear in the coefficients).

Layer: numerics.
"""

import math
from collections.abc import Callable

import numpy as np

from drakeft.excitation.fourier import (
    FourierExcitation,
    check_initial_position,
    constrain_coefficients,
)

__all__ = ["search_excitation"]


def _scale_into_limits(a, b, offset, period, lower, upper, velocity_limit, num):
    """Per-joint signed scale that uses the limits best; returns scaled a, b, offset."""
    traj = FourierExcitation(a, b, offset, period)
    q, qd, _ = traj.evaluate_batch(np.linspace(0.0, period, num, endpoint=False))
    scales = np.empty(a.shape[0])
    for i in range(a.shape[0]):
        qmax, qmin = q[:, i].max(), q[:, i].min()
        vmax = np.abs(qd[:, i]).max()

        def pos_scale(sign, qmax=qmax, qmin=qmin, i=i):
            hi, lo = (qmax, qmin) if sign > 0 else (-qmin, -qmax)
            s_hi = upper[i] / hi if hi > 1e-12 else np.inf
            s_lo = lower[i] / lo if lo < -1e-12 else np.inf
            return min(s_hi, s_lo)

        s = max(pos_scale(+1.0), pos_scale(-1.0))
        sign = 1.0 if pos_scale(+1.0) >= pos_scale(-1.0) else -1.0
        s = min(s, velocity_limit[i] / max(vmax, 1e-12))
        scales[i] = sign * s
    return a * scales[:, None], b * scales[:, None], offset * scales


def search_excitation(
    cost: Callable[[FourierExcitation], float],
    *,
    num_joints: int,
    num_harmonics: int,
    period: float,
    position_lower,
    position_upper,
    velocity_limit,
    num_random: int = 64,
    num_refine: int = 200,
    step: float = 0.3,
    seed: int = 0,
    num_check: int = 2000,
    callback: Callable[[int, float], None] | None = None,
    initial_position=None,
    shrink: Callable[[FourierExcitation], FourierExcitation | None] | None = None,
) -> tuple[FourierExcitation, float]:
    """Random search, then stochastic hill climbing, for coefficients minimizing cost.

    Every candidate satisfies q(0) = q_start (``initial_position``, default 0),
    qdot(0) = qddot(0) = 0 and is scaled per joint so that q stays within
    [position_lower, position_upper] and |qdot| within velocity_limit (pass
    limits already shrunk by the desired margins; position_lower < q_start <
    position_upper is required). ``shrink`` (optional) maps each scaled
    candidate to a feasible one (e.g. scaled down until other constraints hold)
    or None to reject it.

    Args:
        cost: maps a candidate trajectory to a number to minimize (e.g.
            cond(S_r stacked) plus penalties); inf rejects the candidate.
        num_joints, num_harmonics: N and L.
        period: T_f (s).
        position_lower, position_upper: (N,) rad.
        velocity_limit: (N,) rad/s.
        num_random: random candidates before refinement.
        num_refine: hill-climbing iterations.
        step: relative perturbation size of the refinement.
        seed: random seed.
        num_check: samples per period used to check the limits.
        callback: called with (evaluations, best cost so far).
        initial_position: q_start (N,) rad; None = zeros.
        shrink: see above.

    Returns:
        (best trajectory, its cost).
    """
    q0 = (
        np.zeros(num_joints)
        if initial_position is None
        else check_initial_position(initial_position, num_joints)
    )
    # Limits relative to q_start: the scaling works on q - q_start.
    lower = np.asarray(position_lower, dtype=float) - q0
    upper = np.asarray(position_upper, dtype=float) - q0
    vel = np.asarray(velocity_limit, dtype=float)
    if np.any(lower >= 0) or np.any(upper <= 0) or np.any(vel <= 0):
        raise ValueError(
            "need position_lower < q_start < position_upper and velocity_limit > 0, "
            f"got {lower + q0}, {q0}, {upper + q0}, {vel}"
        )
    rng = np.random.default_rng(seed)
    w_f = 2.0 * math.pi / period
    harmonics = np.arange(1, num_harmonics + 1)

    def make(free_a, free_b):
        a, b, offset = constrain_coefficients(free_a, free_b, w_f)
        a, b, offset = _scale_into_limits(
            a, b, offset, period, lower, upper, vel, num_check
        )
        traj = FourierExcitation(a, b, offset + q0, period)
        return traj if shrink is None else shrink(traj)

    def sample():
        # Spectrum decaying with the harmonic number keeps accelerations moderate.
        scale = 1.0 / harmonics
        return (
            rng.normal(size=(num_joints, num_harmonics)) * scale,
            rng.normal(size=(num_joints, num_harmonics)) * scale,
        )

    best = None
    best_cost = np.inf
    best_free = None
    evaluations = 0
    for _ in range(num_random):
        free = sample()
        traj = make(*free)
        c = np.inf if traj is None else cost(traj)
        evaluations += 1
        if c < best_cost:
            best, best_cost, best_free = traj, c, free
        if callback:
            callback(evaluations, best_cost)
    if best_free is None:
        raise RuntimeError("search_excitation: no feasible candidate found")
    for _ in range(num_refine):
        fa, fb = best_free
        mag = np.abs(np.concatenate([fa, fb])).mean()
        free = (
            fa + step * mag * rng.normal(size=fa.shape),
            fb + step * mag * rng.normal(size=fb.shape),
        )
        traj = make(*free)
        c = np.inf if traj is None else cost(traj)
        evaluations += 1
        if c < best_cost:
            best, best_cost, best_free = traj, c, free
        if callback:
            callback(evaluations, best_cost)
    return best, float(best_cost)
