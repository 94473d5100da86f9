"""The FT run's settings under the first layout's flat names
(:func:`flat_settings`), for scripts that drive the blocks themselves.

Layer: builders.
"""

from __future__ import annotations

import dataclasses

from drakeft.experiments.dynamic.config import (
    AdaptiveFiniteTime,
    DynamicExperimentConfig,
    DynamicFiniteTime,
)
from drakeft.experiments.dynamic.gains import resolve_gains, robot_of


@dataclasses.dataclass(frozen=True)
class FlatSettings:
    """The FT run's settings under the first layout's flat names, resolved for
    the config's robot (for scripts that drive the blocks themselves).

    Attributes: K1, K2 (N), adaptation_gain, lambda_, robust_term,
    boundary_layer, leakage, discretization, forgetting, initial_information,
    estimator_time_step, time_step; see the tagged configs.
    """

    K1: list
    K2: list
    adaptation_gain: float
    lambda_: float
    robust_term: str
    boundary_layer: float
    leakage: str
    discretization: str
    forgetting: float
    initial_information: float
    estimator_time_step: float
    time_step: float


def flat_settings(config: DynamicExperimentConfig) -> FlatSettings:
    """The FT settings of ``config`` (its FT controller and FT estimator, or
    their defaults when it runs others), with the gains resolved."""
    c = config.controller
    ft_config = (
        config
        if isinstance(c, AdaptiveFiniteTime)
        else dataclasses.replace(config, controller=AdaptiveFiniteTime())
    )
    from drakeft.experiments.dynamic.auto import resolve_auto_settings

    gains = resolve_gains(ft_config, robot_of(config))
    ft = ft_config.controller
    if not isinstance(config.estimator, DynamicFiniteTime):
        config = dataclasses.replace(config, estimator=DynamicFiniteTime())
    e = resolve_auto_settings(config)[0].estimator
    return FlatSettings(
        K1=gains.K1.tolist(),
        K2=gains.K2.tolist(),
        adaptation_gain=gains.adaptation_gain,
        lambda_=config.lambda_,
        robust_term=ft.robust_term,
        boundary_layer=ft.boundary_layer,
        leakage=ft.leakage,
        discretization=ft.discretization,
        forgetting=e.forgetting,
        initial_information=e.initial_information,
        estimator_time_step=e.time_step,
        time_step=config.time_step,
    )
