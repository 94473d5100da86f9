"""The Baxter model against the published facts it was built from."""

import json

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    BallRpyJoint,
    BodyIndex,
    RevoluteJoint,
    SpatialInertia,
)
from pydrake.systems.framework import DiagramBuilder

from drakeft import models

FACTS = json.loads(models.baxter_facts_path().read_text())


@pytest.fixture(scope="module")
def dut():
    return models.make_baxter_plant()


def test_facts_copy_matches_shared():
    shared = (
        models.models_dir().parent.parent / "shared/baxter/baxter_left_arm_facts.json"
    )
    if not shared.is_file():
        pytest.skip("../shared is not beside this checkout")
    assert json.loads(shared.read_text()) == FACTS


def test_masses_coms_inertias_match_facts(dut):
    context = dut.CreateDefaultContext()
    links = {link["name"]: link for link in FACTS["links"]}
    moving = FACTS["mass_summary"]["moving_arm_links"]
    total = 0.0
    for name in moving:
        inertial = links[name]["inertial"]
        body = dut.GetBodyByName(name)
        M_BBo_B = body.CalcSpatialInertiaInBodyFrame(context)
        assert M_BBo_B.get_mass() == pytest.approx(inertial["mass"], rel=0, abs=1e-15)
        np.testing.assert_allclose(
            M_BBo_B.get_com(), inertial["origin_xyz"], rtol=0, atol=1e-15
        )
        assert np.allclose(inertial["origin_rpy"], 0.0)
        I_BBcm_B = M_BBo_B.Shift(M_BBo_B.get_com()).CalcRotationalInertia()
        I = I_BBcm_B.CopyToFullMatrix3()
        expected = np.array(
            [
                [inertial["ixx"], inertial["ixy"], inertial["ixz"]],
                [inertial["ixy"], inertial["iyy"], inertial["iyz"]],
                [inertial["ixz"], inertial["iyz"], inertial["izz"]],
            ]
        )
        np.testing.assert_allclose(I, expected, rtol=0, atol=1e-14)
        total += M_BBo_B.get_mass()
    # Dummy links are dropped: the moving mass is the published 19.71082 kg.
    assert total == pytest.approx(FACTS["mass_summary"]["moving_arm_mass"], abs=1e-12)
    world_mass = sum(
        dut.get_body(BodyIndex(b)).default_mass()
        for b in range(1, dut.num_bodies())  # 0 is the world
        if dut.get_body(BodyIndex(b)).name() not in moving
    )
    assert world_mass == 0.0


def test_seven_actuated_joints_with_published_limits(dut):
    assert dut.num_positions() == 7
    assert dut.num_velocities() == 7
    assert dut.num_actuated_dofs() == 7
    joints = {j["name"]: j for j in FACTS["joints"]}
    for k, name in enumerate(models.BAXTER_JOINTS):
        joint = dut.GetJointByName(name)
        assert isinstance(joint, RevoluteJoint)
        assert joint.position_start() == k
        lim = joints[name]["limit"]
        assert joint.position_lower_limits()[0] == lim["lower"]
        assert joint.position_upper_limits()[0] == lim["upper"]
        assert joint.velocity_upper_limits()[0] == lim["velocity"]
        assert joint.velocity_lower_limits()[0] == -lim["velocity"]
        np.testing.assert_array_equal(joint.revolute_axis(), [0, 0, 1])
        actuator = dut.get_joint_actuator(dut.GetJointActuatorIndices()[k])
        assert actuator.joint().name() == name
        assert actuator.effort_limit() == lim["effort"]
        assert joint.default_damping() == 0.0


def test_frames_and_gravity(dut):
    context = dut.CreateDefaultContext()
    X_MF = dut.CalcRelativeTransform(
        context, dut.GetFrameByName("left_arm_mount"), dut.GetFrameByName("dh_frame_0")
    )
    np.testing.assert_allclose(X_MF.translation(), [0.055695, 0, 0.281388], atol=1e-15)
    np.testing.assert_allclose(X_MF.rotation().matrix(), np.eye(3), atol=1e-15)
    assert dut.GetFrameByName("left_hand").body().name() == "left_hand"
    np.testing.assert_allclose(dut.gravity_field().gravity_vector(), [0, 0, -9.81])
    # Welded at the mount: left_arm_mount is fixed to the world.
    X_WM = dut.CalcRelativeTransform(
        context, dut.world_frame(), dut.GetFrameByName("left_arm_mount")
    )
    np.testing.assert_allclose(X_WM.GetAsMatrix4(), np.eye(4), atol=1e-15)


def test_add_baxter_to_builder():
    builder = DiagramBuilder()
    instance = models.add_baxter(builder)
    plant = builder.GetSubsystemByName("plant")
    assert plant.GetModelInstanceName(instance) == models.BAXTER_MODEL_NAME
    assert not plant.is_finalized()
    plant.Finalize()
    assert plant.num_positions() == 7


def test_add_baxter_bad_input():
    with pytest.raises(ValueError, match="MultibodyPlant or a DiagramBuilder"):
        models.add_baxter("plant")
    plant = models.make_baxter_plant()
    with pytest.raises(ValueError, match="already finalized"):
        models.add_baxter(plant)
    with pytest.raises(ValueError, match="time_step"):
        models.make_baxter_plant(time_step=-1.0)


def test_serial_chain_joints_baxter(dut):
    names = [j.name() for j in models.serial_chain_joints(dut)]
    assert names == list(models.BAXTER_JOINTS)


def test_serial_chain_rejects_non_serial_models():
    plant = MultibodyPlant(0.0)
    M = SpatialInertia.SolidSphereWithMass(1.0, 0.1)
    a = plant.AddRigidBody("a", M)
    b = plant.AddRigidBody("b", M)
    plant.AddJoint(RevoluteJoint("ja", plant.world_frame(), a.body_frame(), [0, 0, 1]))
    plant.AddJoint(RevoluteJoint("jb", plant.world_frame(), b.body_frame(), [0, 0, 1]))
    with pytest.raises(ValueError, match="not finalized|must be finalized"):
        models.serial_chain_joints(plant)
    plant.Finalize()
    with pytest.raises(ValueError, match="not a serial chain"):
        models.serial_chain_joints(plant)

    plant = MultibodyPlant(0.0)
    a = plant.AddRigidBody("a", M)
    plant.AddJoint(BallRpyJoint("ball", plant.world_frame(), a.body_frame()))
    plant.Finalize()
    with pytest.raises(ValueError, match="only revolute and prismatic"):
        models.serial_chain_joints(plant)

    plant = MultibodyPlant(0.0)
    plant.AddRigidBody("free", M)
    plant.Finalize()
    with pytest.raises(ValueError, match="not fixed-base"):
        models.serial_chain_joints(plant)
