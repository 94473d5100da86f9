"""Periodic band-limited excitation trajectories (Swevers et al., the paper's [15]).

Each joint follows a finite Fourier series with base frequency omega_f (rad/s)
and L harmonics:

    q_i(t)     = q_i0 + sum_l  a_il/(omega_f l) sin(omega_f l t)
                              - b_il/(omega_f l) cos(omega_f l t),
    qdot_i(t)  = sum_l a_il cos(omega_f l t) + b_il sin(omega_f l t),
    qddot_i(t) = sum_l omega_f l (-a_il sin(omega_f l t) + b_il cos(omega_f l t)).

The coefficients are constrained so that the arm starts at rest at a given
pose q(0) = q_start (the ready pose; 0 for the paper's experiment, Section V-B),
qdot(0) = qddot(0) = 0:

    sum_l a_il = 0,   sum_l l b_il = 0,   q_i0 = q_start,i + sum_l b_il/(omega_f l).

With these constraints q(t) - q_start is linear in (a, b), so a per-joint scale
keeps the trajectory inside position and velocity limits. `search_excitation`
picks coefficients that make the stacked base regressor well conditioned, and
`design_excitation` does so for any arm (a RobotModel) with position, velocity
and torque margins, and with the sampled control loop kept away from the poses
that destabilize it.

Layer: numerics. Imports nothing from drakeft's systems. (No ``from __future__
import annotations`` here: pydrake's YAML loader reads the dataclass field types.)
"""

import dataclasses
import math
import time
from collections.abc import Callable
from pathlib import Path

import numba
import numpy as np
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

from drakeft import stability

__all__ = [
    "FourierExcitationConfig",
    "FourierExcitation",
    "constrain_coefficients",
    "search_excitation",
    "design_excitation",
    "ExcitationDesign",
    "check_time_step",
    "minimum_samples",
]


@dataclasses.dataclass
class FourierExcitationConfig:
    """The coefficients of a Fourier excitation trajectory, as stored in YAML.

    Attributes:
        period: trajectory period T_f = 2 pi / omega_f (s).
        a: cosine coefficients of qdot, one row per joint, L per row (rad/s).
        b: sine coefficients of qdot, one row per joint, L per row (rad/s).
        offset: q_i0 (rad), one per joint. It is implied by b and
            initial_position; `FourierExcitation.from_config` checks that it
            matches.
        cond_stacked_base_regressor: cond(S_r stacked over one period) reported by
            the search that produced the coefficients (informative only).
        note: free text: how the coefficients were produced.
        initial_position: q(0) (rad), one per joint; [] = zeros (the paper's).
        robot: the robot the trajectory was designed for ("" = not recorded).
        time_step: the control period the design checked (s); 0 = not recorded.
        closed_loop_spectral_radius: of the sampled FT loop with the default
            gains (drakeft.stability.default_gains) along the trajectory; 0 =
            not computed.
        max_damping_step_ratio: max over the trajectory of h lambda_max(M^-1 K)
            for those gains' loop damping K (< 2 for the explicit loop); 0 =
            not computed.
    """

    period: float = 10.0
    a: list[list[float]] = dataclasses.field(default_factory=list)
    b: list[list[float]] = dataclasses.field(default_factory=list)
    offset: list[float] = dataclasses.field(default_factory=list)
    cond_stacked_base_regressor: float = float("nan")
    note: str = ""
    initial_position: list[float] = dataclasses.field(default_factory=list)
    robot: str = ""
    time_step: float = 0.0
    closed_loop_spectral_radius: float = 0.0
    max_damping_step_ratio: float = 0.0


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


def constrain_coefficients(a, b, base_frequency: float, initial_position=None):
    """Projects free coefficients onto q(0) = q_start, qdot(0) = qddot(0) = 0.

    The first harmonic absorbs the constraints: a_i1 = -sum_{l>1} a_il and
    b_i1 = -sum_{l>1} l b_il. Returns (a, b, offset); q_start (rad) defaults
    to 0.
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
    if initial_position is not None:
        offset = offset + _start(initial_position, a.shape[0])
    return a, b, offset


def _start(initial_position, n: int) -> np.ndarray:
    q0 = np.asarray(initial_position, dtype=float)
    if q0.shape != (n,) or not np.all(np.isfinite(q0)):
        raise ValueError(f"initial_position must be {n} finite values, got {q0}")
    return q0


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
        n = dut.num_joints
        q0 = _start(config.initial_position, n) if config.initial_position else None
        implied = (dut.b / (dut.base_frequency * dut.harmonics)).sum(axis=1)
        if q0 is not None:
            implied = implied + q0
        if not np.allclose(implied, dut.offset, rtol=0, atol=1e-9):
            start = "0" if q0 is None else f"initial_position {q0}"
            raise ValueError(
                f"offset {dut.offset} does not match q(0) = {start} (implied {implied})"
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
        """Writes the coefficients and ``kwargs`` (FourierExcitationConfig fields)
        as YAML; fields left at their defaults are not written."""
        text = yaml_dump_typed(
            self.to_config(**kwargs), defaults=FourierExcitationConfig()
        )
        Path(path).write_text(text)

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
        else _start(initial_position, num_joints)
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


# ------------------------------------------------------------------------------
# Excitation design for any arm
# ------------------------------------------------------------------------------

#: Defaults of design_excitation (the margins of diagrams/design_excitation.py).
POSITION_MARGIN = 0.1
VELOCITY_FRACTION = 0.8
EFFORT_FRACTION = 0.7
MAX_DAMPING_STEP_RATIO = 1.2
#: Joints without limits (or with ranges wider than this around the ready
#: pose) move within ready +- this (rad or m).
HALF_RANGE_CAP = math.pi


def stacked_condition_number(W: np.ndarray) -> float:
    """cond(W) = sqrt(lambda_max / lambda_min) of W^T W: the 2-norm condition
    number of a tall W (rows >> columns) for a fraction of an SVD's cost;
    accurate while cond(W) << 1e8 (inf if W^T W is singular)."""
    lam = np.linalg.eigvalsh(W.T @ W)
    if lam[0] <= 0:
        return math.inf
    return float(math.sqrt(lam[-1] / lam[0]))


@dataclasses.dataclass
class ExcitationDesign:
    """The result of :func:`design_excitation`.

    Attributes:
        trajectory: the designed FourierExcitation.
        initial_position: its q(0), the ready pose (rad or m).
        cond: cond(S_r stacked) over one period at the design's samples.
        cond_fine: the same at 2000 samples per period (the number reported).
        gains: drakeft.stability.default_gains along the trajectory.
        closed_loop_spectral_radius: of the sampled FT loop with those gains.
        max_damping_step_ratio: max h lambda_max(M^-1 K), K = K1 + K2/epsilon.
        effort_fraction: max |tau_ID| / effort limit per joint (2000 samples).
        velocity_fraction: max |qdot| / velocity limit per joint.
        q_min, q_max: range of q over the period (rad or m).
        aligned_samples: samples (of 400) where two joint axes line up (pairs
            aligned at q_ready not counted).
        min_axis_distance: the smallest axis distance over those samples.
        evaluations: candidates evaluated; wall_time: seconds.
        note: the settings, for the YAML.
    """

    trajectory: FourierExcitation
    initial_position: np.ndarray
    cond: float
    cond_fine: float
    gains: object
    closed_loop_spectral_radius: float
    max_damping_step_ratio: float
    effort_fraction: np.ndarray
    velocity_fraction: np.ndarray
    q_min: np.ndarray
    q_max: np.ndarray
    aligned_samples: int
    min_axis_distance: float
    evaluations: int
    wall_time: float
    time_step: float
    robot: str
    note: str

    def save(self, path: str | Path) -> None:
        """Writes the trajectory and the design's numbers as YAML."""
        self.trajectory.save(
            path,
            cond_stacked_base_regressor=self.cond_fine,
            note=self.note,
            initial_position=list(map(float, self.initial_position)),
            robot=self.robot,
            time_step=self.time_step,
            closed_loop_spectral_radius=self.closed_loop_spectral_radius,
            max_damping_step_ratio=self.max_damping_step_ratio,
        )


def minimum_samples(model) -> int:
    """The fewest samples per period for which cond(S_r stacked) can be finite:
    the stacked base regressor (samples x N rows) needs as many rows as base
    parameters."""
    return max(1, math.ceil(model.base.num_base / model.num_joints))


def check_time_step(model, time_step: float) -> None:
    """Checks, before any search, that the sampled loop with the default gains
    at ``time_step`` (s) can be stable at all: at rest at ``model.q_ready``,
    with the smallest adaptation gain (drakeft.stability.stable_adaptation_gain).

    Raises:
        ValueError: not finite or > 0, or unstable there (says why).
    """
    gains = stability.default_gains(model, time_step)
    rest = np.asarray(model.q_ready, dtype=float)[None, :]
    zero = np.zeros_like(rest)
    stability.stable_adaptation_gain(model, gains, time_step, rest, zero, zero)


def _check_search(num_harmonics, num_random, num_refine, num_samples, seed, period):
    for name, value, least in (
        ("num_harmonics", num_harmonics, 2),
        ("num_random", num_random, 1),
        ("num_refine", num_refine, 0),
        ("num_samples", num_samples, 1),
        ("seed", seed, 0),
    ):
        if isinstance(value, bool) or not isinstance(value, int | np.integer):
            raise ValueError(f"{name} must be an integer, got {value!r}")
        if value < least:
            raise ValueError(f"{name} must be >= {least}, got {value}")
    if not (math.isfinite(period) and period > 0):
        raise ValueError(f"period must be finite and > 0, got {period}")


def design_excitation(
    model,
    *,
    time_step: float = 5e-4,
    period: float = 5.0,
    num_harmonics: int = 5,
    num_random: int = 200,
    num_refine: int = 600,
    num_samples: int = 200,
    seed: int = 0,
    position_margin: float = POSITION_MARGIN,
    velocity_fraction: float = VELOCITY_FRACTION,
    effort_fraction: float = EFFORT_FRACTION,
    max_damping_step_ratio: float = MAX_DAMPING_STEP_RATIO,
    alignment_tolerance: float | None = None,
    alignment_stride: int = 4,
    damping_stride: int = 2,
    callback: Callable[[int, float], None] | None = None,
) -> ExcitationDesign:
    """A Fourier excitation for any arm: minimum cond(S_r stacked) around q_ready.

    The trajectory starts at rest at ``model.q_ready`` and, at every one of
    ``num_samples`` samples per period,

    - keeps q within each range shrunk by min(position_margin, a quarter of the
      distance from q_ready to that limit) (unbounded joints, and ranges wider
      than pi around q_ready: q_ready +- pi);
    - keeps |qdot| <= velocity_fraction x the velocity limit;
    - keeps the inverse-dynamics torque |M qddot + C qdot + g| <=
      effort_fraction x the effort limit;
    - keeps the sampled loop's damping step ratio h lambda_max(M(q)^-1 K) <=
      max_damping_step_ratio (1.2, 60 % of the explicit limit of 2; checked at
      every ``damping_stride``-th sample) for the loop damping
      K = K1 + K2/epsilon of the default gains (drakeft.stability.default_gains)
      at ``time_step``. Near-singular poses (aligned axes, such as Panda's
      joints 1 and 3 at q2 = 0) make M^-1 K large in the coupled direction, so
      this keeps the trajectory away from them;
    - keeps every pair of joint axes apart: ``model.axis_distances`` above
      ``alignment_tolerance`` (default: drakeft.robots.ALIGNMENT_TOLERANCE, about
      11 degrees) at every ``alignment_stride``-th sample, except for pairs
      already aligned at q_ready.

    Each random or refined candidate is scaled per joint to fill the position and
    velocity ranges, then scaled down as a whole (bisection, 5 halvings) until
    the torque, damping and alignment constraints hold; it is rejected if they
    fail at 5 % of that size. The final numbers are checked at 2000 (torque,
    damping) and 400 (alignment, spectral radius) samples per period.
    The search (`search_excitation`) is seeded and deterministic.

    Args:
        model: a drakeft.robots.RobotModel.
        time_step: control period h (s) the stability constraint is checked for.
        period, num_harmonics: T_f (s) and L of the Fourier series.
        num_random, num_refine: candidates of the random and refinement stages.
        num_samples: samples per period of the cost and the constraints.
        seed: seed of the search.

    Returns:
        ExcitationDesign (``.save(path)`` writes the YAML).

    Raises:
        ValueError: a bad argument (checked before the search: harmonics >= 2,
            num_random >= 1, num_refine >= 0, num_samples >= minimum_samples,
            seed >= 0, period > 0, a time step for which the loop can be
            stable, see check_time_step).
    """
    t_start = time.perf_counter()
    _check_search(num_harmonics, num_random, num_refine, num_samples, seed, period)
    if num_samples < minimum_samples(model):
        raise ValueError(
            f"num_samples must be >= {minimum_samples(model)} for {model.name} "
            f"({model.base.num_base} base parameters, {model.num_joints} joints), "
            f"got {num_samples}"
        )
    check_time_step(model, time_step)
    if alignment_tolerance is None:
        from drakeft.robots import ALIGNMENT_TOLERANCE as alignment_tolerance
    n = model.num_joints
    regressor, base, phi = model.regressor, model.base, model.phi
    q0 = np.asarray(model.q_ready, dtype=float)
    lower = np.maximum(model.position_lower, q0 - HALF_RANGE_CAP)
    upper = np.minimum(model.position_upper, q0 + HALF_RANGE_CAP)
    lo = lower + np.minimum(position_margin, 0.25 * (q0 - lower))
    hi = upper - np.minimum(position_margin, 0.25 * (upper - q0))
    if np.any(lo >= q0) or np.any(hi <= q0):
        bad = int(np.flatnonzero((lo >= q0) | (hi <= q0))[0])
        raise ValueError(
            f"q_ready {model.joint_names[bad]} = {q0[bad]} is on its limit "
            f"[{model.position_lower[bad]}, {model.position_upper[bad]}]"
        )
    vel = velocity_fraction * np.where(
        np.isfinite(model.velocity_limit), model.velocity_limit, 2.0
    )
    effort = effort_fraction * np.asarray(model.effort_limit, dtype=float)
    gains = stability.default_gains(model, time_step)
    K = stability.loop_damping(gains)
    t = np.linspace(0.0, period, num_samples, endpoint=False)

    # Axis pairs already aligned at q_ready (Baxter's e0, w0, w2 at the paper's
    # q = 0) are exempt from the alignment constraint.
    watched = model.axis_distances(q0)[0] > alignment_tolerance

    def feasible(Q, V, A) -> bool:
        tau = regressor.regressor_batch(Q, V, A) @ phi
        if np.any(np.abs(tau) > effort):
            return False
        M = stability.mass_matrices(regressor, phi, Q[::damping_stride])
        ratio = stability.damping_step_ratio_batch(M, K, time_step)
        if ratio.max() > max_damping_step_ratio:
            return False
        D = model.axis_distances(Q[::alignment_stride])[:, watched]
        return bool(D.size == 0 or D.min() > alignment_tolerance)

    def scaled(traj: FourierExcitation, alpha: float) -> FourierExcitation:
        return FourierExcitation(
            alpha * traj.a, alpha * traj.b, q0 + alpha * (traj.offset - q0), period
        )

    def shrink(traj: FourierExcitation):
        Q, V, A = traj.evaluate_batch(t)
        if feasible(Q, V, A):
            return traj

        def ok(alpha):
            return feasible(q0 + alpha * (Q - q0), alpha * V, alpha * A)

        lo_a, hi_a = 0.05, 1.0
        if not ok(lo_a):
            return None
        for _ in range(5):
            mid = 0.5 * (lo_a + hi_a)
            if ok(mid):
                lo_a = mid
            else:
                hi_a = mid
        return scaled(traj, lo_a)

    def cond(traj: FourierExcitation, num: int) -> float:
        times = np.linspace(0.0, period, num, endpoint=False)
        S = regressor.regressor_batch(*traj.evaluate_batch(times))
        W = base.reduce(S).reshape(-1, base.num_base)
        return stacked_condition_number(W)

    evaluations = 0

    def counting(e, c):
        nonlocal evaluations
        evaluations = e
        if callback:
            callback(e, c)

    best, best_cost = search_excitation(
        lambda traj: cond(traj, num_samples),
        num_joints=n,
        num_harmonics=num_harmonics,
        period=period,
        position_lower=lo,
        position_upper=hi,
        velocity_limit=vel,
        num_random=num_random,
        num_refine=num_refine,
        seed=seed,
        initial_position=q0,
        shrink=shrink,
        callback=counting,
    )
    fine = np.linspace(0.0, period, 2000, endpoint=False)
    Q, V, A = best.evaluate_batch(fine)
    tau = regressor.regressor_batch(Q, V, A) @ phi
    M = stability.mass_matrices(regressor, phi, Q)
    ratio = stability.damping_step_ratio_batch(M, K, time_step)
    check = np.linspace(0.0, period, 400, endpoint=False)
    Qc, Vc, Ac = best.evaluate_batch(check)
    gains = stability.default_gains(model, time_step, (Qc[::2], Vc[::2], Ac[::2]))
    rho = stability.closed_loop_spectral_radius(
        model, regressor, base, gains, time_step, Qc, Vc, Ac
    )
    Dc = model.axis_distances(Qc)[:, watched]
    aligned = int(np.sum(np.any(Dc <= alignment_tolerance, axis=1))) if Dc.size else 0
    min_axis_distance = float(Dc.min()) if Dc.size else math.inf
    note = (
        f"drakeft design-excitation --robot {model.name} --time-step {time_step:g} "
        f"--period {period:g} --harmonics {num_harmonics} --random {num_random} "
        f"--refine {num_refine} --samples {num_samples} --seed {seed}; around "
        f"q_ready; limits: position margin min({position_margin:g} rad, 1/4 of "
        f"the distance to the limit), {velocity_fraction:.0%} of velocity limits, "
        f"|tau_ID| <= {effort_fraction:.0%} of effort limits, h lambda_max(M^-1 "
        f"(K1 + K2/eps)) <= {max_damping_step_ratio:g} with the default gains, "
        f"joint axes > {alignment_tolerance:g} apart (min {min_axis_distance:.3g}); "
        f"{gains.note}"
    )
    return ExcitationDesign(
        trajectory=best,
        initial_position=q0.copy(),
        cond=best_cost,
        cond_fine=cond(best, 2000),
        gains=gains,
        closed_loop_spectral_radius=float(rho),
        max_damping_step_ratio=float(ratio.max()),
        effort_fraction=np.abs(tau).max(axis=0) / np.asarray(model.effort_limit),
        velocity_fraction=np.abs(V).max(axis=0) / model.velocity_limit,
        q_min=Q.min(axis=0),
        q_max=Q.max(axis=0),
        aligned_samples=aligned,
        min_axis_distance=min_axis_distance,
        evaluations=evaluations,
        wall_time=time.perf_counter() - t_start,
        time_step=float(time_step),
        robot=model.name,
        note=note,
    )
