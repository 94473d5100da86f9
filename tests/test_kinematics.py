"""DHChain against the MultibodyPlant's frame poses and Jacobians (the oracle)."""

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable

from drakeft import models
from drakeft.kinematics import BAXTER_DH, PAPER_TABLE_II_THETA, DHChain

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
