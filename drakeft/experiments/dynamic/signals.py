"""What a dynamic run declares about its signals: joint friction, and whether
the run is in the ideal world (which chooses the estimator's measurement model).

Layer: builders (plain dataclasses).
"""

import dataclasses
from dataclasses import field

from drakeft.experiments.dynamic.estimators import DynamicFiniteTime

__all__ = ["FrictionConfig", "real_signals", "resolved_regressor"]


@dataclasses.dataclass
class FrictionConfig:
    """Joint friction, in the plant and in the model (issue 11).

    Plant: viscous = Drake joint damping (-f_v v), Coulomb = the CoulombFriction
    block on the actuation path (-f_c tanh(v / v_s)). Model: DynamicRegressor
    columns for each term that is on (any entry > 0), with the same tanh.

    Attributes:
        viscous: f_v per joint (N m s/rad), N values or empty (off).
        coulomb: f_c per joint (N m), N values or empty (off).
        coulomb_velocity: v_s of the smoothing (rad/s), > 0.
    """

    viscous: list[float] = field(default_factory=list)
    coulomb: list[float] = field(default_factory=list)
    coulomb_velocity: float = 0.05


def real_signals(config) -> bool:
    """True when ``config`` models friction, armature or non-ideal sensors."""
    f = config.friction
    return bool(
        any(x > 0 for x in f.viscous)
        or any(x > 0 for x in f.coulomb)
        or any(x > 0 for x in config.armature)
        or not config.sensors.is_ideal()
    )


def resolved_regressor(config) -> str:
    """The estimator's measurement model: ``estimator.regressor``, or for ""
    "fused" (the paper's exact acceleration) in the ideal world and
    "filtered" (acceleration-free) when ``real_signals(config)``."""
    e = config.estimator
    if not isinstance(e, DynamicFiniteTime):
        return ""
    if e.regressor:
        return e.regressor
    return "filtered" if real_signals(config) else "fused"
