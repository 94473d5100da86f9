"""Closed-loop tests of the dynamic experiment and a smoke test of its script."""

import dataclasses
import importlib.util
import json

import numpy as np
import pytest
from pydrake.common.yaml import yaml_load_typed

from drakeft.experiments.dynamic import (
    CONTROLLERS,
    PAPER_K1,
    PAPER_K2,
    AdaptiveFiniteTime,
    DynamicExperimentConfig,
    DynamicFiniteTime,
    NoEstimator,
    Pid,
    closed_loop_spectral_radius,
    load_dynamic_config,
    make_dynamic_diagram,
    repo_root,
    resolve_gains,
    robot_of,
    run_dynamic_experiment,
)
from drakeft.systems import controllers


def test_yaml_equals_the_dataclass_defaults():
    path = repo_root() / "diagrams" / "dynamic_estimation.yaml"
    loaded = yaml_load_typed(schema=DynamicExperimentConfig, filename=str(path))
    assert loaded == DynamicExperimentConfig()
    pid = load_dynamic_config(path, controller="pid")
    assert isinstance(pid.controller, Pid) and isinstance(pid.estimator, NoEstimator)
    # the paper's setup (Section V-B): Baxter's default gains
    d = DynamicExperimentConfig()
    gains = resolve_gains(d, robot_of(d))
    assert gains.source == "paper"
    assert gains.K1.tolist() == [320, 185, 40, 42, 5, 10, 0.38] == list(PAPER_K1)
    assert gains.K2.tolist() == [26, 19, 3, 5, 0.4, 0.75, 0.03] == list(PAPER_K2)
    assert (gains.kp == 200 * gains.K1).all() and (gains.kd == gains.K1).all()
    assert isinstance(d.controller, AdaptiveFiniteTime)
    assert (gains.adaptation_gain, d.estimator.forgetting) == (20, 2)
    assert d.duration == 30


def test_every_controller_builds_without_algebraic_loop():
    for kind in CONTROLLERS:
        diagram, parts = make_dynamic_diagram(DynamicExperimentConfig(controller=kind))
        assert not parts["controller"].HasAnyDirectFeedthrough()
        diagram.CreateDefaultContext()
    with pytest.raises(ValueError, match="lqr"):
        make_dynamic_diagram(DynamicExperimentConfig(controller="lqr"))
    # Any estimator period > 0 builds (issue 9: a non-multiple of time_step only
    # splits the integrator's steps at its samples); a non-positive one does not.
    make_dynamic_diagram(
        DynamicExperimentConfig(estimator=DynamicFiniteTime(time_step=7.3e-4))
    )
    with pytest.raises(ValueError, match="estimator.time_step"):
        make_dynamic_diagram(
            DynamicExperimentConfig(estimator=DynamicFiniteTime(time_step=-1e-3))
        )
    # The first layout's flat keyword still reaches the estimator.
    with pytest.raises(ValueError, match="estimator.time_step"):
        make_dynamic_diagram(DynamicExperimentConfig(estimator_time_step=-1e-3))


def test_sampled_loop_is_unstable_at_1khz_and_stable_at_the_control_rate():
    config = DynamicExperimentConfig()
    assert closed_loop_spectral_radius(config, 1e-3, num=20) > 2.0
    assert closed_loop_spectral_radius(config, config.time_step, num=20) < 1 + 1e-9


def _short_ft(**overrides):
    # eta small: Q B_c converges within the short run (e^{-delta t} eta -> 0).
    config = DynamicExperimentConfig(
        duration=4.0, estimator=DynamicFiniteTime(initial_information=1e-4), **overrides
    )
    return run_dynamic_experiment(config)


def test_ft_estimate_converges_and_fails_with_the_printed_leakage_sign(monkeypatch):
    good = _short_ft()
    m = good.metrics
    assert m["final_rel_error"] < 1e-3
    assert m["final_qb_rel_error"] < 1e-3
    assert np.isfinite(good.tau).all()
    assert m["estimator_holds"] == 0

    # The printed sign of (29) pushes Phi_hat away from Q B_c: the same run
    # must then fail the bound above.
    monkeypatch.setattr(controllers, "LEAKAGE_SIGN", -1.0)
    bad = _short_ft()
    rel = bad.metrics["final_rel_error"]
    assert not (rel < 1e-3), rel


def test_script_smoke(tmp_path):
    spec = importlib.util.spec_from_file_location(
        "dynamic_estimation", repo_root() / "diagrams" / "dynamic_estimation.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = tmp_path / "dyn"
    assert module.main(["--out", str(out), "--duration", "0.6"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["num_base"] == 43
    for key in ("ft", "slotine_li", "na2015", "pid", "ft_full"):
        c = metrics["controllers"][key]
        assert len(c["tracking_rmse"]) == 7
        assert c["wall_time_s"] > 0
        assert c["saturation_clips"] >= 0
        assert "torque_tv_per_s" in c
        if key == "pid":
            assert c["final_param_error"] is None
        else:
            assert len(c["final_param_error"]) == 43
    assert metrics["realtime_factor"] > 0
    rows = (out / "table3.csv").read_text().strip().splitlines()
    assert len(rows) == 44
    for name in [
        "fig16_tracking_joint1.png",
        "fig22_tracking_joint7.png",
        "fig23_tracking_rmse.png",
        "fig24_parameters.png",
        "fig25_parameter_rmse.png",
        "robust_term_chattering.png",
        "table3.md",
    ]:
        assert (out / name).stat().st_size > 0


def test_config_swaps_controller_without_rewiring():
    base = DynamicExperimentConfig(duration=0.3)
    for kind in ("slotine_li", "pid"):
        r = run_dynamic_experiment(dataclasses.replace(base, controller=kind))
        assert np.isfinite(r.q).all()
        assert r.metrics["saturation_clips"] == 0
