"""The checks and clean-up of a log before ``identify`` works on it: joint
names mapped, stamps in seconds, rows out of the robot's range removed,
magnitudes and the cut-off checked.

Layer: identification.
"""

from __future__ import annotations

import math

import numpy as np

from drakeft.identification.model import IdentificationModel
from drakeft.identification.smoothing import nyquist_hz
from drakeft.logs import (
    JointLog,
    LogError,
    check_time_unit,
    map_joint_names,
    remove_out_of_range,
)

__all__ = [
    "MAX_MAGNITUDE",
    "MIN_DURATION",
    "check_cutoff",
    "check_magnitude",
    "prepare_log",
]

#: Shortest log identify accepts (s).
MIN_DURATION = 1.0


#: Largest |q|, |v|, |tau| identify works with: their squares stay finite.
MAX_MAGNITUDE = 1e100


def check_magnitude(log: JointLog) -> None:
    """LogError for a sample too large to fit (a joint without the limit that
    remove_out_of_range would have removed it by), before any overflow."""
    for name, a in (("q", log.q), ("v", log.v), ("tau", log.tau)):
        if a is None:
            continue
        big = np.abs(a) > MAX_MAGNITUDE
        if big.any():
            i, j = (int(x[0]) for x in np.nonzero(big))
            raise LogError(
                f"{log.source or 'log'}: {name} of {log.joint_names[j]} is "
                f"{a[i, j]:.3g} at t = {log.t[i]:.9g} ({int(big.any(axis=1).sum())} "
                f"rows above {MAX_MAGNITUDE:g}): too large to identify from, and "
                "the robot has no limit to remove such rows by"
            )


def prepare_log(log: JointLog, model: IdentificationModel, joint_names=None):
    """The log as identify uses it: joint names mapped to the robot's
    (drakeft.logs.map_joint_names), stamps checked to be seconds, rows out of
    the robot's range removed, magnitudes checked. LogError otherwise."""
    log, _ = map_joint_names(log, model.joint_names, joint_names, robot=model.name)
    check_time_unit(log)
    robot = model.robot
    log = remove_out_of_range(
        log,
        robot.position_lower,
        robot.position_upper,
        robot.velocity_limit,
        robot.effort_limit,
    )
    check_magnitude(log)
    return log


def check_cutoff(log: JointLog, cutoff: float) -> None:
    """LogError unless 0 < cutoff (Hz) < the log's Nyquist frequency."""
    nyquist = nyquist_hz(log.t)
    cutoff = float(cutoff)
    if not (math.isfinite(cutoff) and 0.0 < cutoff < nyquist):
        raise LogError(
            f"{log.source or 'log'}: --cutoff {cutoff:g} Hz: must be above 0 and "
            f"below the log's Nyquist frequency {nyquist:.4g} Hz (median step "
            f"{0.5e3 / nyquist:.3g} ms)"
        )
