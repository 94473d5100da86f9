"""Periodic band-limited excitation trajectories (Swevers et al., the paper's [15]).

Each joint follows a finite Fourier series with base frequency omega_f (rad/s)
and L harmonics:

    q_i(t)     = q_i0 + sum_l  a_il/(omega_f l) sin(omega_f l t)
                              - b_il/(omega_f l) cos(omega_f l t),
    qdot_i(t)  = sum_l a_il cos(omega_f l t) + b_il sin(omega_f l t),
    qddot_i(t) = sum_l omega_f l (-a_il sin(omega_f l t) + b_il cos(omega_f l t)).

The coefficients are constrained so that q(0) = qdot(0) = qddot(0) = 0, the
initial state of the paper's experiment (Section V-B):

    sum_l a_il = 0,   sum_l l b_il = 0,   q_i0 = sum_l b_il/(omega_f l).

With these constraints q(t) is linear in (a, b), so a per-joint scale keeps the
trajectory inside position and velocity limits. `search_excitation` picks
coefficients that make the stacked base regressor well conditioned.

Layer: numerics. Imports nothing from drakeft's systems. (No ``from __future__
import annotations`` here: pydrake's YAML loader reads the dataclass field types.)
"""

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path

import numba
import numpy as np
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

__all__ = [
    "FourierExcitationConfig",
    "FourierExcitation",
    "constrain_coefficients",
    "search_excitation",
]


@dataclasses.dataclass
class FourierExcitationConfig:
    """The coefficients of a Fourier excitation trajectory, as stored in YAML.

    Attributes:
        period: trajectory period T_f = 2 pi / omega_f (s).
        a: cosine coefficients of qdot, one row per joint, L per row (rad/s).
        b: sine coefficients of qdot, one row per joint, L per row (rad/s).
        offset: q_i0 (rad), one per joint. It is implied by b when q(0) = 0;
            `FourierExcitation` checks that it matches.
        cond_stacked_base_regressor: cond(S_r stacked over one period) reported by
            the search that produced the coefficients (informative only).
        note: free text: how the coefficients were produced.
    """

    period: float = 10.0
    a: list[list[float]] = dataclasses.field(default_factory=list)
    b: list[list[float]] = dataclasses.field(default_factory=list)
    offset: list[float] = dataclasses.field(default_factory=list)
    cond_stacked_base_regressor: float = float("nan")
    note: str = ""


@numba.njit(cache=True)
def _evaluate(a, b, offset, w, t, out):  # pragma: no cover
    """out[0] = q, out[1] = qdot, out[2] = qddot at time t (see module docstring)."""
    n, num = a.shape
    for i in range(n):
        q = offset[i]
        qd = 0.0
        qdd = 0.0
        for k in range(num):
            s = math.sin(w[k] * t)
            c = math.cos(w[k] * t)
            q += (a[i, k] * s - b[i, k] * c) / w[k]
            qd += a[i, k] * c + b[i, k] * s
            qdd += w[k] * (b[i, k] * c - a[i, k] * s)
        out[0, i] = q
        out[1, i] = qd
        out[2, i] = qdd


def constrain_coefficients(a, b, base_frequency: float):
    """Projects free coefficients onto q(0) = qdot(0) = qddot(0) = 0.

    The first harmonic absorbs the constraints: a_i1 = -sum_{l>1} a_il and
    b_i1 = -sum_{l>1} l b_il. Returns (a, b, offset).
    """
    a = np.array(a, dtype=float, copy=True)
    b = np.array(b, dtype=float, copy=True)
    if a.ndim != 2 or a.shape != b.shape or a.shape[1] < 2:
        raise ValueError(
            f"a and b must be (N, L) with L >= 2, got {a.shape}, {b.shape}"
        )
    harmonics = np.arange(1, a.shape[1] + 1)
    a[:, 0] = -a[:, 1:].sum(axis=1)
    b[:, 0] = -(harmonics[1:] * b[:, 1:]).sum(axis=1)
    offset = (b / (base_frequency * harmonics)).sum(axis=1)
    return a, b, offset


class FourierExcitation:
    """A periodic Fourier-series joint trajectory (see the module docstring).

    Args:
        a, b: (N, L) coefficients of qdot (rad/s).
        offset: (N,) q_i0 (rad).
        period: T_f (s), > 0.
    """

    def __init__(self, a, b, offset, period: float):
        a = np.asarray(a, dtype=float)
        b = np.asarray(b, dtype=float)
        offset = np.asarray(offset, dtype=float)
        if not (math.isfinite(period) and period > 0):
            raise ValueError(f"period must be finite and > 0, got {period}")
        if a.ndim != 2 or a.shape != b.shape or offset.shape != (a.shape[0],):
            raise ValueError(
                f"expected a, b (N, L) and offset (N,), got {a.shape}, {b.shape}, "
                f"{offset.shape}"
            )
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
            raise ValueError("Fourier coefficients must be finite")
        self.a = np.ascontiguousarray(a)
        self.b = np.ascontiguousarray(b)
        self.offset = np.ascontiguousarray(offset)
        self.period = float(period)
        self.base_frequency = 2.0 * math.pi / self.period
        self.harmonics = np.arange(1, a.shape[1] + 1, dtype=float)
        self._w = self.base_frequency * self.harmonics

    @property
    def num_joints(self) -> int:
        return self.a.shape[0]

    @classmethod
    def from_config(cls, config: FourierExcitationConfig) -> "FourierExcitation":
        dut = cls(config.a, config.b, config.offset, config.period)
        implied = (dut.b / (dut.base_frequency * dut.harmonics)).sum(axis=1)
        if not np.allclose(implied, dut.offset, rtol=0, atol=1e-9):
            raise ValueError(
                f"offset {dut.offset} does not match q(0) = 0 (implied {implied})"
            )
        return dut

    @classmethod
    def load(cls, path: str | Path) -> "FourierExcitation":
        """Loads coefficients from a YAML file holding a FourierExcitationConfig."""
        config = yaml_load_typed(schema=FourierExcitationConfig, filename=str(path))
        return cls.from_config(config)

    def to_config(self, **kwargs) -> FourierExcitationConfig:
        return FourierExcitationConfig(
            period=self.period,
            a=self.a.tolist(),
            b=self.b.tolist(),
            offset=self.offset.tolist(),
            **kwargs,
        )

    def save(self, path: str | Path, **kwargs) -> None:
        Path(path).write_text(yaml_dump_typed(self.to_config(**kwargs)))

    def evaluate(self, t: float):
        """Returns (q_d, qdot_d, qddot_d) at time t (s): rad, rad/s, rad/s^2."""
        out = np.empty((3, self.a.shape[0]))
        _evaluate(self.a, self.b, self.offset, self._w, float(t), out)
        return out[0], out[1], out[2]

    def evaluate_batch(self, times):
        """Vectorized `evaluate`: returns three (K, N) arrays."""
        times = np.asarray(times, dtype=float)
        w = self.base_frequency * self.harmonics
        s = np.sin(np.outer(times, w))  # (K, L)
        c = np.cos(np.outer(times, w))
        q = self.offset + (s / w) @ self.a.T - (c / w) @ self.b.T
        qd = c @ self.a.T + s @ self.b.T
        qdd = (c * w) @ self.b.T - (s * w) @ self.a.T
        return q, qd, qdd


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
) -> tuple[FourierExcitation, float]:
    """Random search, then stochastic hill climbing, for coefficients minimizing cost.

    Every candidate satisfies q(0) = qdot(0) = qddot(0) = 0 and is scaled per
    joint so that q stays within [position_lower, position_upper] and |qdot|
    within velocity_limit (pass limits already shrunk by the desired margins;
    position_lower < 0 < position_upper is required).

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

    Returns:
        (best trajectory, its cost).
    """
    lower = np.asarray(position_lower, dtype=float)
    upper = np.asarray(position_upper, dtype=float)
    vel = np.asarray(velocity_limit, dtype=float)
    if np.any(lower >= 0) or np.any(upper <= 0) or np.any(vel <= 0):
        raise ValueError(
            f"need position_lower < 0 < position_upper and velocity_limit > 0, got "
            f"{lower}, {upper}, {vel}"
        )
    rng = np.random.default_rng(seed)
    w_f = 2.0 * math.pi / period
    harmonics = np.arange(1, num_harmonics + 1)

    def make(free_a, free_b):
        a, b, offset = constrain_coefficients(free_a, free_b, w_f)
        a, b, offset = _scale_into_limits(
            a, b, offset, period, lower, upper, vel, num_check
        )
        return FourierExcitation(a, b, offset, period)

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
        c = cost(traj)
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
        c = cost(traj)
        evaluations += 1
        if c < best_cost:
            best, best_cost, best_free = traj, c, free
        if callback:
            callback(evaluations, best_cost)
    return best, float(best_cost)
