"""One source for each composite default (issue 20's loose end): the
composite controller's lambda_0, p_0 and r are
drakeft.online.controllers.composite.COMPOSITE_*, read by the online law, its
LeafSystem and ``controller: !Composite``; the composite estimator's
(registry kind "composite") are CompositeEstimator's own."""

import inspect

from drakeft.online.controllers.composite import (
    COMPOSITE_FORGETTING,
    COMPOSITE_INITIAL_GAIN,
    COMPOSITE_PREDICTION_WEIGHT,
    CompositeAdaptiveController,
)
from drakeft.online.estimators import CompositeEstimator
from drakeft.online.registry import CompositeConfig, estimator_config


def _defaults(cls) -> dict:
    return {
        k: p.default
        for k, p in inspect.signature(cls.__init__).parameters.items()
        if p.default is not inspect.Parameter.empty
    }


def test_composite_controller_defaults_have_one_source():
    from drakeft.experiments.dynamic.controllers import Composite
    from drakeft.systems.controllers import CompositeAdaptiveController as System

    expected = dict(
        forgetting=COMPOSITE_FORGETTING,
        initial_gain=COMPOSITE_INITIAL_GAIN,
        prediction_weight=COMPOSITE_PREDICTION_WEIGHT,
    )
    # the values the paper's and the benchmark's composite runs use
    assert expected == dict(forgetting=5.0, initial_gain=100.0, prediction_weight=100.0)
    for cls in (CompositeAdaptiveController, System):
        d = _defaults(cls)
        assert {k: d[k] for k in expected} == expected, cls
    from drakeft.experiments.dynamic import DynamicExperimentConfig
    from drakeft.experiments.dynamic.composite_settings import (
        resolve_composite_settings,
    )

    # unset in the config; chosen as the law's defaults with exact measurements
    assert Composite().forgetting is None
    config, auto = resolve_composite_settings(
        DynamicExperimentConfig(controller=Composite())
    )
    assert auto == {}  # the ideal world: nothing to report
    c = config.controller
    assert {k: getattr(c, k) for k in expected} == expected
    assert c.filter_time_constant == 0.02


def test_composite_estimator_defaults_are_the_classs():
    d = _defaults(CompositeEstimator)
    config = CompositeConfig()
    assert (config.forgetting, config.initial_gain) == (
        d["forgetting"],
        d["initial_gain"],
    )
    assert (config.forgetting, config.initial_gain) == (0.5, 1e3)
    assert estimator_config({"kind": "composite"}) == ("composite", config)
