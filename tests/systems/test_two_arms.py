"""A plant holding Baxter's left arm twice, with non-ideal sensors on one arm
(issue 19, item 7): add_sensors reads that arm's model-instance state, not the
other arm's and not the whole plant's."""

import numpy as np
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.controllers import InverseDynamicsController
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from drakeft import models
from drakeft.systems.sensors import (
    EndEffectorPositionSensor,
    SensorsConfig,
    add_sensors,
)

H = 1e-3
#: Encoder resolution of the measured arm (rad per count).
DELTA = 1e-3
#: Where the second arm's mount is welded (m, in the world frame).
OFFSET = "0 0.8 0"
#: The two arms' initial positions: far apart in every joint.
Q_A = np.full(7, -0.3)
Q_B = np.array([0.4, 0.3, 0.5, 0.6, 0.4, 0.5, 0.3])
#: Each arm is driven by an inverse-dynamics controller of its own towards a
#: pose 0.2 rad away (1/s^2, 1/s).
KP, KD = 100.0, 20.0

NOISY = SensorsConfig(
    encoder_resolution=DELTA,
    velocity="difference",
    torque_noise_sigma=0.05,
    torque_bias=0.5,
    delay_steps=1,
    seed=7,
)


def two_arm_plant():
    """(plant, builder, arm A, arm B): Baxter's left arm at the origin and a
    second copy (auto-renamed) welded at OFFSET; the plant is finalized."""
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", MultibodyPlant(0.0))
    (arm_a,) = Parser(plant).AddModels(str(models.baxter_urdf_path()))
    text = models.baxter_urdf_path().read_text()
    weld = '<child link="left_arm_mount"/>\n    <origin xyz="0 0 0" rpy="0 0 0"/>'
    assert text.count(weld) == 1
    text = text.replace(
        weld,
        f'<child link="left_arm_mount"/>\n    <origin xyz="{OFFSET}" rpy="0 0 0"/>',
    )
    parser = Parser(plant)
    parser.SetAutoRenaming(True)
    (arm_b,) = parser.AddModelsFromString(text, "urdf")
    plant.Finalize()
    return plant, builder, arm_a, arm_b


def test_the_two_arms_are_two_model_instances_welded_apart():
    plant, _, arm_a, arm_b = two_arm_plant()
    assert arm_a != arm_b
    assert plant.num_positions(arm_a) == plant.num_positions(arm_b) == 7
    assert plant.num_positions() == 14
    context = plant.CreateDefaultContext()
    mount_a = plant.GetBodyByName("left_arm_mount", arm_a)
    mount_b = plant.GetBodyByName("left_arm_mount", arm_b)
    p_a = plant.EvalBodyPoseInWorld(context, mount_a).translation()
    p_b = plant.EvalBodyPoseInWorld(context, mount_b).translation()
    np.testing.assert_allclose(p_b - p_a, [0.0, 0.8, 0.0], atol=1e-12)


def test_without_an_instance_a_two_arm_plant_is_refused():
    # The whole plant's state (14 + 14) is not an arm's: say which arm.
    plant, builder, _, _ = two_arm_plant()
    with pytest.raises(ValueError, match="pass model_instance"):
        add_sensors(builder, plant, NOISY, H)


def test_ideal_sensors_pass_the_arms_own_state_port():
    plant, builder, _, arm_b = two_arm_plant()
    dut = add_sensors(builder, plant, SensorsConfig(), H, model_instance=arm_b)
    assert dut.state is plant.get_state_output_port(arm_b)
    assert dut.position.size() == 7 and dut.velocity.size() == 7


def test_sizes_are_checked_against_the_measured_arm():
    plant, builder, _, arm_b = two_arm_plant()
    with pytest.raises(ValueError, match="7 entries"):
        add_sensors(
            builder,
            plant,
            SensorsConfig(encoder_resolution=[DELTA] * 14),
            H,
            model_instance=arm_b,
        )


def test_noisy_sensors_on_one_arm_track_that_arm_in_a_two_arm_simulation():
    plant, builder, arm_a, arm_b = two_arm_plant()
    torques = {}
    for name, arm, goal in (("a", arm_a, Q_A + 0.2), ("b", arm_b, Q_B - 0.2)):
        controller = builder.AddNamedSystem(
            f"controller_{name}",
            InverseDynamicsController(
                models.make_baxter_plant(),
                np.full(7, KP),
                np.zeros(7),
                np.full(7, KD),
                False,
            ),
        )
        desired = builder.AddNamedSystem(
            f"desired_{name}", ConstantVectorSource(np.concatenate([goal, np.zeros(7)]))
        )
        builder.Connect(
            plant.get_state_output_port(arm),
            controller.get_input_port_estimated_state(),
        )
        builder.Connect(
            desired.get_output_port(), controller.get_input_port_desired_state()
        )
        torques[name] = controller.get_output_port_control()
        builder.Connect(torques[name], plant.get_actuation_input_port(arm))
    dut = add_sensors(
        builder,
        plant,
        NOISY,
        H,
        torque_port=torques["b"],
        model_instance=arm_b,
    )
    assert dut.position.size() == 7 and dut.state.size() == 14
    logs = {
        "a": LogVectorOutput(plant.get_state_output_port(arm_a), builder, H),
        "b": LogVectorOutput(plant.get_state_output_port(arm_b), builder, H),
        "position": LogVectorOutput(dut.position, builder, H),
        "velocity": LogVectorOutput(dut.velocity, builder, H),
        "torque": LogVectorOutput(dut.torque, builder, H),
        "tau_b": LogVectorOutput(torques["b"], builder, H),
    }
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, arm_a, Q_A)
    plant.SetPositions(plant_context, arm_b, Q_B)
    simulator.Initialize()
    simulator.AdvanceTo(0.2)
    data = {k: log.FindLog(context).data() for k, log in logs.items()}
    q_a, q_b = data["a"][:7], data["b"][:7]
    q_m = data["position"]
    k = q_m.shape[1]
    assert k >= 190
    # Both arms moved (they fall under gravity and their torques), differently.
    assert np.ptp(q_b, axis=1).max() > 0.05 and np.ptp(q_a, axis=1).max() > 0.05
    # The measured position is arm B's, a few samples late, to the encoder's
    # resolution: within delta/2 of q_B at one fixed lag; nowhere near arm A.
    errors = {
        lag: np.abs(q_m[:, lag:] - q_b[:, : k - lag]).max() for lag in range(0, 4)
    }
    lag = min(errors, key=errors.get)
    assert 1 <= lag <= 3, errors
    assert errors[lag] <= DELTA / 2 + 1e-9, errors
    assert np.all(np.abs(q_m / DELTA - np.round(q_m / DELTA)) < 1e-6)  # counts
    assert np.abs(q_m[:, lag:] - q_a[:, : k - lag]).min(axis=1).max() > 0.1
    # The velocity estimate follows arm B's velocity: over the last 100
    # samples its mean is the mean of v_B (the difference of counts telescopes:
    # its error is at most 2 delta / (100 h)), not arm A's.
    v_b, v_a, v_m = data["b"][7:], data["a"][7:], data["velocity"]
    mean_m = v_m[:, k - 100 :].mean(axis=1)
    mean_b = v_b[:, k - 100 - lag : k - lag].mean(axis=1)
    mean_a = v_a[:, k - 100 - lag : k - lag].mean(axis=1)
    assert np.abs(mean_m - mean_b).max() < 2 * DELTA / (100 * H) + 0.02
    assert np.abs(mean_m - mean_a).max() > 0.2
    # The measured torque is arm B's torque (at the same lag) plus the bias and
    # the noise (sigma 0.05 N m).
    tau_b, tau_m = data["tau_b"], data["torque"]
    error = tau_m[:, 10 + lag :] - tau_b[:, 10 : k - lag]
    np.testing.assert_allclose(error.mean(axis=1), 0.5, atol=0.03)
    assert 0.03 < error.std(axis=1).min() and error.std(axis=1).max() < 0.07


def test_the_end_effector_sensor_measures_one_arm():
    plant, _, arm_a, arm_b = two_arm_plant()
    dut = EndEffectorPositionSensor(plant, "dh_frame_0", "left_hand", arm_b)
    assert dut.get_input_port_state().size() == 14
    # The oracle: the one-arm plant's sensor at arm B's positions.
    single = models.make_baxter_plant()
    oracle = EndEffectorPositionSensor(single, "dh_frame_0", "left_hand")
    for q in (Q_B, Q_A, np.zeros(7)):
        x = np.concatenate([q, np.zeros(7)])
        context, expected = dut.CreateDefaultContext(), oracle.CreateDefaultContext()
        dut.get_input_port_state().FixValue(context, x)
        oracle.get_input_port_state().FixValue(expected, x)
        np.testing.assert_allclose(
            dut.get_output_port_position().Eval(context),
            oracle.get_output_port_position().Eval(expected),
            atol=1e-12,
        )
    with pytest.raises(ValueError, match="no frame named 'nowhere'"):
        EndEffectorPositionSensor(plant, "dh_frame_0", "nowhere", arm_a)


def test_an_encoder_coarser_than_the_arms_joint_range_names_that_joint():
    plant, _, _, arm_b = two_arm_plant()
    dut = SensorsConfig(encoder_resolution=[0.0] * 6 + [10.0])
    with pytest.raises(ValueError, match=r"encoder_resolution\[6\].*'left_w2'"):
        dut.validate(plant, H, arm_b)
    SensorsConfig(encoder_resolution=[DELTA] * 7).validate(plant, H, arm_b)
