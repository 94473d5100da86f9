"""The typed log: :class:`JointLog` (K samples of an N-joint arm), LogError
and the real-number check of its arrays.

Layer: numerics (no pydrake).
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Sequence
from pathlib import Path

import numpy as np


class LogError(ValueError):
    """A log that cannot be read as asked; the message names the problem."""


def real_array(a, name: str, where: str = "") -> np.ndarray:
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
        t = np.ascontiguousarray(real_array(self.t, "t"))
        q = np.ascontiguousarray(real_array(self.q, "q"))
        tau = np.ascontiguousarray(real_array(self.tau, "tau"))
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
            v = np.ascontiguousarray(real_array(self.v, "v"))
            if v.shape != (k, n):
                raise LogError(f"v must have shape ({k}, {n}), got {v.shape}")
            object.__setattr__(self, "v", v)
        if self.x is not None:
            x = np.ascontiguousarray(real_array(self.x, "x"))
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


@contextlib.contextmanager
def naming_file(path: Path):
    """Re-raises a LogError of clean_rows / JointLog with the full path in front."""
    try:
        yield
    except LogError as err:
        text = str(err).removeprefix(f"{path.name}: ")
        raise LogError(f"{path}: {text}") from None
