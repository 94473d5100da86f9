"""Recorded joint logs: one typed :class:`JointLog` and its readers and writers.

Layer: numerics (no pydrake systems). Formats:

- NPZ: keys ``t`` (K,), ``q`` (K, N), optional ``v`` (K, N), ``tau`` (K, N),
  optional ``joint_names`` (N,) and ``x`` (K, 3) (end-effector position).
  Real numbers only: complex, object (pickled) and text arrays are refused.
- CSV: UTF-8 text (a byte-order mark is skipped), a header
  ``t, q_<joint>..., [v_<joint>...], tau_<joint>...`` (any column order), or any
  header with a column-mapping YAML (:class:`CsvColumns`).
- ROS bags with ``sensor_msgs/JointState`` messages (ROS 1 ``.bag``, ROS 2 sqlite3
  ``.db3`` and MCAP, or a ROS 2 bag folder), through the pure-Python ``rosbags``
  package (optional extra ``drakeft[logs]``). Stamps are the message headers'
  (the bag's receive time where a header stamp is zero).

Units: t in s, q in rad (m for prismatic joints), v in rad/s, tau in N m (N).
Irregular time steps are normal and kept as they are. Bad rows are removed and
counted (``JointLog.removed_rows``, one line per kind in ``JointLog.issues``):
nothing is dropped silently, and nothing is read shifted.

- A CSV row whose cell count differs from the header's (e.g. a decimal comma);
  blank lines are skipped.
- A row with a non-finite entry (a CSV cell that is not a number reads as NaN).
- A duplicate stamp, or one out of order: the rows kept are the longest strictly
  increasing run of stamps (the earliest rows where there is a tie), so one
  stamp in the future removes that row, not every row after it.
- With a robot (:func:`remove_out_of_range`, which ``drakeft identify`` applies):
  q outside the joint range widened by ``POSITION_MARGIN`` (10 %) of its width
  on each side, |v| above ``VELOCITY_FACTOR`` (2) times the velocity limit,
  |tau| above ``EFFORT_FACTOR`` (3) times the effort limit. A joint without a
  limit (infinite) gets no bound. More than half of the rows out of range is
  refused (``MAX_OUT_OF_RANGE_FRACTION``): another robot's log, or degrees.

Refused with a LogError naming the file (and the key or line): an empty,
truncated or corrupt NPZ, a file that is not one, non-UTF-8 text, a CSV cell
longer than the csv module's limit (131,072 characters), and stamps whose median
step is above ``MAX_MEDIAN_STEP`` (0.5 s): they look like ms, us or ns
(:func:`check_time_unit`; give seconds, e.g. ``time_scale: 1e-9`` in a CSV
column map). Nothing is converted behind the user's back.
"""

from __future__ import annotations

import bisect
import contextlib
import csv
import dataclasses
import io
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

__all__ = [
    "CsvColumns",
    "JointLog",
    "LogError",
    "clean_rows",
    "read_log",
    "read_npz",
    "read_csv",
    "read_bag",
    "write_npz",
    "write_csv",
    "write_bag",
    "LOG_FORMATS",
    "POSITION_MARGIN",
    "VELOCITY_FACTOR",
    "EFFORT_FACTOR",
    "MAX_MEDIAN_STEP",
    "MAX_OUT_OF_RANGE_FRACTION",
    "check_time_unit",
    "remove_out_of_range",
    "map_joint_names",
    "parse_joint_names",
]

#: Values of ``format`` accepted by :func:`read_log` (``None`` = from the suffix).
LOG_FORMATS = ("npz", "csv", "bag")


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


class LogError(ValueError):
    """A log that cannot be read as asked; the message names the problem."""


def _real(a, name: str, where: str = "") -> np.ndarray:
    """``a`` as a float array; LogError for complex, object or text data."""
    arr = np.asarray(a)
    if arr.dtype.kind == "c":
        raise LogError(
            f"{where}{name} holds complex numbers ({arr.dtype}); a log needs real "
            "numbers"
        )
    if arr.dtype.kind not in "biuf":
        raise LogError(
            f"{where}{name} holds {arr.dtype} data, not numbers (a log needs real "
            "numbers)"
        )
    return np.asarray(arr, dtype=float)


@dataclasses.dataclass(frozen=True)
class JointLog:
    """K samples of an N-joint arm, at strictly increasing (possibly irregular) t.

    Attributes:
        t: (K,) sample times (s), strictly increasing.
        q: (K, N) joint positions (rad or m).
        tau: (K, N) measured joint torques (N m or N).
        v: (K, N) joint velocities (rad/s or m/s), or None when not recorded.
        joint_names: the N joint names, in the column order of q, v, tau.
        x: (K, 3) end-effector position (m, in the log's frame), or None.
        removed_rows: rows removed while reading (see ``issues``).
        issues: one line per kind of removed row, e.g. "3 rows with NaN".
        source: where the log came from (file name), for reports.
        named: whether the file named its joints (None: from joint_names; a
            log without names gets joint1..jointN and named False).
    """

    t: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    v: np.ndarray | None = None
    joint_names: tuple[str, ...] = ()
    x: np.ndarray | None = None
    removed_rows: int = 0
    issues: tuple[str, ...] = ()
    source: str = ""
    named: bool | None = None

    def __post_init__(self):
        t = np.ascontiguousarray(_real(self.t, "t"))
        q = np.ascontiguousarray(_real(self.q, "q"))
        tau = np.ascontiguousarray(_real(self.tau, "tau"))
        if t.ndim != 1 or t.size < 2:
            raise LogError(f"t must be a vector of >= 2 samples, got shape {t.shape}")
        k = t.size
        if q.ndim != 2 or q.shape[0] != k or q.shape[1] < 1:
            raise LogError(f"q must have shape ({k}, N), got {q.shape}")
        n = q.shape[1]
        if tau.shape != (k, n):
            raise LogError(f"tau must have shape ({k}, {n}), got {tau.shape}")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "tau", tau)
        if self.v is not None:
            v = np.ascontiguousarray(_real(self.v, "v"))
            if v.shape != (k, n):
                raise LogError(f"v must have shape ({k}, {n}), got {v.shape}")
            object.__setattr__(self, "v", v)
        if self.x is not None:
            x = np.ascontiguousarray(_real(self.x, "x"))
            if x.shape != (k, 3):
                raise LogError(f"x must have shape ({k}, 3), got {x.shape}")
            object.__setattr__(self, "x", x)
        names = tuple(str(s) for s in self.joint_names)
        if self.named is None:
            object.__setattr__(self, "named", bool(names))
        if not names:
            names = tuple(f"joint{i + 1}" for i in range(n))
        if len(names) != n:
            raise LogError(f"{len(names)} joint names for {n} columns of q")
        if len(set(names)) != n:
            raise LogError(f"duplicate joint names {names}")
        object.__setattr__(self, "joint_names", names)
        object.__setattr__(self, "issues", tuple(self.issues))
        arrays = [t, q, tau] + [a for a in (self.v, self.x) if a is not None]
        if not all(np.isfinite(a).all() for a in arrays):
            raise LogError("a JointLog must be finite (use clean_rows first)")
        if np.any(np.diff(t) <= 0.0):
            raise LogError("t must be strictly increasing (use clean_rows first)")

    @property
    def num_samples(self) -> int:
        return self.t.size

    @property
    def num_joints(self) -> int:
        return self.q.shape[1]

    @property
    def duration(self) -> float:
        """t[-1] - t[0] (s)."""
        return float(self.t[-1] - self.t[0])

    def time_steps(self) -> np.ndarray:
        """(K - 1,) the intervals between samples (s)."""
        return np.diff(self.t)

    def slice(self, start: int, stop: int) -> JointLog:
        """Rows start:stop (>= 2 of them), everything else kept."""
        rows = slice(start, stop)
        return dataclasses.replace(
            self,
            t=self.t[rows],
            q=self.q[rows],
            tau=self.tau[rows],
            v=None if self.v is None else self.v[rows],
            x=None if self.x is None else self.x[rows],
        )

    def split(self, validate_fraction: float) -> tuple[JointLog, JointLog]:
        """(first part, last part) split in time: the last ``validate_fraction``
        of the duration validates. Both parts must keep >= 2 samples."""
        if not (0.0 < validate_fraction < 1.0):
            raise LogError(
                f"validate_fraction must be in (0, 1), got {validate_fraction}"
            )
        t_split = self.t[0] + (1.0 - validate_fraction) * self.duration
        k = int(np.searchsorted(self.t, t_split))
        if k < 2 or self.num_samples - k < 2:
            steps = self.time_steps()
            j = int(np.argmax(steps))
            median = float(np.median(steps))
            why = ""
            if steps[j] > 100.0 * median:
                why = (
                    f": the stamps jump by {steps[j]:.6g} s from t = {self.t[j]:.9g} "
                    f"to {self.t[j + 1]:.9g} s (median step {median:.3g} s); is one "
                    "stamp wrong?"
                )
            raise LogError(
                f"{self.source or 'log'}: validate_fraction {validate_fraction} "
                f"leaves {k} identification and {self.num_samples - k} validation "
                f"samples (fewer than 2 on one side){why}"
            )
        return self.slice(0, k), self.slice(k, self.num_samples)

    def reorder(self, joint_names: Sequence[str]) -> JointLog:
        """The log with its columns in the order of ``joint_names`` (the robot's).

        Raises:
            LogError: naming the robot joints missing from the log. Extra joints
                of the log (e.g. a gripper's) are dropped and listed in ``issues``.
        """
        joint_names = tuple(joint_names)
        missing = [j for j in joint_names if j not in self.joint_names]
        if missing:
            raise LogError(
                f"joint names do not match the robot: the log has "
                f"{list(self.joint_names)}, missing {missing}"
            )
        if joint_names == self.joint_names:
            return self
        cols = [self.joint_names.index(j) for j in joint_names]
        extra = [j for j in self.joint_names if j not in joint_names]
        issues = self.issues + (
            (f"ignored log columns of joints {extra} (not in the robot)",)
            if extra
            else ()
        )
        return dataclasses.replace(
            self,
            q=self.q[:, cols],
            tau=self.tau[:, cols],
            v=None if self.v is None else self.v[:, cols],
            joint_names=joint_names,
            issues=issues,
        )

    def reorder_as(self, names: Sequence[str], joint_names: Sequence[str]) -> JointLog:
        """The log with its columns renamed to ``names`` (one per column, in the
        log's order), then reordered as ``joint_names`` (see reorder)."""
        names = tuple(str(x) for x in names)
        if len(names) != self.num_joints or len(set(names)) != len(names):
            raise LogError(
                f"{self.source or 'log'}: cannot name the {self.num_joints} "
                f"columns {list(self.joint_names)} as {list(names)}"
            )
        renamed = dataclasses.replace(self, joint_names=names, named=True)
        return renamed.reorder(joint_names)


def _affix(log_name: str, robot_name: str) -> tuple[str, str, str] | None:
    """How ``log_name`` differs from ``robot_name`` by a prefix and/or a suffix:
    ("+", prefix, suffix) if the log adds them, ("-", ...) if it lacks them,
    None if neither name holds the other (or they are equal)."""
    if log_name == robot_name:
        return None
    if robot_name in log_name:
        i = log_name.find(robot_name)
        return ("+", log_name[:i], log_name[i + len(robot_name) :])
    if log_name in robot_name:
        i = robot_name.find(log_name)
        return ("-", robot_name[:i], robot_name[i + len(log_name) :])
    return None


def _affix_text(affix: tuple[str, str, str]) -> str:
    sign, pre, post = affix
    parts = [f"prefix '{pre}'"] * bool(pre) + [f"suffix '{post}'"] * bool(post)
    return ("the log adds " if sign == "+" else "the log drops ") + " and ".join(parts)


def parse_joint_names(spec: str) -> list[str] | dict[str, str]:
    """The value of ``--joint-names``: a comma-separated list (the robot joint
    of each log column, in the log's column order), or a YAML file holding a
    mapping {log joint name: robot joint name}.

    Raises:
        LogError: naming the file or the flag, for an unreadable YAML, a YAML
            that is not a mapping of names, or an empty or duplicated list.
    """
    spec = str(spec)
    path = Path(spec)
    if spec.endswith((".yaml", ".yml")) or path.is_file():
        import yaml

        try:
            data = yaml.safe_load(path.read_text(encoding="utf-8"))
        except OSError as err:
            raise LogError(
                f"--joint-names {spec}: cannot read ({err.strerror or err})"
            ) from None
        except UnicodeDecodeError as err:
            raise LogError(
                f"--joint-names {spec}: not UTF-8 text (byte "
                f"0x{err.object[err.start]:02x} at offset {err.start})"
            ) from None
        except yaml.YAMLError as err:
            mark = getattr(err, "problem_mark", None)
            at = f" at line {mark.line + 1}" if mark is not None else ""
            problem = getattr(err, "problem", None) or str(err).splitlines()[0]
            raise LogError(
                f"--joint-names {spec}: invalid YAML{at} ({problem})"
            ) from None
        if (
            not isinstance(data, dict)
            or not data
            or not all(
                isinstance(k, (str, int)) and isinstance(v, (str, int))
                for k, v in data.items()
            )
        ):
            raise LogError(
                f"--joint-names {spec}: needs a mapping 'log joint name: robot "
                f"joint name', got {type(data).__name__}"
            )
        mapping = {str(k): str(v) for k, v in data.items()}
        twice = sorted(
            {v for v in mapping.values() if list(mapping.values()).count(v) > 1}
        )
        if twice:
            raise LogError(
                f"--joint-names {spec}: robot joints {twice} are mapped more than once"
            )
        return mapping
    names = [x.strip() for x in spec.split(",")]
    if not all(names):
        raise LogError(
            f"--joint-names {spec!r}: empty name in the list (give a,b,... or a "
            "YAML mapping file)"
        )
    twice = sorted({x for x in names if names.count(x) > 1})
    if twice:
        raise LogError(f"--joint-names {spec!r}: {twice} given more than once")
    return names


def map_joint_names(
    log: JointLog,
    robot_names: Sequence[str],
    given: Sequence[str] | dict[str, str] | None = None,
    robot: str = "the robot",
) -> tuple[JointLog, list[str]]:
    """The log with its columns named and ordered as the robot's joints, and
    the lines that tell the user how (empty when the names already match).

    - ``given`` a list: the robot joint of each log column (the log's order);
      a mapping: {log name: robot name} (other columns keep their names).
    - A log whose file named no joints, with as many columns as the robot has
      joints: read in the robot's order (one warning line).
    - Log names that differ from every robot name by one common prefix and/or
      suffix (``joint1`` and ``panda_joint1``): mapped, one table line per joint.

    Raises:
        LogError: one line naming the log's names and the robot's, for names
            that cannot be mapped (or map ambiguously), or a ``given`` that does
            not fit the log's columns or names joints the robot does not have.
    """
    robot_names = tuple(robot_names)
    where = f"{log.source}: " if log.source else ""
    have = list(log.joint_names)
    n = len(robot_names)

    def rename(new: Sequence[str]) -> JointLog:
        return log.reorder_as(tuple(new), robot_names)

    if given is not None:
        if isinstance(given, dict):
            unknown = [k for k in given if k not in have]
            if unknown:
                raise LogError(
                    f"{where}--joint-names maps log joints {unknown} that the log "
                    f"does not have (the log has {have})"
                )
            new = [given.get(j, j) for j in have]
        else:
            new = list(given)
            if len(new) != len(have):
                raise LogError(
                    f"{where}--joint-names gives {len(new)} names for the log's "
                    f"{len(have)} joint columns {have}"
                )
        named = list(given.values()) if isinstance(given, dict) else new
        alien = [j for j in named if j not in robot_names]
        if alien:
            raise LogError(
                f"{where}--joint-names names {alien}, not joints of {robot} "
                f"{list(robot_names)}"
            )
        missing = [j for j in robot_names if j not in new]
        if missing:
            raise LogError(
                f"{where}--joint-names leaves robot joints {missing} without a "
                f"log column (the log has {have}; {robot} has {list(robot_names)})"
            )
        return rename(new), _table("--joint-names", have, new, robot_names)
    if set(robot_names) <= set(have):
        return log.reorder(robot_names), []
    if not log.named:
        if len(have) != n:
            raise LogError(
                f"{where}the log names no joints and has {len(have)} joint "
                f"columns, {robot} has {n} joints {list(robot_names)}; give "
                "--joint-names a,b,... (the robot joint of each column)"
            )
        return rename(robot_names), [
            f"warning: the log names no joints: its {n} columns are read as {robot}'s "
            f"joints in order ({', '.join(robot_names)})"
        ]
    # names that differ by one common prefix and/or suffix
    by_affix: dict[tuple, dict[str, list[str]]] = {}
    for r in robot_names:
        for h in have:
            a = _affix(h, r)
            if a is not None:
                by_affix.setdefault(a, {}).setdefault(r, []).append(h)
    fits = []
    for a, match in by_affix.items():
        if len(match) == n and all(len(v) == 1 for v in match.values()):
            used = [v[0] for v in match.values()]
            if len(set(used)) == n:
                fits.append((a, match))
    hint = (
        f"the log has {have}, {robot} has {list(robot_names)}; give --joint-names "
        "a,b,... (the robot joint of each log column) or a YAML mapping"
    )
    if not fits:
        raise LogError(f"{where}joint names do not match the robot: {hint}")
    if len(fits) > 1:
        ways = "; ".join(_affix_text(a) for a, _ in fits)
        raise LogError(
            f"{where}joint names map to the robot's in {len(fits)} ways ({ways}): "
            f"{hint}"
        )
    affix, match = fits[0]
    back = {v[0]: r for r, v in match.items()}
    new = [back.get(h, h) for h in have]
    return rename(new), _table(_affix_text(affix), have, new, robot_names)


def _table(why: str, have, new, robot_names) -> list[str]:
    """The mapping as table lines: log name -> robot name."""
    rows = [(a, b) for a, b in zip(have, new, strict=True) if b in robot_names]
    width = max(len("log"), *(len(a) for a, _ in rows))
    lines = [f"joint names mapped ({why}):", f"  {'log':<{width}}  robot"]
    lines += [f"  {a:<{width}}  {b}" for a, b in rows]
    return lines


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

    t = _real(t, "t", where).reshape(-1)
    k = t.size
    q = _real(q, "q", where)
    tau = _real(tau, "tau", where)
    if q.ndim != 2 or q.shape[0] != k:
        raise LogError(f"{where}q must have shape ({k}, N), got {q.shape}")
    if tau.shape != q.shape:
        raise LogError(
            f"{where}tau must have the shape of q {q.shape}, got {tau.shape}"
        )
    arrays = {"t": t[:, None], "q": q, "tau": tau}
    if v is not None:
        v = _real(v, "v", where)
        if v.shape != q.shape:
            raise LogError(
                f"{where}v must have the shape of q {q.shape}, got {v.shape}"
            )
        arrays["v"] = v
    if x is not None:
        x = _real(x, "x", where)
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


# ---- NPZ ---------------------------------------------------------------------


_NPZ_KEYS = ("t", "q", "tau", "v", "x", "joint_names")


@contextlib.contextmanager
def _naming(path: Path):
    """Re-raises a LogError of clean_rows / JointLog with the full path in front."""
    try:
        yield
    except LogError as err:
        text = str(err).removeprefix(f"{path.name}: ")
        raise LogError(f"{path}: {text}") from None


def read_npz(path: str | Path) -> JointLog:
    """Reads keys t, q, tau (required), v, joint_names, x (optional).

    Raises:
        LogError: naming the file (and the key): not an NPZ archive (empty, text,
            a lone .npy), truncated or corrupt, an object (pickled), complex or
            text array, missing keys.
    """
    path = Path(path)
    try:
        with path.open("rb") as f:
            magic = f.read(4)
    except OSError as err:
        raise LogError(f"{path}: cannot read ({err.strerror or err})") from err
    if not magic:
        raise LogError(f"{path}: empty file (0 bytes), not an NPZ archive")
    if magic[:2] != b"PK":
        what = "a single .npy array" if magic == b"\x93NUM" else f"it starts {magic!r}"
        raise LogError(
            f"{path}: not an NPZ archive (a zip of .npy arrays; {what}); "
            "use np.savez with keys t, q, tau"
        )
    try:
        data = np.load(path, allow_pickle=False)
    except Exception as err:  # zipfile, zlib and numpy raise their own types
        raise LogError(
            f"{path}: not a readable NPZ archive, truncated or corrupt "
            f"({type(err).__name__}: {err})"
        ) from err
    get = {}
    with data:
        missing = [key for key in ("t", "q", "tau") if key not in data.files]
        if missing:
            raise LogError(
                f"{path}: missing keys {missing} (has {sorted(data.files)}; "
                "needs t, q, tau, optional v, joint_names)"
            )
        for key in _NPZ_KEYS:
            if key not in data.files:
                continue
            try:
                get[key] = data[key]
            except ValueError as err:
                if "Object arrays" in str(err) or "pickle" in str(err):
                    raise LogError(
                        f"{path}: key '{key}' is an object (pickled) array, which "
                        "drakeft does not load; save numbers (and names as strings)"
                    ) from err
                raise LogError(f"{path}: key '{key}' cannot be read ({err})") from err
            except Exception as err:  # a damaged member: BadZipFile, zlib.error, ...
                raise LogError(
                    f"{path}: key '{key}' is truncated or corrupt "
                    f"({type(err).__name__}: {err})"
                ) from err
    where = f"{path}: key "
    for key in ("t", "q", "tau", "v", "x"):
        if key in get:
            get[key] = _real(get[key], f"'{key}'", where)
    names = ()
    if "joint_names" in get:
        arr = get["joint_names"]
        if arr.dtype.kind not in "US":
            raise LogError(
                f"{path}: key 'joint_names' holds {arr.dtype} data, not strings"
            )
        names = tuple(str(s) for s in arr.reshape(-1))
    with _naming(path):
        return clean_rows(
            get["t"],
            get["q"],
            get["tau"],
            v=get.get("v"),
            x=get.get("x"),
            joint_names=names,
            source=path.name,
            row_name=lambda i: f"t[{i}]",
        )


def write_npz(log: JointLog, path: str | Path) -> None:
    """Writes ``log`` with the keys read_npz reads."""
    data = dict(t=log.t, q=log.q, tau=log.tau, joint_names=np.array(log.joint_names))
    if log.v is not None:
        data["v"] = log.v
    if log.x is not None:
        data["x"] = log.x
    np.savez(path, **data)


# ---- CSV ---------------------------------------------------------------------


@dataclasses.dataclass
class CsvColumns:
    """Which CSV columns hold what, for CSV files without drakeft's header.

    A YAML file with these keys (read_csv's ``columns``). Example::

        t: stamp_ns
        time_scale: 1e-9
        joint_names: [j1, j2]
        q: [pos1, pos2]
        v: [vel1, vel2]
        tau: [eff1, eff2]

    Attributes:
        t: the time column.
        time_scale: seconds per unit of the time column (1e-9 for nanoseconds).
        joint_names: the joint names, in the order of the lists below.
        q: the position column of each joint.
        v: the velocity column of each joint (empty: no velocities).
        tau: the torque column of each joint.
    """

    t: str = "t"
    time_scale: float = 1.0
    joint_names: list[str] = dataclasses.field(default_factory=list)
    q: list[str] = dataclasses.field(default_factory=list)
    v: list[str] = dataclasses.field(default_factory=list)
    tau: list[str] = dataclasses.field(default_factory=list)


def _load_columns(mapping: str | Path | CsvColumns | None) -> CsvColumns | None:
    if mapping is None or isinstance(mapping, CsvColumns):
        return mapping
    import yaml
    from pydrake.common.yaml import yaml_load

    path = Path(mapping)
    if not path.is_file():
        raise LogError(f"{path}: column-mapping file not found")
    try:
        data = yaml_load(filename=str(path))
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        at = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise LogError(
            f"{path}: bad column mapping: invalid YAML{at} ({problem})"
        ) from err
    except UnicodeDecodeError as err:
        raise LogError(
            f"{path}: bad column mapping: not UTF-8 text (byte "
            f"0x{err.object[err.start]:02x} at offset {err.start})"
        ) from err
    except (RuntimeError, OSError) as err:
        raise LogError(f"{path}: bad column mapping: {err}") from err
    fields = {f.name for f in dataclasses.fields(CsvColumns)}
    if not isinstance(data, dict) or set(data) - fields:
        unknown = sorted(set(data) - fields) if isinstance(data, dict) else data
        raise LogError(
            f"{path}: bad column mapping: unknown keys {unknown} (use {sorted(fields)})"
        )
    for key in ("joint_names", "q", "v", "tau"):
        value = data.get(key, [])
        if not isinstance(value, list) or not all(
            isinstance(x, (str, int, float)) for x in value
        ):
            raise LogError(
                f"{path}: bad column mapping: '{key}' must be a list of column "
                f"names, got {value!r}"
            )
    if not isinstance(data.get("t", "t"), (str, int, float)):
        raise LogError(
            f"{path}: bad column mapping: 't' must be a column name, got {data['t']!r}"
        )
    try:
        time_scale = float(data.get("time_scale", 1.0))
    except (TypeError, ValueError):
        time_scale = np.nan
    if not (np.isfinite(time_scale) and time_scale > 0.0):
        raise LogError(
            f"{path}: bad column mapping: 'time_scale' must be a number > 0 (seconds "
            f"per unit of t), got {data.get('time_scale')!r}"
        )
    return CsvColumns(
        t=str(data.get("t", "t")),
        time_scale=time_scale,
        joint_names=[str(x) for x in data.get("joint_names", [])],
        q=[str(x) for x in data.get("q", [])],
        v=[str(x) for x in data.get("v", [])],
        tau=[str(x) for x in data.get("tau", [])],
    )


def _csv_rows(path: Path) -> tuple[list[str], list[tuple[int, list[str]]]]:
    """(header, [(line number, cells), ...]) of a UTF-8 CSV file (a byte-order
    mark skipped, blank lines left out); LogError naming the file otherwise."""
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise LogError(f"{path}: cannot read ({err.strerror or err})") from err
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        line = raw[: err.start].count(b"\n") + 1
        raise LogError(
            f"{path}: not UTF-8 text (byte 0x{raw[err.start]:02x} on line {line}); "
            "save the CSV as UTF-8"
        ) from None
    reader = csv.reader(io.StringIO(text, newline=""))
    rows = []
    try:
        for cells in reader:
            if cells:
                rows.append((reader.line_num, cells))
    except csv.Error as err:
        limit = csv.field_size_limit()
        what = (
            f"a cell longer than {limit} characters"
            if "field larger" in str(err)
            else str(err)
        )
        raise LogError(
            f"{path}: line {reader.line_num}: {what}; not a CSV log?"
        ) from None
    if not rows:
        raise LogError(f"{path}: empty CSV file")
    header = [h.strip() for h in rows[0][1]]
    return header, rows[1:]


def read_csv(path: str | Path, columns: str | Path | CsvColumns | None = None):
    """Reads a CSV log; see the module docstring for the header or ``columns``.

    Rows whose cell count differs from the header's are removed and counted
    (never read shifted), like rows with a cell that is not a number.
    """
    path = Path(path)
    cols = _load_columns(columns)
    header, rows = _csv_rows(path)
    index = {h: i for i, h in enumerate(header)}
    if cols is None:
        names = [h[2:] for h in header if h.startswith("q_")]
        if "t" not in index or not names:
            raise LogError(
                f"{path}: missing columns: needs a header 't, q_<joint>..., "
                f"tau_<joint>...' (or a column-mapping YAML), got {header[:6]}"
            )
        has_v = any(h.startswith("v_") for h in header)
        cols = CsvColumns(
            t="t",
            joint_names=names,
            q=[f"q_{j}" for j in names],
            v=[f"v_{j}" for j in names] if has_v else [],
            tau=[f"tau_{j}" for j in names],
        )
    n = len(cols.q)
    if n == 0 or len(cols.tau) != n or (cols.v and len(cols.v) != n):
        raise LogError(
            f"{path}: the mapping needs as many q, tau (and v) columns, got "
            f"{len(cols.q)}, {len(cols.tau)}, {len(cols.v)}"
        )
    if cols.joint_names and len(cols.joint_names) != n:
        raise LogError(f"{path}: {len(cols.joint_names)} joint names for {n} joints")
    wanted = [cols.t, *cols.q, *cols.v, *cols.tau]
    missing = [c for c in wanted if c not in index]
    if missing:
        raise LogError(f"{path}: missing columns {missing}")
    twice = sorted({h for h in header if header.count(h) > 1 and h in wanted})
    if twice:
        raise LogError(f"{path}: columns {twice} appear more than once in the header")

    def number(s: str) -> float:
        try:
            return float(s)
        except ValueError:
            return np.nan  # empty or garbled cells: the row is removed and counted

    width = len(header)
    wrong = [(line, len(r)) for line, r in rows if len(r) != width]
    rows = [(line, r) for line, r in rows if len(r) == width]
    if not rows:
        raise LogError(
            f"{path}: no data rows"
            + (f" with the header's {width} cells" if wrong else "")
        )
    take = [index[c] for c in wanted]
    data = np.array([[number(r[i]) for i in take] for _, r in rows], dtype=float)
    lines = [line for line, _ in rows]
    t = data[:, 0] * float(cols.time_scale)
    q = data[:, 1 : 1 + n]
    v = data[:, 1 + n : 1 + 2 * n] if cols.v else None
    tau = data[:, -n:]
    issues = []
    if wrong:
        line, cells = wrong[0]
        issues.append(
            f"removed {len(wrong)} rows whose cell count differs from the header's "
            f"{width} (first: line {line}, {cells} cells; a decimal comma?)"
        )
    with _naming(path):
        return clean_rows(
            t,
            q,
            tau,
            v=v,
            joint_names=cols.joint_names,
            source=path.name,
            removed_rows=len(wrong),
            issues=issues,
            row_name=lambda i: f"line {lines[i]}",
        )


def write_csv(log: JointLog, path: str | Path) -> None:
    """Writes ``log`` with drakeft's header (``t, q_<j>..., v_<j>..., tau_<j>...``)."""
    names = log.joint_names
    header = ["t"] + [f"q_{j}" for j in names]
    blocks = [log.t[:, None], log.q]
    if log.v is not None:
        header += [f"v_{j}" for j in names]
        blocks.append(log.v)
    header += [f"tau_{j}" for j in names]
    blocks.append(log.tau)
    np.savetxt(
        path,
        np.hstack(blocks),
        delimiter=",",
        header=",".join(header),
        comments="",
        fmt="%.17g",
    )


# ---- ROS bags ----------------------------------------------------------------

_JOINT_STATE = ("sensor_msgs/msg/JointState", "sensor_msgs/JointState")


def _rosbags():
    try:
        import rosbags  # noqa: F401
    except ImportError as err:
        raise LogError(
            "reading ROS bags needs the 'rosbags' package: pip install drakeft[logs]"
        ) from err


def read_bag(
    path: str | Path, topic: str | None = None, joint_names: Sequence[str] = ()
) -> JointLog:
    """Reads sensor_msgs/JointState messages of a ROS 1 or ROS 2 bag.

    Args:
        path: a ROS 1 ``.bag``, a ROS 2 bag folder, or its ``.db3`` / ``.mcap``.
        topic: the JointState topic; default: the bag's only JointState topic.
        joint_names: the joints to read, in this order; default (or if the
            first message lacks one of them, e.g. names that differ by a
            prefix): those of the first message. Messages that lack one of
            them, or whose position or effort has the wrong length, are removed
            and counted.
    """
    _rosbags()
    from rosbags.highlevel import AnyReader

    path = Path(path)
    bag = path
    if path.is_file() and path.suffix in (".db3", ".mcap"):
        bag = path.parent  # rosbags opens the folder with metadata.yaml
        if not (bag / "metadata.yaml").is_file():
            raise LogError(f"{path}: a ROS 2 bag file without metadata.yaml beside")
    try:
        reader = AnyReader([bag])
        reader.open()
    except Exception as err:  # rosbags raises its own types per format
        raise LogError(f"{path}: not a readable ROS bag ({err})") from err
    try:
        states = [c for c in reader.connections if c.msgtype in _JOINT_STATE]
        if topic is not None:
            states = [c for c in states if c.topic == topic]
        topics = sorted({c.topic for c in states})
        if len(topics) != 1:
            have = sorted({(c.topic, c.msgtype) for c in reader.connections})
            raise LogError(
                f"{path}: needs exactly one sensor_msgs/JointState topic"
                f"{'' if topic is None else f' named {topic}'}, found {topics} "
                f"among {have}"
            )
        t, q, v, tau = [], [], [], []
        names = tuple(joint_names)
        bad = 0
        no_velocity = 0
        for conn, stamp, raw in reader.messages(connections=states):
            msg = reader.deserialize(raw, conn.msgtype)
            msg_names = list(msg.name)
            if not names or (not t and not bad and not set(names) <= set(msg_names)):
                # the first message lacks a requested joint: read its joints
                # (map_joint_names then maps or refuses them, naming both sets)
                names = tuple(msg_names)
            try:
                cols = [msg_names.index(j) for j in names]
            except ValueError:
                bad += 1
                continue
            pos = np.asarray(msg.position, dtype=float)
            eff = np.asarray(msg.effort, dtype=float)
            vel = np.asarray(msg.velocity, dtype=float)
            if pos.size != len(msg_names) or eff.size != len(msg_names):
                bad += 1
                continue
            h = msg.header.stamp
            s = h.sec + 1e-9 * h.nanosec
            t.append(s if s > 0.0 else 1e-9 * stamp)
            q.append(pos[cols])
            tau.append(eff[cols])
            if vel.size == len(msg_names):
                v.append(vel[cols])
            else:
                v.append(np.full(len(cols), np.nan))
                no_velocity += 1
    finally:
        reader.close()
    if not t:
        raise LogError(f"{path}: no usable JointState messages on {topics[0]}")
    issues = []
    if bad:
        issues.append(
            f"removed {bad} messages without all joints {list(names)} or with "
            "position/effort of the wrong length"
        )
    velocity = np.array(v)
    if no_velocity == len(t):
        velocity = None  # no velocities recorded at all: not an error
    elif no_velocity:
        issues.append(f"{no_velocity} messages had no velocity (their rows removed)")
    return clean_rows(
        np.array(t),
        np.array(q),
        np.array(tau),
        v=velocity,
        joint_names=names,
        source=path.name,
        removed_rows=bad,
        issues=issues,
    )


def write_bag(
    log: JointLog,
    path: str | Path,
    topic: str = "/joint_states",
    storage: str = "sqlite3",
) -> None:
    """Writes ``log`` as sensor_msgs/JointState messages.

    Args:
        path: a new ROS 2 bag folder (storage "sqlite3" or "mcap") or, with
            storage "ros1", a new ``.bag`` file.
        topic: the topic name.
        storage: "sqlite3", "mcap" or "ros1".
    """
    _rosbags()
    from rosbags.typesys import Stores, get_typestore

    if storage not in ("sqlite3", "mcap", "ros1"):
        raise LogError(f"storage must be sqlite3, mcap or ros1, got {storage!r}")
    store = get_typestore(Stores.ROS1_NOETIC if storage == "ros1" else Stores.LATEST)
    JointState = store.types["sensor_msgs/msg/JointState"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    msgtype = "sensor_msgs/msg/JointState"
    if storage == "ros1":
        from rosbags.rosbag1 import Writer

        writer = Writer(Path(path))
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer

        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        writer = Writer(Path(path), version=9, storage_plugin=plugin)
    empty = np.zeros(0)
    with writer:
        conn = writer.add_connection(topic, msgtype, typestore=store)
        for k in range(log.num_samples):
            ns = int(round(log.t[k] * 1e9))
            header_args = dict(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9))
            header_args["frame_id"] = ""
            if storage == "ros1":
                header_args["seq"] = k
            msg = JointState(
                header=Header(**header_args),
                name=list(log.joint_names),
                position=log.q[k].copy(),
                velocity=empty if log.v is None else log.v[k].copy(),
                effort=log.tau[k].copy(),
            )
            data = (
                store.serialize_ros1(msg, msgtype)
                if storage == "ros1"
                else store.serialize_cdr(msg, msgtype)
            )
            writer.write(conn, ns, data)


# ---- dispatch ----------------------------------------------------------------


def _format_of(path: Path) -> str:
    if path.is_dir() or path.suffix in (".bag", ".db3", ".mcap"):
        return "bag"
    if path.suffix == ".npz":
        return "npz"
    if path.suffix == ".csv":
        return "csv"
    raise LogError(
        f"{path}: unknown log format '{path.suffix}' (use --format with one of "
        f"{', '.join(LOG_FORMATS)}: .npz, .csv, .bag/.db3/.mcap or a ROS 2 bag folder)"
    )


def read_log(
    path: str | Path,
    format: str | None = None,
    *,
    columns: str | Path | CsvColumns | None = None,
    topic: str | None = None,
    joint_names: Sequence[str] = (),
) -> JointLog:
    """Reads a log in any supported format (``format`` None: from the suffix).

    Args:
        columns: a CSV column mapping (CsvColumns or its YAML file).
        topic: the JointState topic of a bag.
        joint_names: for bags, the joints to read (default: the first message's).

    Raises:
        LogError (a ValueError): a missing file, an unknown format, missing
            columns or keys, no usable rows; the message names the problem.
    """
    path = Path(path)
    if not path.exists():
        raise LogError(f"{path}: no such file")
    if format is None:
        format = _format_of(path)
    if format not in LOG_FORMATS:
        raise LogError(f"unknown log format {format!r}; use one of {LOG_FORMATS}")
    if format == "npz":
        return read_npz(path)
    if format == "csv":
        return read_csv(path, columns)
    return read_bag(path, topic=topic, joint_names=joint_names)
