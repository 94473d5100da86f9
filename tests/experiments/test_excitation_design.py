"""Excitation design for any arm, the shipped excitations, and the CLI commands of
the robot layer (drakeft model --robot, drakeft design-excitation)."""

from pathlib import Path

import numpy as np
import pytest
from robots.test_robots import (  # tests/robots (on sys.path: tests/)
    needs_erd,
    write_arm,
)

from drakeft import cli, stability
from drakeft.excitation import (
    FourierExcitation,
    FourierExcitationConfig,
    constrain_coefficients,
    design_excitation,
)
from drakeft.robots import ROBOTS, load_robot

EXCITATIONS = Path(__file__).resolve().parents[2] / "diagrams" / "excitations"


def test_constraints_start_at_rest_at_the_given_pose():
    rng = np.random.default_rng(0)
    q0 = np.array([0.3, -1.2, 2.0])
    a, b, offset = constrain_coefficients(
        rng.normal(size=(3, 4)), rng.normal(size=(3, 4)), 2 * np.pi / 5, q0
    )
    dut = FourierExcitation(a, b, offset, 5.0)
    q, qd, qdd = dut.evaluate(0.0)
    np.testing.assert_allclose(q, q0, rtol=0, atol=1e-14)
    np.testing.assert_allclose(qd, 0.0, atol=1e-14)
    np.testing.assert_allclose(qdd, 0.0, atol=1e-13)
    # qdot is the derivative of q (central difference)
    t, eps = 1.3, 1e-6
    dq = (dut.evaluate(t + eps)[0] - dut.evaluate(t - eps)[0]) / (2 * eps)
    np.testing.assert_allclose(dq, dut.evaluate(t)[1], rtol=1e-7, atol=1e-8)


def test_config_checks_the_offset_against_the_initial_position():
    a, b, offset = constrain_coefficients(np.ones((2, 3)), np.ones((2, 3)), 1.0)
    good = FourierExcitationConfig(
        period=2 * np.pi, a=a.tolist(), b=b.tolist(), offset=(offset + 1).tolist(),
        initial_position=[1.0, 1.0],
    )  # fmt: skip
    FourierExcitation.from_config(good)
    bad = FourierExcitationConfig(
        period=2 * np.pi, a=a.tolist(), b=b.tolist(), offset=(offset + 1).tolist()
    )
    with pytest.raises(ValueError, match="does not match q"):
        FourierExcitation.from_config(bad)


def test_design_for_a_user_arm_keeps_its_limits(tmp_path):
    model = load_robot(str(write_arm(tmp_path)))
    h = 5e-4
    dut = design_excitation(
        model, time_step=h, num_random=6, num_refine=6, num_samples=100
    )
    traj = dut.trajectory
    np.testing.assert_allclose(traj.evaluate(0.0)[0], model.q_ready, atol=1e-12)
    t = np.linspace(0.0, traj.period, 4000, endpoint=False)
    Q, V, A = traj.evaluate_batch(t)
    assert np.all(Q >= model.position_lower) and np.all(Q <= model.position_upper)
    # scaled on 2000 samples per period: between them a little more
    assert np.all(np.abs(V) <= 0.8 * model.velocity_limit * (1 + 1e-3))
    tau = model.regressor.regressor_batch(Q, V, A) @ model.phi
    # constraints are imposed at 100 samples; between them a few percent more
    assert np.all(np.abs(tau).max(axis=0) <= 0.7 * 1.05 * model.effort_limit)
    assert dut.effort_fraction.max() <= 0.7 * 1.05
    # the reported numbers are those of the trajectory
    S = model.base.reduce(model.regressor.regressor_batch(*traj.evaluate_batch(t[::2])))
    assert dut.cond_fine == pytest.approx(np.linalg.cond(S.reshape(-1, S.shape[-1])))
    rho = stability.closed_loop_spectral_radius(
        model, model.regressor, model.base, dut.gains, h, Q[::20], V[::20], A[::20]
    )
    assert rho <= 1 + stability.RADIUS_TOLERANCE
    assert dut.closed_loop_spectral_radius <= 1 + stability.RADIUS_TOLERANCE
    # saved and loaded back
    path = tmp_path / "x.yaml"
    dut.save(path)
    loaded = FourierExcitation.load(path)
    np.testing.assert_array_equal(loaded.a, traj.a)
    text = path.read_text()
    assert "cond_stacked_base_regressor" in text and "initial_position" in text


@needs_erd
def test_panda_design_avoids_q2_zero():
    model = load_robot("panda")
    dut = design_excitation(model, num_random=4, num_refine=4, num_samples=100)
    Q, _, _ = dut.trajectory.evaluate_batch(np.linspace(0, 5, 2000, endpoint=False))
    assert np.abs(Q[:, 1]).min() > 0.15  # joints 1 and 3 stay apart
    assert dut.max_damping_step_ratio <= 1.25


SHIPPED = sorted(EXCITATIONS.glob("*.yaml"))


def test_every_registered_robot_has_a_shipped_excitation():
    assert sorted(p.stem for p in SHIPPED) == sorted(ROBOTS)


@pytest.mark.parametrize("path", [
    pytest.param(p, marks=[] if p.stem == "baxter" else [needs_erd], id=p.stem)
    for p in SHIPPED
])  # fmt: skip
def test_shipped_excitation(path):
    from pydrake.common.yaml import yaml_load_typed

    config = yaml_load_typed(schema=FourierExcitationConfig, filename=str(path))
    model = load_robot(config.robot)
    traj = FourierExcitation.from_config(config)
    assert traj.num_joints == model.num_joints
    np.testing.assert_allclose(traj.evaluate(0.0)[0], model.q_ready, atol=1e-9)
    t = np.linspace(0.0, traj.period, 2000, endpoint=False)
    Q, V, A = traj.evaluate_batch(t)
    assert np.all(Q >= model.position_lower) and np.all(Q <= model.position_upper)
    assert np.all(np.abs(V) <= model.velocity_limit)
    tau = model.regressor.regressor_batch(Q, V, A) @ model.phi
    assert np.all(np.abs(tau) <= 0.75 * model.effort_limit)
    S = model.base.reduce(model.regressor.regressor_batch(Q, V, A))
    cond = np.linalg.cond(S.reshape(-1, model.base.num_base))
    assert cond == pytest.approx(config.cond_stacked_base_regressor, rel=1e-6)
    gains = stability.default_gains(
        model, config.time_step, (Q[::20], V[::20], A[::20])
    )
    rho = stability.closed_loop_spectral_radius(
        model, model.regressor, model.base, gains, config.time_step,
        Q[::20], V[::20], A[::20],
    )  # fmt: skip
    assert rho <= 1 + stability.RADIUS_TOLERANCE
    assert config.closed_loop_spectral_radius <= 1 + stability.RADIUS_TOLERANCE


def test_shipped_paper_excitation_is_unchanged():
    """The paper reproduction's file keeps q(0) = 0 and its coefficients."""
    path = Path(__file__).resolve().parents[2] / "diagrams" / "dynamic_excitation.yaml"
    traj = FourierExcitation.load(path)
    np.testing.assert_allclose(traj.evaluate(0.0)[0], 0.0, atol=1e-12)
    assert traj.a[0, 0] == -0.021745575052030532


# ------------------------------------------------------------------------------
# CLI
# ------------------------------------------------------------------------------


@needs_erd
def test_model_command_for_a_robot(capsys):
    assert cli.main(["model", "--robot", "panda"]) == 0
    out = capsys.readouterr().out
    assert "panda_joint4 revolute   -3.0718  -0.0698" in out
    assert "70 standard -> 43 base" in out
    assert "damping" in out and "removed" in out


def test_model_command_for_a_user_urdf(tmp_path, capsys):
    assert cli.main(["model", "--robot", str(write_arm(tmp_path))]) == 0
    out = capsys.readouterr().out
    assert "my_arm" in out and "30 standard ->" in out and "actuators added" in out


def test_model_command_bad_robot(capsys):
    assert cli.main(["model", "--robot", "pand"]) == 2
    err = capsys.readouterr().err
    assert err.strip() == (
        "drakeft: bad robot: unknown robot 'pand'; known robots: " + ", ".join(ROBOTS)
    )


def test_design_excitation_command(tmp_path, capsys):
    out = tmp_path / "sub" / "arm.yaml"
    arm = write_arm(tmp_path)
    argv = ["design-excitation", "--robot", str(arm), "--out", str(out)]
    argv += ["--random", "3", "--refine", "2", "--samples", "60"]
    assert cli.main(argv) == 0
    err = capsys.readouterr().err
    assert "cond(S_r stacked)" in err and "spectral radius" in err
    traj = FourierExcitation.load(out)
    np.testing.assert_allclose(
        traj.evaluate(0.0)[0], load_robot(str(arm)).q_ready, atol=1e-12
    )
    assert cli.main(["design-excitation", "--robot", "nope", "--out", str(out)]) == 2
    assert "unknown robot 'nope'" in capsys.readouterr().err


def test_excitation_file_of_a_model(tmp_path):
    assert load_robot("baxter").excitation_file == EXCITATIONS / "baxter.yaml"
    other = load_robot({"name": "baxter", "ready": {"left_e1": 0.5}})
    assert other.excitation_file is None
    assert load_robot(str(write_arm(tmp_path))).excitation_file is None
