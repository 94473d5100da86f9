"""DHChain against the MultibodyPlant's frame poses and Jacobians (the oracle)."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    JacobianWrtVariable,
    PrismaticJoint,
    RevoluteJoint,
    SpatialInertia,
)

from drakeft import models
from drakeft.kinematics import (
    BAXTER_DH,
    PAPER_TABLE_II_THETA,
    DHChain,
    JointFrameChain,
    batch_least_squares,
    batch_ls_final_abs_error,
    position_measurements,
)

NUM_SAMPLES = 200
TOL = 1e-9


def _oracle(plant, frame_0, frame_E, q, qdot):
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    p_0E = plant.CalcRelativeTransform(context, frame_0, frame_E).translation()
    Js = plant.CalcJacobianTranslationalVelocity(
        context, JacobianWrtVariable.kV, frame_E, [0, 0, 0], frame_0, frame_0
    )
    return p_0E, Js, Js @ qdot


def _check_identities(dut, plant, frame_0, frame_E, qs, qdots):
    worst = dict(position=0.0, regressor=0.0, velocity=0.0, jacobian=0.0)
    for q, qdot in zip(qs, qdots, strict=True):
        p_0E, J, v = _oracle(plant, frame_0, frame_E, q, qdot)
        W, x0 = dut.position_regressor(q)
        R = dut.velocity_regressor(q, qdot)
        worst["position"] = max(worst["position"], np.abs(dut.position(q) - p_0E).max())
        worst["regressor"] = max(
            worst["regressor"], np.abs(W @ dut.theta + x0 - p_0E).max()
        )
        v_dut = R @ dut.theta + dut.velocity_offset(q, qdot)
        worst["velocity"] = max(worst["velocity"], np.abs(v_dut - v).max())
        worst["jacobian"] = max(worst["jacobian"], np.abs(dut.jacobian(q) - J).max())
    for key, value in worst.items():
        assert value < TOL, (key, value)
    return worst


@pytest.fixture(scope="module")
def baxter():
    plant = models.make_baxter_plant()
    return plant, plant.GetFrameByName("dh_frame_0"), plant.GetFrameByName("left_hand")


def _random_states(plant, rng, n):
    lo, hi = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    vmax = plant.GetVelocityUpperLimits()
    return rng.uniform(lo, hi, (n, lo.size)), rng.uniform(-vmax, vmax, (n, lo.size))


def test_baxter_dh_matches_plant(baxter):
    plant, frame_0, frame_E = baxter
    qs, qdots = _random_states(plant, np.random.default_rng(0), NUM_SAMPLES)
    worst = _check_identities(BAXTER_DH, plant, frame_0, frame_E, qs, qdots)
    print("worst Baxter mismatch (m, m/s):", worst)


def test_baxter_velocity_regressor_is_eq3(baxter):
    """For Baxter every non-zero length is unknown: xdot = R(q, qdot) theta exactly."""
    plant, frame_0, frame_E = baxter
    qs, qdots = _random_states(plant, np.random.default_rng(1), NUM_SAMPLES)
    for q, qdot in zip(qs, qdots, strict=True):
        _, _, v = _oracle(plant, frame_0, frame_E, q, qdot)
        np.testing.assert_allclose(
            BAXTER_DH.velocity_regressor(q, qdot) @ BAXTER_DH.theta, v, rtol=0, atol=TOL
        )
        np.testing.assert_array_equal(BAXTER_DH.velocity_offset(q, qdot), 0.0)


def test_baxter_table_ii():
    assert BAXTER_DH.parameter_names == ["a1", "a3", "a5", "d3", "d5", "d7"]
    np.testing.assert_allclose(
        BAXTER_DH.theta, [0.069, 0.069, 0.01, 0.36442, 0.37429, 0.229525], atol=1e-15
    )
    # The paper's nominal values are within 0.1 mm of the model (NOTES.md).
    assert np.abs(BAXTER_DH.theta - PAPER_TABLE_II_THETA).max() < 1e-4
    np.testing.assert_allclose(
        BAXTER_DH.alpha, np.pi / 2 * np.array([0, -1, 1, -1, 1, -1, 1]), atol=0
    )


def _random_chain(rng, n, num_unknown):
    alpha = rng.choice([0.0, np.pi / 2, -np.pi / 2], n) + rng.normal(0, 0.3, n)
    unknown = tuple(sorted(rng.choice(2 * n, num_unknown, replace=False)))
    return DHChain(
        alpha=alpha,
        a=rng.uniform(-0.4, 0.4, n),
        d=rng.uniform(-0.4, 0.4, n),
        theta_offset=rng.uniform(-np.pi, np.pi, n),
        unknown=unknown,
        tool=rng.uniform(-0.1, 0.1, 3),
    )


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_5_joint_chain_matches_plant(seed):
    rng = np.random.default_rng(100 + seed)
    dut = _random_chain(rng, 5, num_unknown=[10, 4, 7][seed])
    plant = MultibodyPlant(0.0)
    models.add_dh_chain(plant, dut)
    plant.Finalize()
    qs = rng.uniform(-np.pi, np.pi, (NUM_SAMPLES, 5))
    qdots = rng.uniform(-2, 2, (NUM_SAMPLES, 5))
    _check_identities(
        dut,
        plant,
        plant.GetFrameByName("dh_frame_0"),
        plant.GetFrameByName("end_effector"),
        qs,
        qdots,
    )


def test_velocity_regressor_is_time_derivative_of_position_regressor():
    """R(q, qdot) = dW/dt, checked by central differences along q(t) = q + t qdot."""
    rng = np.random.default_rng(7)
    dut = _random_chain(rng, 5, 6)
    q, qdot = rng.normal(size=5), rng.normal(size=5)
    h = 1e-6
    W_plus, x_plus = dut.position_regressor(q + h * qdot)
    W_minus, x_minus = dut.position_regressor(q - h * qdot)
    np.testing.assert_allclose(
        dut.velocity_regressor(q, qdot), (W_plus - W_minus) / (2 * h), atol=1e-8
    )
    np.testing.assert_allclose(
        dut.velocity_offset(q, qdot), (x_plus - x_minus) / (2 * h), atol=1e-8
    )


def test_bad_input():
    with pytest.raises(ValueError, match="inconsistent lengths"):
        DHChain(
            alpha=np.zeros(3),
            a=np.zeros(2),
            d=np.zeros(3),
            theta_offset=np.zeros(3),
            unknown=(),
        )
    with pytest.raises(ValueError, match="outside"):
        DHChain(
            alpha=np.zeros(2),
            a=np.zeros(2),
            d=np.zeros(2),
            theta_offset=np.zeros(2),
            unknown=(4,),
        )
    with pytest.raises(ValueError, match="repeated"):
        DHChain(
            alpha=np.zeros(2),
            a=np.zeros(2),
            d=np.zeros(2),
            theta_offset=np.zeros(2),
            unknown=(1, 1),
        )
    with pytest.raises(ValueError, match="tool"):
        DHChain(
            alpha=np.zeros(2),
            a=np.zeros(2),
            d=np.zeros(2),
            theta_offset=np.zeros(2),
            unknown=(),
            tool=np.zeros(2),
        )
    with pytest.raises(ValueError, match="q must have shape"):
        BAXTER_DH.position(np.zeros(6))
    with pytest.raises(ValueError, match="q has non-finite"):
        BAXTER_DH.position_regressor(np.full(7, np.nan))
    with pytest.raises(ValueError, match="qdot must have shape"):
        BAXTER_DH.velocity_regressor(np.zeros(7), np.zeros((7, 1)))
    with pytest.raises(ValueError, match="qdot has non-finite"):
        BAXTER_DH.velocity_regressor(np.zeros(7), np.array([0, 0, 0, np.inf, 0, 0, 0]))
    with pytest.raises(ValueError, match="theta must have shape"):
        BAXTER_DH.position(np.zeros(7), np.zeros(5))


# ------------------------------------------------------------ JointFrameChain
def _frame_oracle(plant, context, frame_0, frame_E, q, qdot):
    """p_0E (CalcPointsPositions), J (translational Jacobian) and J qdot."""
    plant.SetPositions(context, q)
    p_0E = plant.CalcPointsPositions(context, frame_E, np.zeros(3), frame_0).ravel()
    J = plant.CalcJacobianTranslationalVelocity(
        context, JacobianWrtVariable.kV, frame_E, np.zeros(3), frame_0, frame_0
    )
    return p_0E, J, J @ qdot


def _check_frame_chain(dut, plant, base, end_effector, seed, context=None):
    context = plant.CreateDefaultContext() if context is None else context
    frame_0 = plant.GetFrameByName(base)
    frame_E = plant.GetFrameByName(end_effector)
    lo, hi = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    lo, hi = np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi)
    rng = np.random.default_rng(seed)
    worst = dict(position=0.0, velocity=0.0, jacobian=0.0, pose=0.0)
    for _ in range(NUM_SAMPLES):
        q = rng.uniform(lo, hi)
        qdot = rng.normal(size=q.size)
        p_0E, J, v = _frame_oracle(plant, context, frame_0, frame_E, q, qdot)
        W, x0, R, v0 = dut.regressors(q, qdot)
        worst["position"] = max(
            worst["position"], np.abs(W @ dut.theta + x0 - p_0E).max()
        )
        worst["velocity"] = max(worst["velocity"], np.abs(R @ dut.theta + v0 - v).max())
        worst["jacobian"] = max(worst["jacobian"], np.abs(dut.jacobian(q) - J).max())
        # Second oracle for the position: the body poses in the world.
        X_WB0 = plant.EvalBodyPoseInWorld(context, frame_0.body())
        X_WBE = plant.EvalBodyPoseInWorld(context, frame_E.body())
        X_W0 = X_WB0 @ frame_0.GetFixedPoseInBodyFrame()
        p_WE = X_WBE @ frame_E.GetFixedPoseInBodyFrame().translation()
        worst["pose"] = max(
            worst["pose"], np.abs(X_W0.inverse() @ p_WE - dut.position(q)).max()
        )
    for key, value in worst.items():
        assert value < TOL, (key, value)
    return worst


@pytest.fixture(scope="module")
def arms():
    from arm_plants import make_arm_plant

    out = {"baxter": (models.make_baxter_plant(), "dh_frame_0", "left_hand")}
    for name in ("panda", "ur5", "kinova", "xarm7"):
        out[name] = make_arm_plant(name)
    return out


#: Identifiable combinations of the 3 (N + 1) joint-origin translations.
EXPECTED_COUNTS = {
    "baxter": (17, 24),
    "panda": (17, 24),
    "ur5": (15, 21),
    "kinova": (15, 21),
    "xarm7": (17, 24),
}


@pytest.mark.parametrize("name", list(EXPECTED_COUNTS))
def test_joint_frame_chain_matches_plant(arms, name):
    plant, base, end_effector = arms[name]
    dut = JointFrameChain(plant, base, end_effector)
    assert (dut.num_parameters, len(dut.standard_names)) == EXPECTED_COUNTS[name]
    assert len(dut.parameter_names) == dut.num_parameters
    worst = _check_frame_chain(dut, plant, base, end_effector, seed=3)
    print(f"{name}: h = {dut.num_parameters}, worst mismatch (m, m/s):", worst)


@pytest.mark.parametrize("name", ["baxter", "panda", "ur5"])
def test_joint_frame_chain_is_linear_in_the_joint_origins(arms, name):
    """W(q) does not depend on the translations: the nominal W times the
    combinations of perturbed joint origins gives the perturbed plant's position."""
    plant, base, end_effector = arms[name]
    nominal = JointFrameChain(plant, base, end_effector)
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(11)
    for index in plant.GetJointIndices():
        frame = plant.get_joint(index).frame_on_parent()
        if isinstance(frame, FixedOffsetFrame):
            X = frame.GetPoseInParentFrame(context)
            frame.SetPoseInParentFrame(
                context,
                RigidTransform(
                    X.rotation(), X.translation() + rng.uniform(-0.05, 0.05, 3)
                ),
            )
    perturbed = JointFrameChain(plant, base, end_effector, plant_context=context)
    moved = np.abs(perturbed.standard_theta - nominal.standard_theta).max()
    assert moved > 0.01
    theta = nominal.project(perturbed.standard_theta)
    np.testing.assert_allclose(theta, perturbed.theta, rtol=0, atol=1e-14)
    assert np.abs(theta - nominal.theta).max() > 0.01
    frame_0 = plant.GetFrameByName(base)
    frame_E = plant.GetFrameByName(end_effector)
    for _ in range(50):
        q = rng.uniform(-1.5, 1.5, plant.num_positions())
        plant.SetPositions(context, q)
        p_0E = plant.CalcPointsPositions(context, frame_E, np.zeros(3), frame_0).ravel()
        W, x0 = nominal.position_regressor(q)
        np.testing.assert_allclose(W @ theta + x0, p_0E, rtol=0, atol=TOL)
        # ... and the nominal theta does not (the test can fail).
        assert np.abs(W @ nominal.theta + x0 - p_0E).max() > 1e-4


def _random_mixed_chain_plant(rng, n):
    """Revolute and prismatic joints with random axes, origins and rotations."""
    plant = MultibodyPlant(0.0)
    parent = plant.world_frame()
    plant.AddFrame(
        FixedOffsetFrame(
            "base", plant.world_frame(), RigidTransform(rng.uniform(-1, 1, 3))
        )
    )
    kinds = ["prismatic"] + list(
        rng.choice(["revolute", "prismatic"], n - 1, p=[0.7, 0.3])
    )
    for i, kind in enumerate(kinds):
        body = plant.AddRigidBody(
            f"link{i}", SpatialInertia.SolidSphereWithMass(1.0, 0.1)
        )
        X = RigidTransform(
            RotationMatrix(RollPitchYaw(rng.uniform(-3, 3, 3))),
            rng.uniform(-0.3, 0.3, 3),
        )
        F = plant.AddFrame(FixedOffsetFrame(f"joint{i}_parent", parent, X))
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        cls = RevoluteJoint if kind == "revolute" else PrismaticJoint
        plant.AddJoint(cls(f"joint{i}", F, body.body_frame(), axis))
        parent = body.body_frame()
    plant.AddFrame(
        FixedOffsetFrame(
            "tool",
            parent,
            RigidTransform(
                RotationMatrix(RollPitchYaw(rng.uniform(-3, 3, 3))),
                rng.uniform(-0.2, 0.2, 3),
            ),
        )
    )
    plant.Finalize()
    return plant


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_joint_frame_chain_random_mixed_chain(seed):
    rng = np.random.default_rng(200 + seed)
    plant = _random_mixed_chain_plant(rng, 6)
    dut = JointFrameChain(plant, "base", "tool")
    _check_frame_chain(dut, plant, "base", "tool", seed)
    # R = dW/dt and v0 = dx0/dt along q(t) = q + t qdot (central differences).
    q, qdot = rng.normal(size=6), rng.normal(size=6)
    h = 1e-6
    W_plus, x_plus = dut.position_regressor(q + h * qdot)
    W_minus, x_minus = dut.position_regressor(q - h * qdot)
    np.testing.assert_allclose(
        dut.velocity_regressor(q, qdot), (W_plus - W_minus) / (2 * h), atol=1e-8
    )
    np.testing.assert_allclose(
        dut.velocity_offset(q, qdot), (x_plus - x_minus) / (2 * h), atol=1e-8
    )
    assert np.abs(dut.velocity_offset(q, qdot)).max() > 1e-3  # prismatic joints


def test_joint_frame_chain_bad_input(arms):
    plant, base, end_effector = arms["baxter"]
    with pytest.raises(ValueError, match="no frame named 'nope'"):
        JointFrameChain(plant, "nope", end_effector)
    with pytest.raises(ValueError, match="base_frame 'left_upper_shoulder'.*moves"):
        JointFrameChain(plant, "left_upper_shoulder", end_effector)
    with pytest.raises(ValueError, match="not moved by the last joint 'left_w2'"):
        JointFrameChain(plant, base, "left_lower_elbow")
    unfinalized = MultibodyPlant(0.0)
    with pytest.raises(ValueError, match="finalized"):
        JointFrameChain(unfinalized, base, end_effector)
    dut = JointFrameChain(plant, base, end_effector)
    with pytest.raises(ValueError, match="q must have shape"):
        dut.position(np.zeros(6))
    with pytest.raises(ValueError, match="theta must have shape"):
        dut.position(np.zeros(7), np.zeros(3))


def test_batch_least_squares_recovers_theta_and_rejects_rank_deficiency():
    rng = np.random.default_rng(5)
    W = rng.normal(size=(200, 3, 4))
    theta = rng.normal(size=4)
    y = W @ theta + 1e-3 * rng.normal(size=(200, 3))
    dut = batch_least_squares(W, y)
    # Closed form: the normal equations.
    A = W.reshape(-1, 4)
    np.testing.assert_allclose(
        dut, np.linalg.solve(A.T @ A, A.T @ y.ravel()), rtol=0, atol=1e-12
    )
    W[:, :, 3] = W[:, :, 2]
    with pytest.raises(ValueError, match="rank 3 < 4"):
        batch_least_squares(W, y)
    with pytest.raises(ValueError, match="W must be"):
        batch_least_squares(W, y[:10])


def test_position_measurements_of_exact_data_give_theta(arms):
    plant, base, end_effector = arms["baxter"]
    for dut in (BAXTER_DH, JointFrameChain(plant, base, end_effector)):
        rng = np.random.default_rng(9)
        Q = rng.uniform(-1.5, 1.5, (40, 7))
        X = np.array([dut.position(q) for q in Q])
        W, y = position_measurements(dut, Q, X)
        np.testing.assert_allclose(
            batch_least_squares(W, y), dut.theta, rtol=0, atol=1e-12
        )
        assert batch_ls_final_abs_error(dut, Q, X).max() < 1e-12
        noisy = X + 1e-3 * rng.normal(size=X.shape)
        assert batch_ls_final_abs_error(dut, Q, noisy).max() > 1e-5
