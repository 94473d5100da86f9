"""Benchmark grids on real signals and several arms (issue 20, item 4): the
sensor entries (every sensors: field, friction:, armature:, regressor:), the
settings of the dynamic experiment's rule, bad entries, and the first grid's
cells unchanged."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from drakeft.campaigns.cell import run_cell
from drakeft.campaigns.config import expand_cells, load_benchmark, parse_benchmark
from drakeft.cli import main
from drakeft.experiments.dynamic.auto import resolve_auto_settings
from drakeft.experiments.dynamic.config import (
    DynamicExperimentConfig,
    DynamicFiniteTime,
    FrictionConfig,
)
from drakeft.schema import load_yaml
from drakeft.systems.sensors import SensorsConfig

ROOT = Path(__file__).resolve().parents[2]
ENC17 = 2 * math.pi / 2**17

REAL = f"""\
robots: [panda]
estimators:
  ft: {{kind: ft}}
  ft_set: {{kind: ft, forgetting: 0.5}}
  rls: {{kind: rls}}
sensors:
  real:
    encoder_resolution: {ENC17!r}
    velocity: savitzky_golay
    velocity_window: 0.004
    torque_noise_sigma: 0.05
    friction: {{viscous: 0.3, coulomb: 0.2}}
    regressor: filtered
  exact_friction:
    friction: {{viscous: 0.3, coulomb: 0.2}}
seeds: 1
duration: 3.0
time_step: 0.004
sensor_time_step: 0.001
"""


def _grid(tmp_path, text, name="bench.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _cell(cells, estimator, sensors):
    (cell,) = [c for c in cells if c.estimator == estimator and c.sensors == sensors]
    return cell


def test_benchmark_baxter_keeps_its_cells():
    # The keys (labels + hash of every parameter) of diagrams/benchmark_baxter.yaml
    # reduced to 2 seeds of 5 s, as main wrote them before sensor entries had
    # more than torque noise: its cells are the same cells.
    with open(ROOT / "diagrams" / "benchmark_baxter.yaml", encoding="utf-8") as f:
        data = load_yaml(f)
    data.update(seeds=2, duration=5.0)
    keys = {c.key for c in expand_cells(parse_benchmark(data))}
    assert len(keys) == 36
    assert {
        "baxter|ft|clean|zero|0|83b347f88bdbaee4",
        "baxter|ft|low|zero|0|513f4c4fc912e95e",
        "baxter|rls|clean|zero|0|7281747baf293ff7",
        "baxter|rls|low|zero|0|564e80675b3d46bc",
    } <= keys


def test_settings_come_from_the_dynamic_rule_and_a_set_field_stays(tmp_path):
    config = load_benchmark(_grid(tmp_path, REAL))
    cells = expand_cells(config)
    ft, ft_set = _cell(cells, "ft", "real"), _cell(cells, "ft_set", "real")
    rls = _cell(cells, "rls", "real")
    # The dynamic experiment that declares the same signals, built here.
    dynamic = DynamicExperimentConfig(
        robot="panda",
        estimator=DynamicFiniteTime(time_step=0.004, regressor="filtered"),
        duration=3.0,
        time_step=0.001,
        friction=FrictionConfig(viscous=[0.3] * 7, coulomb=[0.2] * 7),
        sensors=SensorsConfig(
            encoder_resolution=ENC17,
            velocity="savitzky_golay",
            velocity_window=0.004,
            torque_noise_sigma=0.05,
        ),
    )
    # the campaign's estimators accumulate from t = 0 (start_time 0)
    dynamic = dataclasses.replace(
        dynamic, estimator=dataclasses.replace(dynamic.estimator, start_time=0.0)
    )
    resolved, auto = resolve_auto_settings(dynamic)
    assert set(auto) == {
        "estimator.forgetting",
        "estimator.initial_information",
        "estimator.filter_time_constant",
    }
    e = resolved.estimator
    assert ft.spec["forgetting"] == e.forgetting
    assert ft.spec["initial_information"] == e.initial_information
    assert ft.filter_time_constant == rls.filter_time_constant == e.filter_time_constant
    assert {k: v["source"] for k, v in ft.settings.items()} == {
        "forgetting": "rule",
        "initial_information": "rule",
        "filter_time_constant": "rule",
    }
    # A field the grid sets is never overridden; the others still follow the rule.
    assert ft_set.spec["forgetting"] == 0.5
    assert ft_set.settings["forgetting"]["source"] == "grid"
    _, auto_set = resolve_auto_settings(
        dataclasses.replace(dynamic, estimator=dataclasses.replace(e, forgetting=0.5))
    )
    assert "estimator.forgetting" not in auto_set
    # rls keeps its registry defaults: only the regressor's filter is chosen.
    assert rls.spec == {"kind": "rls"}
    assert set(rls.settings) == {"filter_time_constant"}
    # The settings are part of the cell: a changed rule makes a new cell.
    assert ft.key != ft_set.key


def test_exact_friction_cell_is_exact_and_a_real_cell_is_finite(tmp_path):
    cells = expand_cells(load_benchmark(_grid(tmp_path, REAL)))
    # Ideal sensors, friction in the plant, the plant's acceleration: the batch
    # least squares of the samples is exact only if the plant's friction is
    # the model's columns, at the true values (10 N inertial + 2 N friction
    # parameters, projected on the base).
    row, curve = run_cell(_cell(cells, "ft", "exact_friction"))
    assert not row["error"]
    assert row["batch_ls_settled_rel_error"] < 1e-8
    assert row["batch_ls_rel_error"] < 1e-8
    assert row["num_parameters"] > 43
    # (FT itself is still converging at 3 s: its prior, e^{-6} of eta = 1, is
    # not small against the friction columns' information yet.)
    assert row["estimator_final_rel_error"] < 0.5
    assert row["settings"].startswith("forgetting=2 (rule)")
    # Encoders, a lag-free velocity estimate, torque noise, friction and the
    # filtered regressor: finite, with a floor of its own and its ratio.
    row, curve = run_cell(_cell(cells, "ft", "real"))
    assert not row["error"] and not row["diverged"]
    assert 0 < row["batch_ls_settled_rel_error"] < 0.5
    assert np.isfinite(row["floor_ratio"])
    assert row["floor_ratio"] == pytest.approx(
        row["estimator_final_rel_error"] / row["batch_ls_settled_rel_error"]
    )
    assert np.all(np.isfinite(curve))


BAD = [
    ({"encoder_bits": 17}, "sensors.s: unknown field 'encoder_bits'"),
    ({"regressor": "fused"}, "sensors.s.regressor must be one of acceleration"),
    ({"seed": 3}, "sensors.s: seed is the cell's"),
    ({"friction": {"viscous": -1.0}}, "sensors.s.friction.viscous must be finite"),
    ({"friction": {"damping": 1.0}}, "sensors.s.friction: unknown field 'damping'"),
    (
        {"friction": {"viscous": [0.1] * 7}},
        "sensors.s.friction.viscous has 7 values, robot ur5 has 6 joints",
    ),
    (
        {"velocity": "savitzky_golay", "velocity_window": 0.003},
        "sensors.s (robot ur5): sensors.velocity_window = 0.003 s must be an even",
    ),
    (
        {"encoder_resolution": 0.05, "regressor": "filtered"},
        "sensors.s (robot ur5, estimators.ft): sensors.encoder_resolution",
    ),
]


@pytest.mark.parametrize("entry, message", BAD)
def test_bad_sensor_entries_are_one_line_errors(tmp_path, capsys, entry, message):
    text = (
        "robots: [ur5]\nestimators:\n  ft: {kind: ft}\n"
        f"sensors:\n  s: {entry!r}\nseeds: 1\nduration: 1.0\n"
        "sensor_time_step: 0.001\n"
    ).replace("'", '"')
    code = main(["benchmark", str(_grid(tmp_path, text)), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err, err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_robots_take_a_robot_yaml_and_refuse_unknown_ones(tmp_path, capsys):
    (tmp_path / "arm.yaml").write_text("name: ur5\n")
    text = REAL.replace("robots: [panda]", "robots: [arm.yaml]")
    text = text.replace("viscous: 0.3, coulomb: 0.2", "viscous: 0.3")
    config = load_benchmark(_grid(tmp_path, text))
    cell = expand_cells(config)[0]
    assert cell.robot == "arm.yaml" and cell.robot_spec.name == "ur5"
    for robots, message in (
        ("[nobot]", "unknown robot 'nobot'"),
        ("[gone.yaml]", "robots: gone.yaml: robot config file"),
    ):
        path = _grid(tmp_path, text.replace("[arm.yaml]", robots), "b2.yaml")
        assert main(["benchmark", str(path), "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1, err


def test_a_real_signal_campaign_reports_per_arm(tmp_path, capsys):
    text = REAL.replace("duration: 3.0", "duration: 1.0").replace(
        "  ft_set: {kind: ft, forgetting: 0.5}\n", ""
    )
    text = text[: text.index("  exact_friction:")] + text[text.index("seeds:") :]
    out = tmp_path / "out"
    code = main(
        ["benchmark", str(_grid(tmp_path, text)), "--out", str(out), "--workers", "1"]
    )
    err = capsys.readouterr().err
    assert code == 0, err
    # The chosen settings are printed once per (arm, sensor set).
    (line,) = [x for x in err.splitlines() if x.startswith("drakeft benchmark: panda")]
    assert "filter_time_constant=0.3347 (rule) for ft, rls" in line, line
    assert "forgetting=0.125 (rule)" not in line  # 1 s: T_s = 0.5 s, delta = 2
    assert "forgetting=2 (rule), initial_information=" in line, line
    report = (out / "report.md").read_text()
    assert "## Per arm: against the batch least-squares floor" in report
    assert "| panda | real |" in report
