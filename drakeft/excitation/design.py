"""`design_excitation`: an excitation for any arm (a RobotModel) with position,
velocity and torque margins, and with the sampled control loop kept away from
the poses that destabilize it.

Layer: numerics.
"""

import dataclasses
import math
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from drakeft import stability
from drakeft.excitation.fourier import FourierExcitation
from drakeft.excitation.search import search_excitation

__all__ = [
    "EFFORT_FRACTION",
    "HALF_RANGE_CAP",
    "MAX_DAMPING_STEP_RATIO",
    "POSITION_MARGIN",
    "VELOCITY_FRACTION",
    "ExcitationDesign",
    "check_time_step",
    "design_excitation",
    "minimum_samples",
    "stacked_condition_number",
]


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
