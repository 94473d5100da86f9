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
from drakeft.systems.controllers import adaptive_ft as ft_block


def test_yaml_equals_the_dataclass_defaults():
    path = repo_root() / "diagrams" / "dynamic_estimation.yaml"
    loaded = yaml_load_typed(schema=DynamicExperimentConfig, filename=str(path))
    # The file sets the paper's forgetting and initial information; left unset
    # (None) they resolve to the same in the ideal world (issue 20).
    from drakeft.experiments.dynamic.auto import resolve_auto_settings

    default = DynamicExperimentConfig()
    assert loaded == dataclasses.replace(
        default,
        estimator=dataclasses.replace(
            default.estimator, forgetting=2.0, initial_information=1.0
        ),
    )
    assert resolve_auto_settings(loaded) == resolve_auto_settings(default)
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
    # The estimator's forgetting is unset (None); in the ideal world it
    # resolves to the paper's (drakeft.experiments.dynamic.auto).
    from drakeft.experiments.dynamic.auto import resolve_auto_settings

    assert d.estimator.forgetting is None
    resolved = resolve_auto_settings(d)[0].estimator.forgetting
    assert (gains.adaptation_gain, resolved) == (20, 2)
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
    monkeypatch.setattr(ft_block, "LEAKAGE_SIGN", -1.0)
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


def test_paper_ft_run_pins_the_reproduction():
    # The full 30-s paper run (diagrams/dynamic_estimation.yaml: FT controller,
    # FT estimator, 2 kHz): measured final_rel_error 1.68e-13, every base
    # parameter inside max(1 %, 1e-4), tracking RMSE after 5 s 9.312e-6 rad.
    config = load_dynamic_config(repo_root() / "diagrams" / "dynamic_estimation.yaml")
    assert isinstance(config.controller, AdaptiveFiniteTime)
    assert config.time_step == 5e-4 and config.duration == 30
    dut = run_dynamic_experiment(config).metrics
    assert dut["final_rel_error"] < 1e-12
    assert dut["num_outside_tolerance"] == 0
    assert dut["tracking_rmse_overall"] == pytest.approx(9.312e-6, rel=1e-2)


def _ft_step(law, n, p):
    # One control step from a fixed state with Q B_c = 0 (the estimator's start).
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.uniform(-1, 1, n), rng.uniform(-0.5, 0.5, n)])
    xd = np.concatenate([rng.uniform(-1, 1, n), rng.uniform(-0.5, 0.5, n)])
    qdd_d = rng.uniform(-1, 1, n)
    phi, tau = np.zeros(p), np.empty(n)
    law.step(x, xd, qdd_d, np.zeros(p), phi, tau, 2e-3)
    return tau, phi


def test_nominal_inertia_urdf_passes_the_models_base_parameters():
    from drakeft.online.controllers import AdaptiveFiniteTimeController as Online

    sra = AdaptiveFiniteTime(discretization="sample_rate_aware")
    config = DynamicExperimentConfig(time_step=2e-3, duration=0.1)
    _, parts = make_dynamic_diagram(
        dataclasses.replace(
            config, controller=dataclasses.replace(sra, nominal_inertia="urdf")
        )
    )
    _, none = make_dynamic_diagram(dataclasses.replace(config, controller=sra))
    g = parts.gains
    # The oracle: the online controller given the model's Phi_r directly.
    ref = Online(
        parts.regressor, parts.base, K1=g.K1, K2=g.K2,
        adaptation_gain=g.adaptation_gain, lambda_=config.lambda_, time_step=2e-3,
        boundary_layer=sra.boundary_layer, discretization="sample_rate_aware",
        nominal_parameters=parts.robot.base.project(parts.robot.phi),
    )  # fmt: skip
    n, p = parts.robot.model.num_joints, parts.base.num_base
    dut, expected = _ft_step(parts.controller.law, n, p), _ft_step(ref, n, p)
    assert np.array_equal(dut[0], expected[0]) and np.array_equal(dut[1], expected[1])
    # Without the prior M_hat(Q B_c = 0) falls back to the floor: another torque.
    assert not np.allclose(_ft_step(none.controller.law, n, p)[0], dut[0])
    assert np.array_equal(parts.phi_r, parts.robot.base.project(parts.robot.phi))

    with pytest.raises(ValueError, match="controller.nominal_inertia"):
        make_dynamic_diagram(
            DynamicExperimentConfig(controller=AdaptiveFiniteTime(nominal_inertia="x"))
        )
    with pytest.raises(ValueError, match="controller.nominal_inertia.*explicit"):
        make_dynamic_diagram(
            DynamicExperimentConfig(
                controller=AdaptiveFiniteTime(nominal_inertia="urdf")
            )
        )
