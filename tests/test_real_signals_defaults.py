"""Issue 20: real signals by default.

- the controller compensates what the estimator identifies (friction and
  armature feedforward from the estimate, JointTermFeedforward);
"""

import json

import numpy as np
import pytest

from drakeft import cli
from drakeft.dynamics import BaseParameters, DynamicRegressor, JointModel
from drakeft.experiments.dynamic import DynamicExperimentConfig, make_dynamic_diagram
from drakeft.experiments.dynamic.build import robot_of
from drakeft.experiments.dynamic.config import AdaptiveFiniteTime, FrictionConfig
from drakeft.systems.controllers import JointTermFeedforward

VISCOUS = [1.0, 1.0, 0.5, 0.5, 0.2, 0.2, 0.05]
COULOMB = [0.5, 0.5, 0.3, 0.3, 0.1, 0.1, 0.05]
ARMATURE = [0.05, 0.05, 0.02, 0.02, 0.005, 0.005, 0.005]
FRICTION = FrictionConfig(viscous=VISCOUS, coulomb=COULOMB, coulomb_velocity=0.05)


# ---------------------------------------------------------------- item 3


@pytest.fixture(scope="module")
def baxter_terms():
    """The Baxter model with viscous, Coulomb and armature columns, reduced."""
    robot = robot_of(DynamicExperimentConfig())
    jm = JointModel(viscous=True, coulomb=True, armature=True, coulomb_velocity=0.05)
    model = DynamicRegressor(robot.model.regressor, jm)
    base = BaseParameters.from_regressor(model, num_samples=200, seed=0)
    phi = np.concatenate([robot.phi, VISCOUS, COULOMB, ARMATURE])
    return model, base, phi


def test_joint_term_feedforward_is_the_models_joint_columns_at_the_reference(
    baxter_terms,
):
    """The block's discrete update against the model's own regressor: the
    joint-term columns of Y(q, qdot_r, qddot_r) times the true parameters, with
    an armature merged into an inertial base parameter left to the controller."""
    model, base, phi = baxter_terms
    n, lam, h = 7, 5.0, 5e-4
    dut = JointTermFeedforward(model, base, lambda_=lam, time_step=h)
    assert not dut.HasAnyDirectFeedthrough()
    names = dut.law.parameter_names
    assert any(s.startswith("fv(") for s in names)
    assert any(s.startswith("fc(") for s in names)
    assert any(s.startswith("Ia(") for s in names)
    theta = base.project(phi)
    cols = np.asarray(base.column_indices)
    joint_cols = [int(c) for c in cols if c >= 10 * n]
    rng = np.random.default_rng(1)
    context = dut.CreateDefaultContext()
    for _ in range(20):
        q, v, q_d, v_d, qdd_d = (rng.uniform(-1, 1, n) for _ in range(5))
        dut.get_input_port_estimated_state().FixValue(context, np.r_[q, v])
        dut.get_input_port_desired_state().FixValue(context, np.r_[q_d, v_d])
        dut.get_input_port_desired_acceleration().FixValue(context, qdd_d)
        dut.get_input_port_estimator().FixValue(context, theta)
        update = dut.EvalUniquePeriodicDiscreteUpdate(context)
        tau = update.get_vector(0).CopyToVector()
        v_r = v_d - lam * (q - q_d)
        vdot_r = qdd_d - lam * (v - v_d)
        Y = model.regressor(q, v_r, vdot_r)
        expected = Y[:, joint_cols] @ phi[joint_cols]
        np.testing.assert_allclose(tau, expected, rtol=1e-12, atol=1e-12)
        # the merged armature (joint 1: Izz + Ia) is not repeated here
        merged = [c for c in model.term_indices("armature") if c not in joint_cols]
        assert merged, "expected the base joint's armature to be merged"


def test_no_feedforward_without_joint_terms_or_when_opted_out():
    _, parts = make_dynamic_diagram(DynamicExperimentConfig(duration=0.1))
    assert parts.feedforward is None
    off = DynamicExperimentConfig(
        duration=0.1,
        friction=FRICTION,
        controller=AdaptiveFiniteTime(compensate_joint_terms=False),
    )
    assert make_dynamic_diagram(off)[1].feedforward is None
    on = DynamicExperimentConfig(duration=0.1, friction=FRICTION)
    ff = make_dynamic_diagram(on)[1].feedforward
    assert ff is not None
    assert len(ff.law.parameter_names) == 14  # fv and fc of 7 joints


def test_friction_is_compensated_in_closed_loop(tmp_path, capsys):
    """Baxter, friction in the plant, ideal sensors, defaults: once the
    estimator has the friction, tracking is as good as without friction
    (1e-5 rad on this run; 5e-3 rad with the inertial feedforward only)."""
    config = tmp_path / "friction.yaml"
    config.write_text(
        "experiment: dynamic\n"
        "robot: {name: baxter}\n"
        f"friction: {{viscous: {VISCOUS}, coulomb: {COULOMB}, "
        "coulomb_velocity: 0.05}\n"
    )
    out = tmp_path / "out"
    code = cli.main(["run", str(config), "--out", str(out), "--duration", "8"])
    assert code == 0, capsys.readouterr().err
    m = json.loads((out / "metrics.json").read_text())
    assert m["tracking_rmse_overall"] < 5e-5
    assert m["estimator_final_rel_error"] < 1e-3
