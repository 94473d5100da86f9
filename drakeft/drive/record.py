"""The drive's record: :class:`DriveLog` (one row per command), the NPZ log
(:func:`log_arrays`) and metrics.json (:func:`drive_metrics`) of a
:class:`drakeft.drive.loop.Drive`.

Layer: builders (plain arrays; no diagram here).
"""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["DriveLog", "drive_metrics", "log_arrays"]


@dataclasses.dataclass
class DriveLog:
    """The drive's rows: robot time, stamps, q, v, measured and commanded
    torque, q_d, latency; the estimate every log period."""

    t: list = dataclasses.field(default_factory=list)
    stamp: list = dataclasses.field(default_factory=list)
    q: list = dataclasses.field(default_factory=list)
    v: list = dataclasses.field(default_factory=list)
    tau: list = dataclasses.field(default_factory=list)
    tau_cmd: list = dataclasses.field(default_factory=list)
    q_d: list = dataclasses.field(default_factory=list)
    latency: list = dataclasses.field(default_factory=list)
    age_us: list = dataclasses.field(default_factory=list)
    t_estimate: list = dataclasses.field(default_factory=list)
    estimate: list = dataclasses.field(default_factory=list)


def log_arrays(drive) -> dict:
    """The NPZ log: t (robot time, s), q, v, tau (measured), tau_cmd
    (commanded, gravity included), q_d, stamp_us, latency_s, t_estimate,
    estimate, joint_names (``drakeft identify`` reads t, q, v, tau)."""
    n = drive.num_joints
    lg = drive.log

    def arr(x, width):
        return np.array(x, float).reshape(-1, width) if width else np.array(x)

    out = dict(
        t=np.array(lg.t, float),
        q=arr(lg.q, n),
        v=arr(lg.v, n),
        tau=arr(lg.tau, n),
        tau_cmd=arr(lg.tau_cmd, n),
        q_d=arr(lg.q_d, n),
        stamp_us=np.array(lg.stamp, np.int64),
        latency_s=np.array(lg.latency, float),
        status_age_us=np.array(lg.age_us, np.int64),
        joint_names=np.array(drive.robot.model.joint_names),
    )
    if drive.has_estimate:
        p = drive.phi_r.size
        out["t_estimate"] = np.array(lg.t_estimate, float)
        out["estimate"] = arr(lg.estimate, p)
    return out


def drive_metrics(drive) -> dict:
    """metrics.json of ``drive`` (a Drive that ran): latency, drops, stops,
    tracking and, with an estimator, the final estimate's errors."""
    lat = np.array(drive.log.latency, float) * 1e6
    if lat.size:
        latency = {
            "p50": float(np.percentile(lat, 50)),
            "p99": float(np.percentile(lat, 99)),
            "p999": float(np.percentile(lat, 99.9)),
            "max": float(lat.max()),
        }
        late = float(np.mean(lat > drive.period * 1e6))
    else:
        latency = {"p50": None, "p99": None, "p999": None, "max": None}
        late = None
    age = np.array(drive.log.age_us, float)
    # The status's age at the answer (wall clock - the driver's utime): only
    # meaningful when the driver stamps with this host's clock.
    if age.size and np.all(np.abs(age) < 1e7):
        status_age = {
            "p50": float(np.percentile(age, 50)),
            "p99": float(np.percentile(age, 99)),
            "p999": float(np.percentile(age, 99.9)),
            "max": float(age.max()),
            "late_fraction": float(np.mean(age > drive.period * 1e6)),
        }
    else:
        status_age = None
    m = {
        "latency_us": latency,
        "status_age_us": status_age,
        "late_fraction": late,
        "dropped": drive.stamps.dropped,
        "stale": drive.stamps.stale,
        "superseded": drive.superseded,
        "bad_messages": drive.bad_messages,
        "stopped_by": drive.stopped_by,
        "stop_reason": drive.stop_reason,
        "commands": drive.commands,
        "final_command": getattr(drive, "final_command", None),
        "statuses_received": drive.received,
        "torque_clipped": drive.shaper.clipped,
        "torque_rate_limited": drive.shaper.rate_limited,
        "robot": drive.robot.model.name,
        "protocol": drive.protocol.name,
        "gravity": drive.gravity,
        "auto_settings": getattr(drive, "auto_settings", {}),
        "duration_s": float(drive.log.t[-1]) if drive.log.t else 0.0,
        "gains": {
            "source": drive.gains.source,
            "K1": drive.gains.K1,
            "K2": drive.gains.K2,
            "adaptation_gain": drive.gains.adaptation_gain,
            "note": drive.gains.note,
        },
    }
    if drive.log.q:
        q = np.array(drive.log.q)
        qd = np.array(drive.log.q_d)
        t = np.array(drive.log.t)
        after = t >= min(drive.blend, t[-1] / 2)
        m["tracking_rmse_overall"] = float(
            np.sqrt(np.mean((q[after] - qd[after]) ** 2))
        )
    if drive.has_estimate and drive.started:
        qb = np.array(drive.estimate(), float)
        e = np.abs(qb - drive.phi_r)
        tol = np.maximum(0.01 * np.abs(drive.phi_r), 1e-4)
        m["final_rel_error"] = float(
            np.linalg.norm(qb - drive.phi_r) / np.linalg.norm(drive.phi_r)
        )
        m["num_outside_tolerance"] = int(np.sum(e > tol))
        m["num_base"] = int(drive.phi_r.size)
        m["final_estimate"] = qb
        if drive.terms.selection is not None:
            own = drive.stepper.estimator_estimate()
            m["estimator_final_rel_error"] = float(
                np.linalg.norm(own - drive.estimator_phi_r)
                / np.linalg.norm(drive.estimator_phi_r)
            )
    return m
