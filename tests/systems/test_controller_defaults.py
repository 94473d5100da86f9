"""The controllers' constructor defaults agree with the experiment config's
(issue 19, item 6): each user-facing field has one default. A constructor
argument either has the config field's default or none (it is required)."""

from __future__ import annotations

import dataclasses
import inspect

import pytest

from drakeft import online
from drakeft.experiments.dynamic import config as cfg
from drakeft.systems import controllers as blocks


def _config_default(cls, name):
    (field,) = [f for f in dataclasses.fields(cls) if f.name == name]
    if field.default is not dataclasses.MISSING:
        default = field.default
    else:
        default = field.default_factory()
    if default is None and cls is cfg.Composite and name in CHOSEN:
        # left out: chosen by composite_settings; the ideal world's choice is
        # the one default
        from drakeft.experiments.dynamic.composite_settings import (
            resolve_composite_settings,
        )

        config, _ = resolve_composite_settings(
            cfg.DynamicExperimentConfig(controller=cfg.Composite())
        )
        return getattr(config.controller, name)
    return default


#: Composite fields whose None is "chosen from the declared signals".
CHOSEN = ("forgetting", "filter_time_constant")


def _constructor_default(cls, name):
    return inspect.signature(cls.__init__).parameters[name].default


FT = cfg.AdaptiveFiniteTime
# (constructor argument, config dataclass, config field)
FT_FIELDS = [
    ("robust", FT, "robust_term"),
    ("boundary_layer", FT, "boundary_layer"),
    ("leakage", FT, "leakage"),
    ("discretization", FT, "discretization"),
    ("inertia_floor", FT, "inertia_floor"),
]
COMPOSITE_FIELDS = [
    ("forgetting", cfg.Composite, "forgetting"),
    ("initial_gain", cfg.Composite, "initial_gain"),
    ("max_trace", cfg.Composite, "max_trace"),
    ("prediction_weight", cfg.Composite, "prediction_weight"),
    ("boundary_layer", FT, "boundary_layer"),
]
BASELINE_FIELDS = [("boundary_layer", FT, "boundary_layer")]

CASES = (
    [(c, *f) for c in (online.AdaptiveFiniteTimeController,
                       blocks.AdaptiveFiniteTimeController) for f in FT_FIELDS]
    + [(c, *f) for c in (online.CompositeAdaptiveController,
                         blocks.CompositeAdaptiveController) for f in COMPOSITE_FIELDS]
    + [(c, *f) for c in (online.SlotineLiController, blocks.SlotineLiController,
                         online.Na2015Controller, blocks.Na2015Controller)
       for f in BASELINE_FIELDS]
)  # fmt: skip

# Gains that the config leaves to the robot (None) or gives per controller
# with no constructor default: they must stay required.
REQUIRED = [
    (online.AdaptiveFiniteTimeController, "adaptation_gain"),
    (blocks.AdaptiveFiniteTimeController, "adaptation_gain"),
    (online.SlotineLiController, "adaptation_gain"),
    (blocks.SlotineLiController, "adaptation_gain"),
    (online.Na2015Controller, "adaptation_gain"),
    (blocks.Na2015Controller, "adaptation_gain"),
    (online.Na2015Controller, "error_gain"),
    (blocks.Na2015Controller, "error_gain"),
]


@pytest.mark.parametrize(
    "cls, arg, config, field",
    CASES,
    ids=[f"{c.__module__.split('.')[1]}.{c.__name__}.{a}" for c, a, _, _ in CASES],
)
def test_constructor_default_is_the_configs(cls, arg, config, field):
    default = _constructor_default(cls, arg)
    if default is inspect.Parameter.empty:
        return  # required: no second default to drift
    assert default == _config_default(config, field), (
        f"{cls.__module__}.{cls.__name__}({arg}={default!r}) but "
        f"{config.__name__}.{field} = {_config_default(config, field)!r}"
    )


@pytest.mark.parametrize("cls, arg", REQUIRED)
def test_gains_without_one_default_are_required(cls, arg):
    assert _constructor_default(cls, arg) is inspect.Parameter.empty


def test_the_pin_can_fail():
    class Drifted:
        def __init__(self, *, boundary_layer=1.0):
            pass

    assert _constructor_default(Drifted, "boundary_layer") != _config_default(
        FT, "boundary_layer"
    )


def test_ft_estimator_gains_agree_with_the_papers_chosen_defaults():
    # The config leaves forgetting and initial_information to the rule of
    # drakeft.experiments.dynamic.auto (None); in the ideal world that rule
    # picks PAPER_ESTIMATOR. The three other declarations of these gains must
    # agree with it (this pins them).
    from drakeft.experiments.dynamic.auto import PAPER_ESTIMATOR
    from drakeft.online.estimators import FiniteTimeEstimator
    from drakeft.online.registry import FiniteTimeConfig
    from drakeft.systems.dynamic_estimator import DynamicFiniteTimeEstimator

    assert _config_default(cfg.DynamicFiniteTime, "forgetting") is None
    for name in ("forgetting", "initial_information"):
        paper = PAPER_ESTIMATOR[name]
        assert _constructor_default(FiniteTimeEstimator, name) == paper
        assert _constructor_default(DynamicFiniteTimeEstimator, name) == paper
        assert _config_default(FiniteTimeConfig, name) == paper
