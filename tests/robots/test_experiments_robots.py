"""The experiments on arms other than Baxter: robot: in the configs, any N."""

import importlib.metadata
import json

import numpy as np
import pytest

from drakeft import cli
from drakeft.excitation import FourierExcitation
from drakeft.experiments.dynamic import (
    DynamicExperimentConfig,
    DynamicFiniteTime,
    Pid,
    make_dynamic_diagram,
    robot_of,
    run_dynamic_experiment,
)
from drakeft.experiments.kinematic import (
    KinematicExperimentConfig,
    kinematic_chain,
    resolve_config,
    run_kinematic_experiment,
)
from drakeft.robots import load_robot


def _has_erd() -> bool:
    try:
        importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        return False
    return True


needs_erd = pytest.mark.skipif(
    not _has_erd(), reason='needs example-robot-data: pip install -e ".[robots]"'
)


def _excitation(name: str, path, seed: int = 0) -> str:
    """A small 5-harmonic excitation (period 2 s) from q = 0 (FourierExcitation
    files start at q(0) = 0)."""
    model = load_robot(name)
    rng = np.random.default_rng(seed)
    n = model.num_joints
    k = np.arange(1, 6)
    a = 0.25 * rng.standard_normal((n, 5)) / k
    b = 0.25 * rng.standard_normal((n, 5)) / k
    offset = (b / (np.pi * k)).sum(axis=1)
    FourierExcitation(a, b, offset, 2.0).save(path)
    return str(path)


def _gains(name: str, time_step: float):
    """K1 = 2 omega diag(M(q_ready)), h lambda_max(M^-1 1.16 K1) = 0.5 (the
    default-gain rule's form), K2 = 0.08 K1."""
    model = load_robot(name)
    M = model.mass_matrix(model.q_ready)
    d = np.diag(M)
    s = 1 / np.sqrt(d)
    coupling = 1 / np.linalg.eigvalsh(s[:, None] * M * s[None, :])[0]
    omega = 0.5 / (2 * time_step * 1.16 * coupling)
    K1 = 2 * omega * d
    return K1.tolist(), (0.08 * K1).tolist()


@needs_erd
@pytest.mark.parametrize("name, dof, num_base", [("panda", 7, 43), ("kinova", 6, 36)])
def test_estimator_converges_on_another_arm(tmp_path, name, dof, num_base):
    """PID tracks, the FT estimator observes: exact data give Q B_c -> Phi_r.

    The estimator reads the saturated torque (the plant clamps at its effort
    limits too); wired to the unclipped command it ends ~10^2 off on Panda.
    """
    K1, _ = _gains(name, 5e-4)
    config = DynamicExperimentConfig(
        robot=name,
        duration=1.5,
        K1=K1,
        controller=Pid(),
        estimator=DynamicFiniteTime(initial_information=1e-6),
        excitation_file=_excitation(name, tmp_path / "exc.yaml"),
    )
    dut = run_dynamic_experiment(config)
    m = dut.metrics
    assert (m["robot"], m["num_joints"], m["num_base"]) == (name, dof, num_base)
    assert dut.q.shape[1] == dof and dut.qb.shape[1] == num_base
    # The arm starts on the reference, and tracks it.
    np.testing.assert_allclose(dut.q[0], dut.q_d[0], atol=1e-12)
    assert m["tracking_rmse_overall"] < 0.05
    assert m["estimator_holds"] == 0
    assert m["final_qb_rel_error"] < 1e-3, m["final_qb_rel_error"]


@needs_erd
@pytest.mark.parametrize("name", ["panda", "ur5"])
def test_ft_controller_runs_on_another_arm(tmp_path, name):
    K1, K2 = _gains(name, 5e-4)
    config = DynamicExperimentConfig(
        robot=name,
        duration=0.2,
        K1=K1,
        excitation_file=_excitation(name, tmp_path / "exc.yaml"),
    )
    config.controller.K2 = K2
    with pytest.raises(ValueError, match="controller.adaptation_gain"):
        make_dynamic_diagram(config)  # the rule's Gamma_d is for its own K1
    config.controller.adaptation_gain = 1.0
    diagram, parts = make_dynamic_diagram(config)
    assert not parts.controller.HasAnyDirectFeedthrough()
    assert parts.controller.num_parameters == robot_of(config).base.num_base
    r = run_dynamic_experiment(config)
    assert np.isfinite(r.phi_hat).all() and np.isfinite(r.tau).all()


@needs_erd
def test_pid_on_a_six_joint_arm(tmp_path):
    exc = _excitation("ur5", tmp_path / "exc.yaml")
    K1, K2 = _gains("ur5", 5e-4)
    config = DynamicExperimentConfig(
        robot="ur5", duration=0.3, K1=K1, excitation_file=exc, controller="pid"
    )
    assert isinstance(config.controller, Pid)
    diagram, parts = make_dynamic_diagram(config)
    assert parts.gains.kp.shape == (6,)
    r = run_dynamic_experiment(config)
    assert np.isfinite(r.q).all() and r.phi_hat is None
    assert robot_of(config).num_joints == 6


@needs_erd
def test_cli_run_with_robot_mapping(tmp_path):
    """robot: as a mapping naming a URDF file; the URDF path is relative to the
    YAML file."""
    model = load_robot("ur5")
    exc = _excitation("ur5", tmp_path / "exc.yaml")
    K1, K2 = _gains("ur5", 5e-4)
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(open(model.config.urdf).read())
    path = tmp_path / "run.yaml"
    path.write_text(
        "experiment: dynamic\n"
        f"robot: {{urdf: arm.urdf, end_effector: {model.end_effector}}}\n"
        f"excitation_file: {exc}\n"
        f"K1: {K1}\n"
        f"controller: !AdaptiveFiniteTime {{K2: {K2}, adaptation_gain: 1.0}}\n"
    )
    out = tmp_path / "out"
    assert cli.main(["run", str(path), "--out", str(out), "--duration", "0.2"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["num_joints"] == 6 and metrics["num_base"] == 36
    assert metrics["robot"] == "arm"
    # robot: FILE.urdf (or a RobotConfig YAML file), relative to the config.
    path.write_text(
        "experiment: dynamic\nrobot: arm.urdf\n"
        f"excitation_file: {exc}\nK1: {K1}\ncontroller: !Pid {{}}\n"
    )
    assert cli.main(["run", str(path), "--out", str(out), "--duration", "0.1"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert (metrics["robot"], metrics["num_joints"]) == ("arm", 6)


@needs_erd
@pytest.mark.parametrize("estimator", ["ft", "position"])
def test_kinematic_experiment_on_another_arm(estimator):
    """robot: ur5 with the paper's kinematic setup: its URDF joint-frame chain,
    the arm-dependent fields from the robot, and T = D theta to rounding (the
    filtered form, and the position form that needs no filter)."""
    config = KinematicExperimentConfig(robot="ur5", duration=0.5, estimator=estimator)
    chain = kinematic_chain(config.robot)
    resolved = resolve_config(config, chain)
    model = load_robot("ur5")
    assert resolved.kp == [100.0] * 6 and len(resolved.trajectory.offset) == 6
    np.testing.assert_array_equal(resolved.trajectory.offset, model.q_ready)
    np.testing.assert_allclose(
        np.asarray(resolved.initial_estimate) - chain.theta, 0.05, atol=1e-15
    )
    dut = run_kinematic_experiment(config)
    assert (dut["robot"], dut["num_joints"]) == ("ur5", 6)
    assert dut["num_parameters"] == chain.num_parameters
    assert dut["logs"]["q"].shape[1] == 6
    assert dut["max_residual"] < 1e-9
    # The implicit FT law never moves theta_hat away from theta.
    assert dut["max_error_growth"] < 1e-12
