"""Closed-loop tests of the kinematic-estimation diagram and its configuration."""

import dataclasses
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
from pydrake.common.yaml import yaml_load_typed
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from drakeft.experiments.kinematic import (
    PAPER_INITIAL_ESTIMATE,
    KinematicExperimentConfig,
    kinematic_chain,
    load_kinematic_config,
    make_kinematic_diagram,
    resolve_config,
    run_kinematic_experiment,
    theorem1_bound,
)
from drakeft.kinematics import BAXTER_DH
from drakeft.systems.kinematic import (
    FiniteTimeKinematicEstimator,
    GradientKinematicEstimator,
)

ROOT = Path(__file__).resolve().parents[2]
YAML = ROOT / "diagrams" / "kinematic_estimation.yaml"
SHORT = 2.0


def _simulate(config, tweak=None):
    """Builds and runs the diagram; ``tweak(handles)`` may alter blocks first.

    Returns (||theta_hat - theta|| at the end, max ||T - D theta|| over the run).
    """
    diagram, handles = make_kinematic_diagram(config)
    if tweak is not None:
        tweak(handles)
    simulator = Simulator(diagram)
    ApplySimulatorConfig(config.integrator.to_simulator_config(), simulator)
    context = simulator.get_mutable_context()
    plant = handles["plant"]
    q0, qdot0, _ = handles["source"].evaluate(0.0)
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, q0)
    plant.SetVelocities(plant_context, qdot0)
    simulator.AdvanceTo(config.duration)
    theta_hat = handles["log_estimate"].FindLog(context).data().T
    info = handles["log_information"].FindLog(context).data().T
    h = BAXTER_DH.num_parameters
    D = info[:, : h * h].reshape(-1, h, h)
    T = info[:, h * h :]
    residual = np.linalg.norm(T - D @ BAXTER_DH.theta, axis=1).max()
    return np.linalg.norm(theta_hat[-1] - BAXTER_DH.theta), residual


@pytest.fixture(scope="module")
def short_config():
    return KinematicExperimentConfig(duration=SHORT)


@pytest.fixture(scope="module")
def nominal(short_config):
    return _simulate(short_config)


def test_yaml_holds_the_paper_defaults():
    loaded = yaml_load_typed(schema=KinematicExperimentConfig, filename=str(YAML))
    # The file sets the estimator; left unset it resolves to the same on Baxter.
    assert loaded == dataclasses.replace(KinematicExperimentConfig(), estimator="ft")
    assert resolve_config(KinematicExperimentConfig(), BAXTER_DH).estimator == "ft"
    assert loaded.gain == 0.025 and loaded.forgetting == 0.015
    assert loaded.filter_time_constant == 0.01
    resolved = resolve_config(loaded, kinematic_chain(loaded.robot))
    assert resolved.initial_estimate == [0.05, 0.05, 0.05, 0.2, 0.19, 0.1]
    assert resolved.kp == [100.0] * 7 and resolved.kd == [20.0] * 7
    assert resolved.trajectory.amplitude == [0.1, 0.1, 0.3, 0.3, 0.5, 0.5, 0.5]


def test_config_overrides_and_validation():
    config = load_kinematic_config(YAML, dict(estimator="gradient", duration=1.0))
    assert config.estimator == "gradient" and config.duration == 1.0
    _, handles = make_kinematic_diagram(config)
    assert isinstance(handles["estimator"], GradientKinematicEstimator)
    _, handles = make_kinematic_diagram(dataclasses.replace(config, estimator="ft"))
    assert isinstance(handles["estimator"], FiniteTimeKinematicEstimator)
    with pytest.raises(ValueError, match="'magic'"):
        load_kinematic_config(YAML, dict(estimator="magic"))
    # The position-form estimators replace the filter and the estimator.
    _, handles = make_kinematic_diagram(dataclasses.replace(config, estimator="rls"))
    assert handles["filter"] is None
    assert type(handles["estimator"]).__name__ == "KinematicRLSEstimator"
    with pytest.raises(ValueError, match="gain.*-1"):
        load_kinematic_config(YAML, dict(gain=-1.0))
    with pytest.raises(ValueError, match="kp"):
        load_kinematic_config(YAML, dict(kp=[1.0] * 6))


def test_closed_loop_residual_is_rounding(nominal):
    error, residual = nominal
    assert residual <= 1e-9
    # In 2 s the implicit law moves at most 2 * Gamma = 0.05 m closer.
    initial = np.linalg.norm(
        np.array([0.05, 0.05, 0.05, 0.2, 0.19, 0.1]) - BAXTER_DH.theta
    )
    assert error < initial - 0.01


def test_flipped_law_sign_diverges(short_config, nominal):
    def flip(handles):
        handles["estimator"]._sign = -1.0

    error, _ = _simulate(short_config, flip)
    initial = np.linalg.norm(np.array(PAPER_INITIAL_ESTIMATE) - BAXTER_DH.theta)
    assert error > initial > nominal[0]


def test_zero_initial_position_filter_is_inconsistent(short_config, nominal):
    def zero_xf(handles):
        handles["filter"]._zero_x = True

    error, residual = _simulate(short_config, zero_xf)
    assert residual > 1e-3 > 1e6 * nominal[1]
    assert error > nominal[0] + 1e-3


def test_run_metrics_and_noise_counts(tmp_path):
    config = KinematicExperimentConfig(duration=0.5, noise_sigma=0.01, noise_seed=2)
    dut = run_kinematic_experiment(config)
    assert dut["sim_time_s"] == pytest.approx(0.5)
    assert dut["final_abs_error"].shape == (6,)
    assert dut["rejected_count"] == 0
    d = dut["logs"]["disturbance"]
    assert 0.005 < d.std() < 0.02  # sigma sqrt(10^0.1) = 0.0112
    assert dut["time_to_1mm"] is None  # 0.5 s is far too short


def test_theorem1_bound_on_synthetic_log():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    lam = np.array([0.0, 1.0, 2.0, 2.0])
    bound, t_e, sigma = theorem1_bound(t, lam, initial_error=1.0, gain=0.5)
    # T_e = 2: 1 / (0.5 * 2) + 2 = 3; T_e = 1: 1/(0.5*1) + 1 = 3 too; takes the first.
    assert bound == pytest.approx(3.0) and sigma in (1.0, 2.0)
    assert theorem1_bound(t, np.zeros(4), 1.0, 0.5) == (None, None, None)


def test_diagram_script_smoke(tmp_path):
    spec = importlib.util.spec_from_file_location(
        "kinematic_estimation", ROOT / "diagrams" / "kinematic_estimation.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = tmp_path / "out"
    assert module.main(["--out", str(out), "--duration", "0.3", "--jobs", "1"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics["runs"]) == {
        "ft",
        "gradient",
        "ft_sigma_0.005",
        "ft_sigma_0.01",
        "ft_sigma_0.02",
        "position_sigma_0.005",
        "position_sigma_0.01",
        "position_sigma_0.02",
    }
    for entry in metrics["runs"].values():
        assert set(entry) == {
            "final_abs_error",
            "time_to_1mm",
            "theorem1_bound",
            "wall_time_s",
            "sim_time_s",
        }
        assert len(entry["final_abs_error"]) == 6
        assert entry["sim_time_s"] == pytest.approx(0.3)
    assert metrics["parameter_names"] == ["a1", "a3", "a5", "d3", "d5", "d7"]
    np.testing.assert_allclose(metrics["theta_true"], BAXTER_DH.theta)
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert "fig04_joint_velocities.png" in pngs
    assert "fig07_lambda_min_D.png" in pngs
    assert len([p for p in pngs if "sigma" in p]) == 6
    assert not list(tmp_path.glob(".out.partial-*"))


def test_paper_ft_run_pins_the_reproduction():
    # The full 40-s paper run (diagrams/kinematic_estimation.yaml, FT law):
    # measured max final |theta_hat - theta| 3.9e-11 m.
    config = load_kinematic_config(YAML)
    assert config.estimator == "ft" and config.duration == 40.0
    dut = run_kinematic_experiment(config)["final_abs_error"]
    assert dut.shape == (6,)
    assert np.abs(dut).max() < 1e-10
