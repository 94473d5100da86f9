"""Issue 11 wiring: the real-signals options of the experiments (acceleration-free
estimator, friction and armature in plant and model, sensor models), the batch
least-squares floors, reads_acceleration and ``drakeft run --seeds``."""

import csv
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from drakeft.cli import main
from drakeft.configs import load_config
from drakeft.experiments.dynamic import (
    DynamicExperimentConfig,
    DynamicFiniteTime,
    make_dynamic_diagram,
    run_dynamic_experiment,
)
from drakeft.experiments.dynamic.build import reads_acceleration
from drakeft.experiments.dynamic.config import (
    FrictionConfig,
    resolved_regressor,
    validate,
)
from drakeft.experiments.dynamic.run import batch_least_squares
from drakeft.experiments.kinematic import (
    KinematicExperimentConfig,
    run_kinematic_experiment,
)
from drakeft.systems.sensors import SensorsConfig
from drakeft.validation import FieldError

ROOT = Path(__file__).resolve().parents[2]
VISCOUS = [1.0, 1.0, 0.5, 0.5, 0.2, 0.2, 0.05]
COULOMB = [0.5, 0.5, 0.3, 0.3, 0.1, 0.1, 0.05]
ARMATURE = [0.05, 0.05, 0.02, 0.02, 0.005, 0.005, 0.005]
NOISY = SensorsConfig(
    encoder_resolution=2 * np.pi / 2**17,
    velocity="difference",
    velocity_time_constant=0.005,
    torque_noise_sigma=0.05,
)


def _config(**kw) -> DynamicExperimentConfig:
    return DynamicExperimentConfig(**kw)


def test_regressor_default_is_the_paper_in_the_ideal_world_only():
    assert resolved_regressor(_config()) == "fused"
    assert resolved_regressor(_config(sensors=NOISY)) == "filtered"
    assert resolved_regressor(_config(armature=ARMATURE)) == "filtered"
    assert resolved_regressor(_config(friction=FrictionConfig(coulomb=COULOMB))) == (
        "filtered"
    )
    explicit = DynamicFiniteTime(regressor="acceleration")
    assert resolved_regressor(_config(sensors=NOISY, estimator=explicit)) == (
        "acceleration"
    )


@pytest.mark.parametrize(
    "regressor, expected",
    [("fused", True), ("acceleration", True), ("filtered", False)],
)
def test_reads_acceleration_from_the_connections(regressor, expected):
    diagram, _ = make_dynamic_diagram(
        _config(estimator=DynamicFiniteTime(regressor=regressor))
    )
    assert reads_acceleration(diagram) is expected


def test_reads_acceleration_false_with_friction_and_sensors():
    config = _config(
        friction=FrictionConfig(viscous=VISCOUS, coulomb=COULOMB),
        armature=ARMATURE,
        sensors=NOISY,
    )
    diagram, parts = make_dynamic_diagram(config)
    assert not reads_acceleration(diagram)
    names = {s.get_name() for s in diagram.GetSystems()}
    for name in (
        "coulomb_friction",
        "target_selection",
        "sensors_encoder",
        "sensors_velocity",
        "sensors_torque_noise_source",
    ):
        assert name in names
    # 57 = 43 inertial + 7 viscous + 7 Coulomb; + 7 armature columns: 62 (the
    # armature of joint 1 combines with its rotor-axis inertia).
    assert parts.joint_terms.base.num_base == 62
    assert parts.joint_terms.selection.shape == (43, 62)


def test_config_errors_are_one_line():
    with pytest.raises(FieldError, match="estimator.filter_time_constant"):
        validate(
            _config(
                estimator=DynamicFiniteTime(
                    regressor="filtered", filter_time_constant=9e-4
                )
            )
        )
    # The default regressor of a real-signals run is filtered: checked too.
    with pytest.raises(FieldError, match="filter_time_constant"):
        validate(
            _config(
                sensors=NOISY, estimator=DynamicFiniteTime(filter_time_constant=1e-4)
            )
        )
    with pytest.raises(FieldError, match="encoder_resolution.*coarser") as e:
        validate(_config(sensors=SensorsConfig(encoder_resolution=10.0)))
    assert "\n" not in str(e.value)
    with pytest.raises(FieldError, match="friction.coulomb"):
        validate(_config(friction=FrictionConfig(coulomb=[0.1, 0.2])))
    with pytest.raises(FieldError, match="armature"):
        validate(_config(armature=[-1.0] * 7))


def test_batch_least_squares_recovers_a_linear_model():
    rng = np.random.default_rng(0)
    phi = rng.normal(size=5) * np.array([1, 10, 0.1, 1e-3, 100])
    S = rng.normal(size=(300, 3, 5)) * np.array([1, 0.1, 10, 1e3, 0.01])
    y = S @ phi
    dut = batch_least_squares(S.reshape(300, 15), y)
    np.testing.assert_allclose(dut, phi, rtol=1e-10)
    S[7, 0, 0] = np.nan  # a bad sample is left out
    dut = batch_least_squares(S.reshape(300, 15), y)
    np.testing.assert_allclose(dut, phi, rtol=1e-10)


def test_noise_free_friction_run_acceleration_free():
    """Plant and model with friction and armature, no acceleration read: the
    batch floor on the estimator's own samples is exact to the filter's
    discretization, and the online estimate is on its way to it."""
    _, config = load_config(ROOT / "diagrams/real_signals_friction.yaml", duration=4.0)
    m = run_dynamic_experiment(config).metrics
    assert m["reads_acceleration"] is False
    assert m["num_estimator_parameters"] == 62
    assert m["batch_ls_rel_error"] < 1e-4
    assert m["estimator_final_rel_error"] < 0.2
    assert m.get("diverged") is None


def test_noisy_run_has_a_floor_and_the_online_estimate_is_near_it():
    _, config = load_config(ROOT / "diagrams/real_signals_baxter.yaml", duration=3.0)
    m = run_dynamic_experiment(config).metrics
    assert m["reads_acceleration"] is False
    assert m["batch_ls_rel_error"] > 1e-4  # the noise is there
    assert 0.2 < m["online_to_batch_ls_ratio"] < 3.0
    # The paper's delta = 2 forgets most of the samples the batch uses.
    paper = dataclasses.replace(
        config,
        estimator=dataclasses.replace(
            config.estimator, forgetting=2.0, initial_information=1.0
        ),
    )
    mp = run_dynamic_experiment(paper).metrics
    assert mp["batch_ls_rel_error"] == pytest.approx(m["batch_ls_rel_error"], rel=0.5)
    assert mp["online_to_batch_ls_ratio"] > m["online_to_batch_ls_ratio"]


def test_kinematic_batch_floor_pairs_the_estimators_samples():
    """Noise-free: least squares on the ZOH-logged (q, x) pairs is exact (a
    one-sample mispairing would leave ~1e-4 m)."""
    config = KinematicExperimentConfig(duration=6.0, estimator="position")
    r = run_kinematic_experiment(config)
    assert np.max(r["batch_ls_final_abs_error"]) < 1e-9
    noisy = dataclasses.replace(config, noise_sigma=0.01)
    r = run_kinematic_experiment(noisy)
    assert 1e-6 < np.max(r["batch_ls_final_abs_error"]) < 5e-2


def test_run_seeds_writes_a_row_per_seed_and_a_summary(tmp_path):
    out = tmp_path / "mc"
    code = main(
        [
            "run",
            str(ROOT / "diagrams/real_signals_baxter.yaml"),
            "--duration",
            "0.4",
            "--seeds",
            "3",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    with open(out / "seeds.csv") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["seed"]) for r in rows] == [0, 1, 2]
    errors = [float(r["batch_ls_rel_error"]) for r in rows]
    assert len(set(errors)) == 3  # the torque noise differs per seed
    m = json.loads((out / "metrics.json").read_text())
    s = m["summary"]["batch_ls_rel_error"]
    assert s["mean"] == pytest.approx(np.mean(errors))
    assert s["std"] == pytest.approx(np.std(errors, ddof=1))
    assert m["seeds"] == [0, 1, 2]
    assert (out / "seeds.png").stat().st_size > 0
    # The same folder safety rules as the other commands.
    assert (
        main(
            [
                "run",
                str(ROOT / "diagrams/real_signals_baxter.yaml"),
                "--duration",
                "0.1",
                "--seeds",
                "2",
                "--out",
                str(tmp_path),
            ]
        )
        == 2
    )
