"""The guards between drakeft's law and a real arm, as plain classes.

- :class:`StampFilter`: accepts a status only if its robot stamp is newer than
  the last accepted one; counts the stale (repeated or older) stamps and the
  periods missing between accepted ones (dropped).
- :class:`TorqueShaper`: clips the torque to the effort limits and limits its
  rate of change (N m/s), in that order, so the result is within both.
- :class:`LimitGuard`: a joint outside its position range or above its velocity
  limit stops the drive.
- :class:`Watchdog`: no accepted status within ``timeout`` stops the drive.

Layer: numerics (no Drake).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "FixedVector",
    "LimitGuard",
    "StampFilter",
    "TorqueShaper",
    "Watchdog",
    "divergence",
]


class StampFilter:
    """Orders status messages by the robot's stamp (us).

    Args:
        period_us: the driver's status period (us), for the dropped count.
    """

    def __init__(self, period_us: int):
        if period_us <= 0:
            raise ValueError(f"period_us must be > 0, got {period_us}")
        self.period_us = int(period_us)
        self.last: int | None = None
        self.stale = 0
        self.dropped = 0

    def accept(self, stamp_us: int) -> bool:
        """True for a new stamp; False (and counted) for a stale one."""
        if self.last is not None:
            if stamp_us <= self.last:
                self.stale += 1
                return False
            missing = round((stamp_us - self.last) / self.period_us) - 1
            if missing > 0:
                self.dropped += missing
        self.last = int(stamp_us)
        return True


class TorqueShaper:
    """tau -> clip(tau, +-effort), then |tau - tau_prev| <= rate h per joint.

    Args:
        effort_limit: (N,) N m, > 0.
        rate_limit: N m/s per joint, > 0 (inf: no rate limit).
        time_step: the command period h (s).
    """

    def __init__(self, effort_limit, rate_limit: float, time_step: float):
        self.effort = np.array(effort_limit, dtype=float)  # a copy: the model is shared
        if not np.all(self.effort > 0):
            raise ValueError(f"effort limits must be > 0, got {self.effort}")
        if not rate_limit > 0:
            raise ValueError(f"rate_limit must be > 0, got {rate_limit}")
        self.max_step = float(rate_limit) * float(time_step)
        self.previous = np.zeros_like(self.effort)
        self.clipped = 0
        self.rate_limited = 0

    def reset(self, torque) -> None:
        self.previous[:] = torque

    def __call__(self, tau) -> np.ndarray:
        effort = self.effort
        out = np.array(tau, dtype=float)
        if (np.abs(tau) > effort).any():
            out = np.clip(tau, -effort, effort)
            self.clipped += 1
        if math.isfinite(self.max_step):
            step = out - self.previous
            if np.abs(step).max() > self.max_step:
                step = np.clip(step, -self.max_step, self.max_step)
                self.rate_limited += 1
                out = np.clip(self.previous + step, -effort, effort)
        self.previous[:] = out
        return out


class LimitGuard:
    """Position range and velocity limit check.

    Args:
        lower, upper: joint ranges (rad); velocity: |v| limits (rad/s).
    """

    def __init__(self, lower, upper, velocity):
        self.lower = np.array(lower, float)  # copies: the model is shared
        self.upper = np.array(upper, float)
        self.velocity = np.array(velocity, float)

    def check(self, q, v) -> str | None:
        """None, or one line naming the first joint out of its limits (a NaN
        is outside)."""
        # On Python floats: on 7 joints one pass over lists costs a third of
        # six numpy calls (the limits are read each time: they may be edited).
        for x, y, lo, up, vmax in zip(
            q.tolist(),
            v.tolist(),
            self.lower.tolist(),
            self.upper.tolist(),
            self.velocity.tolist(),
            strict=True,
        ):
            if not (lo <= x <= up and abs(y) <= vmax):
                break
        else:
            return None
        for i in range(self.lower.size):
            if not self.lower[i] <= q[i] <= self.upper[i]:
                return (
                    f"joint {i + 1} position {q[i]:.4g} rad outside "
                    f"[{self.lower[i]:.4g}, {self.upper[i]:.4g}]"
                )
            if not abs(v[i]) <= self.velocity[i]:
                return (
                    f"joint {i + 1} velocity {v[i]:.4g} rad/s above its limit "
                    f"{self.velocity[i]:.4g}"
                )
        return None


class Watchdog:
    """Expires when ``feed`` was not called within ``timeout`` (s) of ``now``."""

    def __init__(self, timeout: float):
        if not (timeout > 0 and math.isfinite(timeout)):
            raise ValueError(f"watchdog timeout must be finite and > 0: {timeout}")
        self.timeout = float(timeout)
        self.last: float | None = None

    def feed(self, now: float) -> None:
        self.last = now

    def expired(self, now: float) -> bool:
        return self.last is not None and now - self.last > self.timeout


class FixedVector:
    """A fixed vector input whose value is set in place each step (the cache
    is told through GetMutableData, as FixValue would, without reallocating)."""

    def __init__(self, port, context, size: int):
        self._fixed = port.FixValue(context, np.zeros(size))

    def SetFromVector(self, value) -> None:
        self._fixed.GetMutableData().get_mutable_value().SetFromVector(value)


def divergence(q, v, qd, raw, tracking: float, torque: np.ndarray) -> str | None:
    """drakeft run's divergence checks (drakeft.experiments.dynamic.run) on one
    status: finite state and torque, |q - q_d| <= ``tracking`` (rad) and
    |tau| <= ``torque`` (N m, per joint); None, or what failed."""
    # One pass over Python floats (a NaN or an inf fails a comparison);
    # only a failing status takes the numpy path that names what.
    for x, d, y, r, limit in zip(
        q.tolist(), qd.tolist(), v.tolist(), raw.tolist(), torque.tolist(), strict=True
    ):
        if not (abs(x - d) <= tracking and abs(r) <= limit and abs(y) < math.inf):
            break
    else:
        return None
    if not math.isfinite(q.sum() + v.sum() + raw.sum()):
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            return "measured state is not finite"
        return "commanded torque is not finite"
    err = np.abs(q - qd)
    if err.max() > tracking:
        i = int(np.argmax(err))
        return f"|q - q_d|_{i + 1} = {err[i]:.3g} rad > {tracking:.3g} rad"
    if (np.abs(raw) > torque).any():
        i = int(np.argmax(np.abs(raw) / torque))
        return f"|tau_{i + 1}| = {abs(raw[i]):.3g} N m > {torque[i]:.3g} N m"
    return None
