"""Issue 20, item 3: the composite controller compensates the friction it
identifies. Baxter, friction in the plant, ideal sensors, 10 s, defaults
(benchmarks/bench_composite_friction.py's runs): tracking RMSE after 5 s
within 3x the frictionless run (uncompensated: several hundred times), and the
controller's own friction estimate at the plant's true values (the oracle);
the same for Na2015 on the estimator's information."""

import importlib.util
from pathlib import Path

import numpy as np

from drakeft.experiments.dynamic import DynamicExperimentConfig
from drakeft.experiments.dynamic.config import Composite, Na2015
from drakeft.experiments.dynamic.validation import validate

_PATH = (
    Path(__file__).resolve().parents[2] / "benchmarks" / "bench_composite_friction.py"
)
_spec = importlib.util.spec_from_file_location("bench_composite_friction", _PATH)
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)


def test_composite_compensates_friction_and_identifies_it():
    free = bench.run(10.0, None, True)
    on = bench.run(10.0, bench.FRICTION, True)
    off = bench.run(10.0, bench.FRICTION, False)
    base = free["tracking_rmse_after_5s"]
    assert base < 5e-5
    assert on["tracking_rmse_after_5s"] <= 3 * base
    assert off["tracking_rmse_after_5s"] > 100 * base  # friction matters here
    assert "friction_estimate" not in off
    assert on["friction_rel_error"] < 1e-3
    # the logged inertial estimate (the block's inertial_parameters port)
    assert on["final_rel_error_inertial"] < 1e-3 < off["final_rel_error_inertial"]
    np.testing.assert_allclose(
        on["friction_estimate"], on["friction_true"], rtol=1e-3, atol=1e-4
    )


def test_na2015_compensates_friction_and_identifies_it():
    free = bench.run(10.0, None, True, controller="na2015")
    on = bench.run(10.0, bench.FRICTION, True, controller="na2015")
    assert free["tracking_rmse_after_5s"] < 5e-5
    assert on["tracking_rmse_after_5s"] <= 3 * free["tracking_rmse_after_5s"]
    assert on["friction_rel_error"] < 1e-3


def test_composite_and_na2015_with_friction_are_valid_configs():
    for controller in (Composite(), Na2015()):
        validate(
            DynamicExperimentConfig(friction=bench.FRICTION, controller=controller)
        )
