"""The strict parsing and bounds: bad rows removed and counted (non-finite,
duplicate or out-of-order stamps, out of the robot's range), stamps checked to
be seconds.

Layer: numerics (no pydrake).
"""

from __future__ import annotations

import bisect
import dataclasses
from collections.abc import Callable, Sequence

import numpy as np

from drakeft.logs.joint_log import JointLog, LogError, real_array

#: q may leave its joint range by this fraction of the range's width, each side.
POSITION_MARGIN = 0.1

#: |v| may reach this multiple of the joint's velocity limit.
VELOCITY_FACTOR = 2.0

#: |tau| may reach this multiple of the joint's effort limit.
EFFORT_FACTOR = 3.0

#: Largest fraction of out-of-range rows remove_out_of_range removes; above it
#: the log is refused (another robot's, or in other units).
MAX_OUT_OF_RANGE_FRACTION = 0.5

#: Largest median time step (s) of a log in seconds (below 2 Hz: ms, us or ns).
MAX_MEDIAN_STEP = 0.5


def clean_rows(
    t,
    q,
    tau,
    v=None,
    x=None,
    joint_names: Sequence[str] = (),
    source: str = "",
    removed_rows: int = 0,
    issues: Sequence[str] = (),
    row_name: Callable[[int], str] | None = None,
) -> JointLog:
    """A JointLog from raw columns, removing (and counting) the bad rows.

    A row is removed if any of its entries (t, q, v, tau, x) is not finite, or if
    its stamp is not in the longest strictly increasing run of stamps (the
    earliest rows where there is a tie): a duplicate stamp, one that goes
    backwards, or one that jumps ahead of the rows after it. ``removed_rows`` and
    ``issues`` add to counts made before (e.g. messages a bag reader could not
    use). ``row_name(i)`` names input row i in the issues (default "row i").
    """
    where = f"{source}: " if source else ""
    if row_name is None:

        def row_name(i: int) -> str:
            return f"row {i}"

    t = real_array(t, "t", where).reshape(-1)
    k = t.size
    q = real_array(q, "q", where)
    tau = real_array(tau, "tau", where)
    if q.ndim != 2 or q.shape[0] != k:
        raise LogError(f"{where}q must have shape ({k}, N), got {q.shape}")
    if tau.shape != q.shape:
        raise LogError(
            f"{where}tau must have the shape of q {q.shape}, got {tau.shape}"
        )
    arrays = {"t": t[:, None], "q": q, "tau": tau}
    if v is not None:
        v = real_array(v, "v", where)
        if v.shape != q.shape:
            raise LogError(
                f"{where}v must have the shape of q {q.shape}, got {v.shape}"
            )
        arrays["v"] = v
    if x is not None:
        x = real_array(x, "x", where)
        if x.shape != (k, 3):
            raise LogError(f"{where}x must have shape ({k}, 3), got {x.shape}")
        arrays["x"] = x
    finite = np.ones(k, dtype=bool)
    nan_cols = []
    for name, a in arrays.items():
        ok = np.isfinite(a).all(axis=1)
        if not ok.all():
            nan_cols.append(name)
        finite &= ok
    rows = np.flatnonzero(finite)
    keep = finite.copy()
    keep[rows] = _longest_increasing(t[rows])
    issues = list(issues)
    num_nan = int(k - finite.sum())
    if num_nan:
        first = int(np.flatnonzero(~finite)[0])
        issues.append(
            f"removed {num_nan} rows with NaN or Inf (in {', '.join(nan_cols)}), "
            f"the first at {row_name(first)}"
        )
    issues += _stamp_issues(t, rows, keep, row_name)
    if keep.sum() < 2:
        raise LogError(f"{where}fewer than 2 usable rows ({issues})")
    return JointLog(
        t=t[keep],
        q=q[keep],
        tau=tau[keep],
        v=None if v is None else v[keep],
        x=None if x is None else x[keep],
        joint_names=tuple(joint_names),
        removed_rows=int(removed_rows) + int(k - keep.sum()),
        issues=tuple(issues),
        source=source,
    )


def _longest_increasing(x: np.ndarray) -> np.ndarray:
    """Mask of the lexicographically first longest strictly increasing
    subsequence of ``x`` (O(K log K); O(K) when x already increases)."""
    n = x.size
    if n < 2 or np.all(np.diff(x) > 0.0):
        return np.ones(n, dtype=bool)
    # length[i]: the longest strictly increasing subsequence starting at i
    length = np.empty(n, dtype=np.int64)
    tails: list[float] = []  # of -x, right to left: smallest tail per length
    for i in range(n - 1, -1, -1):
        y = -float(x[i])
        pos = bisect.bisect_left(tails, y)
        if pos == len(tails):
            tails.append(y)
        else:
            tails[pos] = y
        length[i] = pos + 1
    keep = np.zeros(n, dtype=bool)
    need = len(tails)
    last = -np.inf
    for i in range(n):  # the earliest row that still completes a longest run
        if need and length[i] == need and x[i] > last:
            keep[i] = True
            last = x[i]
            need -= 1
    return keep


def _stamp_issues(t, rows, keep, row_name) -> list[str]:
    """One issue line per kind of stamp removed by clean_rows (rows: the finite
    rows, keep: the kept mask of all rows)."""
    dropped = rows[~keep[rows]]
    if dropped.size == 0:
        return []
    kept = np.flatnonzero(keep)
    kept_t = t[kept]
    after = np.searchsorted(kept, dropped)  # the first kept row after each
    nxt = kept_t[np.minimum(after, kept.size - 1)]
    ahead_of = np.where(after < kept.size, nxt, np.inf)
    duplicate = np.isin(t[dropped], kept_t)
    ahead = ~duplicate & (t[dropped] > ahead_of)
    backwards = ~duplicate & ~ahead
    out = []
    for mask, what in (
        (duplicate, "with a duplicate time stamp"),
        (backwards, "whose time stamp goes backwards"),
        (ahead, "whose time stamp jumps ahead of the rows after it"),
    ):
        if mask.any():
            i = int(dropped[mask][0])
            out.append(
                f"removed {int(mask.sum())} rows {what} (first: {row_name(i)}, "
                f"t = {t[i]:.9g})"
            )
    return out


def _rows(log: JointLog, keep: np.ndarray, removed: int, issues) -> JointLog:
    """``log`` with only the rows ``keep``, ``removed`` more rows counted."""
    return dataclasses.replace(
        log,
        t=log.t[keep],
        q=log.q[keep],
        tau=log.tau[keep],
        v=None if log.v is None else log.v[keep],
        x=None if log.x is None else log.x[keep],
        removed_rows=log.removed_rows + int(removed),
        issues=log.issues + tuple(issues),
    )


def remove_out_of_range(
    log: JointLog,
    position_lower,
    position_upper,
    velocity_limit,
    effort_limit,
) -> JointLog:
    """``log`` without the rows whose samples are out of range (counted).

    The bounds (module docstring): q in [lower - m, upper + m] with
    m = POSITION_MARGIN (upper - lower), |v| <= VELOCITY_FACTOR velocity_limit,
    |tau| <= EFFORT_FACTOR effort_limit. An infinite limit gives no bound.

    Args:
        log: a JointLog whose columns are in the order of the limits.
        position_lower, position_upper: (N,) joint ranges (rad or m; +-inf).
        velocity_limit, effort_limit: (N,) (rad/s or m/s, N m or N; inf: none).

    Raises:
        LogError: more than MAX_OUT_OF_RANGE_FRACTION (half) of the rows are out
            of range: the log is another robot's or in other units (degrees).
    """
    lower = np.asarray(position_lower, dtype=float)
    upper = np.asarray(position_upper, dtype=float)
    n = log.num_joints
    for a in (lower, upper, velocity_limit, effort_limit):
        if np.shape(a) != (n,):
            raise LogError(f"limits must have shape ({n},), got {np.shape(a)}")
    with np.errstate(invalid="ignore"):  # inf - inf where a range is unbounded
        margin = np.where(
            np.isfinite(upper - lower), POSITION_MARGIN * (upper - lower), np.inf
        )
    lo = np.where(np.isfinite(lower), lower - margin, -np.inf)
    hi = np.where(np.isfinite(upper), upper + margin, np.inf)
    vmax = VELOCITY_FACTOR * np.asarray(velocity_limit, dtype=float)
    emax = EFFORT_FACTOR * np.asarray(effort_limit, dtype=float)
    checks = [
        ("q", log.q, (log.q < lo) | (log.q > hi), lo, hi,
         f"the joint range widened by {POSITION_MARGIN:.0%} on each side"),
        ("tau", log.tau, np.abs(log.tau) > emax, -emax, emax,
         f"{EFFORT_FACTOR:g} x the effort limit"),
    ]  # fmt: skip
    if log.v is not None:
        checks.insert(
            1,
            ("v", log.v, np.abs(log.v) > vmax, -vmax, vmax,
             f"{VELOCITY_FACTOR:g} x the velocity limit"),
        )  # fmt: skip
    bad = np.zeros(log.num_samples, dtype=bool)
    issues = []
    for name, a, out, a_lo, a_hi, rule in checks:
        rows = out.any(axis=1)
        if not rows.any():
            continue
        i = int(np.flatnonzero(rows)[0])
        j = int(np.flatnonzero(out[i])[0])
        issues.append(
            f"removed {int(rows.sum())} rows out of range in {name} (first: "
            f"{name} of {log.joint_names[j]} = {a[i, j]:.6g} at t = {log.t[i]:.9g}, "
            f"outside [{a_lo[j]:.4g}, {a_hi[j]:.4g}]: {rule})"
        )
        bad |= rows
    if not bad.any():
        return log
    if bad.mean() > MAX_OUT_OF_RANGE_FRACTION or np.count_nonzero(~bad) < 2:
        raise LogError(
            f"{log.source or 'log'}: {bad.mean():.0%} of the rows are out of the "
            f"robot's range, so the log does not fit this robot (units? degrees "
            f"instead of radians?): "
            + "; ".join(s.removeprefix("removed ") for s in issues)
        )
    return _rows(log, ~bad, int(bad.sum()), issues)


_TIME_UNITS = (
    ("milliseconds", "1e-3"),
    ("microseconds", "1e-6"),
    ("nanoseconds", "1e-9"),
)


def check_time_unit(log: JointLog) -> None:
    """Raises LogError if the stamps do not look like seconds: a median step
    above MAX_MEDIAN_STEP. The message names the likeliest unit (the one that
    makes the median step closest to 1 ms); nothing is converted."""
    median = float(np.median(log.time_steps()))
    if median <= MAX_MEDIAN_STEP:
        return
    unit, scale = min(
        _TIME_UNITS,
        key=lambda u: abs(np.log10(median * float(u[1])) - np.log10(1e-3)),
    )
    raise LogError(
        f"{log.source or 'log'}: the stamps look like {unit}, not seconds: median "
        f"step {median:.3g} per row ({median * float(scale) * 1e3:.3g} ms if {unit}); "
        f"give t in seconds (a CSV --columns map can say time_scale: {scale})"
    )
