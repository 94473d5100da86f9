"""What a drive can run: :func:`check_drivable` (DriveError otherwise), the
gravity modes and the watchdog default of :class:`drakeft.drive.loop.Drive`.

Layer: builders (no diagram here).
"""

from __future__ import annotations

import math

from drakeft.drive.protocol import protocol_for_robot

__all__ = [
    "DEFAULT_WATCHDOG_PERIODS",
    "DriveError",
    "GRAVITY_MODES",
    "check_drivable",
]

#: Watchdog default: this many status periods without an accepted status.
DEFAULT_WATCHDOG_PERIODS = 10
#: Who compensates gravity: "robot" (libfranka adds it; drakeft subtracts its
#: model's g(q) from the command) or "command" (the command carries it; for a
#: driver run with --remove_gravity_compensation).
GRAVITY_MODES = ("robot", "command")


class DriveError(ValueError):
    """Bad input for a drive (one line; exit 2; nothing was commanded)."""


def check_drivable(config, protocol=None) -> None:
    """Raises DriveError for a config the drive cannot run: a robot no driver
    protocol drives (``protocol``: the one chosen for it, default by the
    robot's name), a control period other than the driver's, or a block that
    reads the plant's exact acceleration."""
    from drakeft.experiments.dynamic.config import (
        Composite,
        DynamicFiniteTime,
        OnlineEstimator,
        resolved_regressor,
    )

    name = config.robot.name
    if protocol is None:
        try:
            protocol = protocol_for_robot(name)
        except KeyError as e:
            raise DriveError(e.args[0]) from None
    if not math.isclose(config.time_step, protocol.period, rel_tol=1e-9):
        raise DriveError(
            f"time_step {config.time_step:g} s: the {protocol.name} driver's status "
            f"period is {protocol.period:g} s; set time_step: {protocol.period:g}"
        )
    e, c = config.estimator, config.controller
    needs = None
    if isinstance(e, DynamicFiniteTime) and resolved_regressor(config) != "filtered":
        needs = f"estimator.regressor {resolved_regressor(config)!r}"
    elif isinstance(e, OnlineEstimator) and e.regressor != "filtered":
        needs = f"estimator.regressor {e.regressor!r}"
    elif isinstance(c, Composite) and c.regressor != "filtered":
        needs = f"controller.regressor {c.regressor!r}"
    if needs:
        raise DriveError(
            f"{needs} reads the plant's exact acceleration, which a robot does not "
            "report; use regressor: filtered"
        )
