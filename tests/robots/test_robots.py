"""drakeft.robots: every registered arm against Drake and Pinocchio, and bad input."""

import importlib.metadata
import logging
import textwrap

import numpy as np
import pytest
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import MultibodyForces
from pydrake.systems.framework import DiagramBuilder

from drakeft import robots
from drakeft.models import make_baxter_plant
from drakeft.robots import ROBOTS, RobotConfig, RobotError, load_robot

#: Base-parameter counts measured with Pinocchio's regressor rank (issue 10).
BASE_COUNTS = dict(baxter=43, panda=43, ur3=36, ur5=36, ur10=36, kinova=36, xarm7=43)
NUM_JOINTS = dict(baxter=7, panda=7, ur3=6, ur5=6, ur10=6, kinova=6, xarm7=7)

needs_erd = pytest.mark.skipif(
    not any(
        d.metadata["Name"] == "example-robot-data"
        for d in importlib.metadata.distributions()
    ),
    reason='needs example-robot-data: pip install -e ".[robots]"',
)


def _params(name):
    marks = [] if name == "baxter" else [needs_erd]
    return pytest.param(name, marks=marks)


ALL = [_params(n) for n in ROBOTS]


def test_registry_is_what_the_tests_cover():
    assert set(ROBOTS) == set(BASE_COUNTS)


def inverse_dynamics_with_gravity(plant, context, q, v, vdot):
    """M vdot + C v + g(q) from MultibodyPlant (tau_g = -g has the opposite sign)."""
    plant.SetPositions(context, q)
    plant.SetVelocities(context, v)
    return plant.CalcInverseDynamics(
        context, vdot, MultibodyForces(plant)
    ) - plant.CalcGravityGeneralizedForces(context)


@pytest.mark.parametrize("name", ALL)
def test_regressor_matches_inverse_dynamics(name):
    dut = load_robot(name)
    plant = dut.plant
    context = plant.CreateDefaultContext()
    Q, V, A = dut.regressor.sample_states(40, seed=3)
    worst = 0.0
    for q, v, a in zip(Q, V, A, strict=True):
        tau = inverse_dynamics_with_gravity(plant, context, q, v, a)
        err = np.abs(dut.regressor.regressor(q, v, a) @ dut.phi - tau).max()
        worst = max(worst, err / np.abs(tau).max())
    assert worst < 1e-12
    # Remark 4 on the base parameters.
    S = dut.regressor.regressor_batch(Q, V, A)
    np.testing.assert_allclose(
        dut.base.reduce(S) @ dut.phi_r, S @ dut.phi, rtol=0, atol=1e-10
    )


@pytest.mark.parametrize("name", ALL)
def test_the_plant_is_what_the_regressor_models(name):
    """No damping, rotor inertia or extra force element: the plant's own forward
    dynamics is M^-1 (tau - C v - g) with the regressor's M, C, g."""
    dut = load_robot(name)
    plant = dut.plant
    context = plant.CreateDefaultContext()
    Q, V, A = dut.regressor.sample_states(5, seed=4)
    # within the effort limits (MultibodyPlant clips the actuation at them)
    T = 0.5 * dut.effort_limit * np.tanh(A)
    for q, v, tau_cmd in zip(Q, V, T, strict=True):
        plant.SetPositions(context, q)
        plant.SetVelocities(context, v)
        plant.get_actuation_input_port().FixValue(context, tau_cmd)
        vdot = plant.EvalTimeDerivatives(context).CopyToVector()[dut.num_joints :]
        tau = dut.regressor.regressor(q, v, vdot) @ dut.phi
        np.testing.assert_allclose(tau, tau_cmd, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("name", ALL)
def test_base_counts_and_shape(name):
    dut = load_robot(name)
    assert dut.num_joints == NUM_JOINTS[name]
    assert dut.base.num_base == BASE_COUNTS[name]
    assert dut.plant.num_actuators() == dut.num_joints
    acts = [
        dut.plant.get_joint_actuator(i) for i in dut.plant.GetJointActuatorIndices()
    ]
    assert tuple(a.joint().name() for a in acts) == dut.joint_names
    for x in (dut.position_lower, dut.velocity_limit, dut.effort_limit, dut.q_ready):
        assert x.shape == (dut.num_joints,)
    assert np.all(dut.effort_limit > 0) and np.all(np.isfinite(dut.effort_limit))
    assert dut.plant.HasFrameNamed(dut.end_effector)


@pytest.mark.parametrize("name", [p for p in ALL if p.values[0] != "baxter"])
def test_base_count_equals_pinocchio_rank(name):
    """Independent oracle: rank of Pinocchio's joint-torque regressor stacked over
    random states, on Pinocchio's own parse of the same URDF and locks."""
    pin = pytest.importorskip("pinocchio")
    dut = load_robot(name)
    model = pin.buildModelFromUrdf(dut.config.urdf)
    if dut.config.lock:
        q0 = pin.neutral(model)
        for joint, value in dut.config.lock.items():
            q0[model.joints[model.getJointId(joint)].idx_q] = value
        ids = [model.getJointId(j) for j in dut.config.lock]
        model = pin.buildReducedModel(model, ids, q0)
    assert model.nv == dut.num_joints
    data = model.createData()
    rng = np.random.default_rng(0)
    rows = []
    for _ in range(60):
        q = np.zeros(model.nq)
        for jm in model.joints[1:]:
            th = rng.uniform(-np.pi, np.pi)
            if jm.nq == 2:  # continuous joint: (cos, sin)
                q[jm.idx_q : jm.idx_q + 2] = np.cos(th), np.sin(th)
            else:
                q[jm.idx_q] = th
        v, a = rng.standard_normal(model.nv), rng.standard_normal(model.nv)
        rows.append(pin.computeJointTorqueRegressor(model, data, q, v, a))
    W = np.vstack(rows)
    norms = np.linalg.norm(W, axis=0)
    W = W[:, norms > 1e-10 * norms.max()]
    sv = np.linalg.svd(W / np.linalg.norm(W, axis=0), compute_uv=False)
    assert int(np.sum(sv > 1e-8 * sv[0])) == dut.base.num_base == BASE_COUNTS[name]


@pytest.mark.parametrize("name", ALL)
def test_add_to_a_plant_with_scene_graph_twice(name):
    """Geometry is registered (visual meshes kept, unusable collision meshes
    dropped), and the same arm goes in twice under prefixes."""
    dut = load_robot(name)
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 1e-3)
    a = dut.add_to(plant, "a")
    b = dut.add_to(plant, "b")
    plant.Finalize()
    builder.Build()
    assert plant.num_actuators() == 2 * dut.num_joints
    assert plant.num_positions(a) == plant.num_positions(b) == dut.num_joints
    assert scene_graph.model_inspector().num_geometries() > 0


def test_baxter_is_the_paper_plant():
    dut = load_robot("baxter")
    plant = make_baxter_plant()
    c1, c2 = plant.CreateDefaultContext(), dut.plant.CreateDefaultContext()
    q = np.linspace(-0.4, 0.5, 7)
    plant.SetPositions(c1, q)
    dut.plant.SetPositions(c2, q)
    np.testing.assert_array_equal(
        plant.CalcMassMatrix(c1), dut.plant.CalcMassMatrix(c2)
    )
    assert dut.end_effector == "left_hand"
    assert dut.base_frame == "left_arm_mount"
    np.testing.assert_array_equal(dut.q_ready, np.zeros(7))
    assert dut.notes == ()


@pytest.mark.parametrize("name", ALL)
def test_ready_pose_inside_ranges_and_not_aligned(name):
    dut = load_robot(name)
    assert np.all(dut.q_ready > dut.position_lower)
    assert np.all(dut.q_ready < dut.position_upper)
    if name == "baxter":
        # The paper's q(0) = 0 puts e0, w0 and w2 in line (kept for the paper).
        aligned = {(a, b) for a, b, _ in dut.axis_alignments(dut.q_ready)}
        assert aligned == {
            ("left_e0", "left_w0"), ("left_e0", "left_w2"), ("left_w0", "left_w2")
        }  # fmt: skip
    else:
        assert dut.axis_alignments(dut.q_ready) == []
    assert 1.0 <= dut.coupling(dut.q_ready) < 12.0


@needs_erd
def test_panda_locks_fingers_and_reports_damping():
    dut = load_robot("panda")
    assert "panda_finger_joint1" not in dut.joint_names
    assert dut.q_ready[3] < -0.0698  # q = 0 is outside joint 4's range
    np.testing.assert_array_equal(dut.joint_damping, np.full(7, 0.003))
    assert not dut.damping_in_plant
    assert any("damping" in note and "removed" in note for note in dut.notes)
    assert all(j.default_damping() == 0 for j in dut.regressor.joints)
    # Panda at q2 = 0 lines up joints 1 and 3.
    q = dut.q_ready.copy()
    q[1] = 0.0
    aligned = dut.axis_alignments(q)
    assert [(a, b) for a, b, _ in aligned] == [("panda_joint1", "panda_joint3")]
    assert aligned[0][2] < 1e-12
    # ... and they stay "aligned" (within the tolerance, 0.2) up to |q2| ~ 0.19
    q[1] = -0.15
    assert dut.axis_alignments(q)[0][:2] == ("panda_joint1", "panda_joint3")
    q[1] = -0.25
    assert dut.axis_alignments(q) == []


@needs_erd
def test_keeping_damping_is_reported_and_applied():
    dut = load_robot({"name": "xarm7", "joint_damping": "keep"})
    assert dut is not load_robot("xarm7")
    assert dut.damping_in_plant
    assert any("kept in" in note for note in dut.notes)
    joint = dut.plant.GetJointByName("joint1")
    assert joint.default_damping() == 10.0
    # The damping is a force element: inverse dynamics with the plant's force
    # elements needs D v more than the regressor's M vdot + C v + g.
    context = dut.plant.CreateDefaultContext()
    dut.plant.SetPositions(context, dut.q_ready)
    v, vdot = np.linspace(-1, 1, 7), np.zeros(7)
    dut.plant.SetVelocities(context, v)
    forces = MultibodyForces(dut.plant)
    dut.plant.CalcForceElementsContribution(context, forces)
    tau_fe = dut.plant.CalcInverseDynamics(context, vdot, forces)
    tau = dut.regressor.regressor(dut.q_ready, v, vdot) @ dut.phi
    np.testing.assert_allclose(
        tau_fe - tau, np.array([10, 10, 5, 5, 5, 2, 2.0]) * v, rtol=0, atol=1e-9
    )


def test_cache_per_config():
    assert load_robot("baxter") is load_robot({"name": "baxter"})
    assert load_robot("baxter") is load_robot(RobotConfig(name="baxter"))
    other = load_robot({"name": "baxter", "ready": {"left_e1": 0.5}})
    assert other is not load_robot("baxter")
    assert other.q_ready[3] == 0.5


# ------------------------------------------------------------------------------
# A user's URDF
# ------------------------------------------------------------------------------

LINK = """
  <link name="{name}">
    <inertial>
      <origin xyz="{com}" rpy="0 0 0"/>
      <mass value="{mass}"/>
      <inertia ixx="0.02" ixy="0.001" ixz="0" iyy="0.03" iyz="0.002" izz="0.02"/>
    </inertial>
    {geometry}
  </link>"""
JOINT = """
  <joint name="{name}" type="{type}">
    <parent link="{parent}"/>
    <child link="{child}"/>
    <origin xyz="{xyz}" rpy="{rpy}"/>
    <axis xyz="{axis}"/>
    <limit lower="-2" upper="2.5" effort="{effort}" velocity="3"/>
    <dynamics damping="{damping}"/>
  </joint>"""


def _mesh(kind, filename):
    return f"<{kind}><geometry><mesh filename='{filename}'/></geometry></{kind}>"


def write_arm(folder, meshes=("", "", ""), branch=False):
    """A 3-joint arm without transmissions, with the given mesh per link."""
    links = [
        LINK.format(name="base", com="0 0 0.05", mass=2.0, geometry=""),
    ]
    joints = []
    parent = "base"
    axes = ("0 0 1", "0 1 0", "1 0 0")
    for i in range(3):
        links.append(
            LINK.format(
                name=f"link{i + 1}",
                com=f"0.01 0.02 {0.1 + 0.05 * i}",
                mass=1.5 - 0.3 * i,
                geometry=_mesh("visual", meshes[i]) if meshes[i] else "",
            )
        )
        joints.append(
            JOINT.format(
                name=f"j{i + 1}",
                type="revolute",
                parent=parent,
                child=f"link{i + 1}",
                xyz=f"0 0.01 {0.3 - 0.05 * i}",
                rpy="0.1 0 0.2",
                axis=axes[i],
                effort=40 - 10 * i,
                damping=0.5,
            )
        )
        parent = f"link{i + 1}"
    if branch:
        links.append(LINK.format(name="extra", com="0 0 0", mass=0.1, geometry=""))
        joints.append(
            JOINT.format(
                name="j_extra",
                type="prismatic",
                parent="link2",
                child="extra",
                xyz="0 0 0.1",
                rpy="0 0 0",
                axis="1 0 0",
                effort=5,
                damping=0,
            )
        )
    text = '<?xml version="1.0"?>\n<robot name="my_arm">' + "".join(links + joints)
    path = folder / "urdf" / "my_arm.urdf"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text + "\n</robot>\n")
    return path


def test_user_urdf_with_missing_meshes_loads_with_one_warning(tmp_path, caplog):
    # my_pkg sits beside the URDF's folder and holds one of the three meshes.
    pkg = tmp_path / "my_pkg"
    (pkg / "meshes").mkdir(parents=True)
    (pkg / "meshes" / "link1.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    path = write_arm(
        pkg,
        meshes=(
            "package://my_pkg/meshes/link1.obj",
            "package://ros_pkg_not_installed/meshes/link2.stl",
            "meshes/missing.dae",
        ),
    )
    with caplog.at_level(logging.WARNING):
        dut = load_robot({"urdf": str(path)})
    lines = [r for r in caplog.records if r.levelno >= logging.WARNING]
    assert len(lines) == 1
    assert "dropped 2 mesh" in lines[0].getMessage()
    assert "\n" not in lines[0].getMessage()
    assert dut.dropped_meshes == (
        "package://ros_pkg_not_installed/meshes/link2.stl",
        "meshes/missing.dae",
    )
    assert dut.name == "my_arm" and dut.num_joints == 3
    assert dut.base.num_base > 0
    # The resolved mesh stays (the rewritten URDF points at the file).
    assert (pkg / "meshes" / "link1.obj").as_uri() in dut._prepared.xml
    # A second plant from the cached model does not warn again; with a
    # SceneGraph, the found mesh is registered.
    caplog.clear()
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    with caplog.at_level(logging.WARNING):
        dut.add_to(plant)
    plant.Finalize()
    assert not caplog.records
    assert scene_graph.model_inspector().num_geometries() == 1


def test_user_urdf_without_transmissions_gets_actuators(tmp_path):
    path = write_arm(tmp_path)
    dut = load_robot(str(path))
    assert dut.plant.num_actuators() == 3
    np.testing.assert_array_equal(dut.effort_limit, [40.0, 30.0, 20.0])
    assert any("actuators added" in note for note in dut.notes)
    # damping removed by default, and said so
    np.testing.assert_array_equal(dut.joint_damping, [0.5, 0.5, 0.5])
    assert any("damping" in note for note in dut.notes)
    assert dut.base_frame == "base" and dut.end_effector == "link3"
    # q_ready by the default rule: no better coupling than mid-range's (0.25)
    # among its candidates, inside the middle 80 % of [-2, 2.5]
    np.testing.assert_array_equal(dut.q_ready, dut.default_ready_pose())
    assert np.all(np.abs(dut.q_ready - 0.25) <= 0.4 * 4.5 + 1e-12)
    assert dut.coupling(dut.q_ready) <= dut.coupling(np.full(3, 0.25))
    # regressor against Drake on the user's arm
    context = dut.plant.CreateDefaultContext()
    Q, V, A = dut.regressor.sample_states(20, seed=5)
    for q, v, a in zip(Q, V, A, strict=True):
        tau = inverse_dynamics_with_gravity(dut.plant, context, q, v, a)
        np.testing.assert_allclose(
            dut.regressor.regressor(q, v, a) @ dut.phi, tau, rtol=1e-12, atol=1e-12
        )


def test_rotor_inertia_is_removed_or_kept_and_reported(tmp_path):
    """Reflected inertia (drake:rotor_inertia * drake:gear_ratio^2) adds to M's
    diagonal in the plant; removed, the plant's M is the regressor's."""
    from drakeft.stability import mass_matrices

    path = write_arm(tmp_path)
    text = (
        path.read_text()
        .replace(
            "</robot>",
            "".join(
                f"""<transmission name="t{i}">
              <type>transmission_interface/SimpleTransmission</type>
              <joint name="j{i}"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
              <actuator name="a{i}">
                <drake:rotor_inertia value="{1e-4 * i}"/>
                <drake:gear_ratio value="{50 * i}"/>
              </actuator>
            </transmission>"""  # noqa: E501
                for i in (1, 2, 3)
            )
            + "</robot>",
        )
        .replace('<robot name="my_arm">', '<robot name="my_arm" xmlns:drake="drake">')
    )
    path.write_text(text)
    reflected = np.array([1e-4 * i * (50 * i) ** 2 for i in (1, 2, 3)])
    q = np.array([0.3, -0.4, 1.1])
    for mode in ("remove", "keep"):
        dut = load_robot({"urdf": str(path), "rotor_inertia": mode})
        np.testing.assert_allclose(dut.reflected_inertia, reflected, rtol=1e-12)
        assert dut.rotor_inertia_in_plant == (mode == "keep")
        word = "kept in" if mode == "keep" else "removed from"
        assert any("rotor inertia" in n and word in n for n in dut.notes)
        M_regressor = mass_matrices(dut.regressor, dut.phi, q)[0]
        expected = M_regressor + (np.diag(reflected) if mode == "keep" else 0)
        np.testing.assert_allclose(dut.mass_matrix(q), expected, rtol=1e-12)


def test_yaml_config_relative_urdf_and_ready_mapping(tmp_path):
    write_arm(tmp_path)
    config = tmp_path / "arm.yaml"
    config.write_text(
        textwrap.dedent(
            """\
            urdf: urdf/my_arm.urdf
            end_effector: link2
            lock: {j3: 0.3}
            ready: {j2: -0.5}
            """
        )
    )
    dut = load_robot(str(config))
    assert dut.joint_names == ("j1", "j2")
    assert dut.end_effector == "link2"
    np.testing.assert_allclose(dut.q_ready, [dut.default_ready_pose()[0], -0.5])
    assert dut.config.urdf == str((tmp_path / "urdf" / "my_arm.urdf").resolve())


def test_lock_welds_at_the_value(tmp_path):
    """Locking j3 at 0.3 gives the same dynamics as the full arm with q3 = 0.3,
    v3 = vdot3 = 0 (on joints 1-2)."""
    path = write_arm(tmp_path)
    full = load_robot(str(path))
    dut = load_robot({"urdf": str(path), "lock": {"j3": 0.3}})
    q, v, a = np.array([0.4, -0.7]), np.array([0.3, -1.1]), np.array([2.0, 0.5])
    tau_full = (
        full.regressor.regressor(np.r_[q, 0.3], np.r_[v, 0.0], np.r_[a, 0.0]) @ full.phi
    )
    tau = dut.regressor.regressor(q, v, a) @ dut.phi
    np.testing.assert_allclose(tau, tau_full[:2], rtol=1e-12, atol=1e-12)


# ------------------------------------------------------------------------------
# Bad input
# ------------------------------------------------------------------------------


def test_unknown_name_lists_the_known_ones():
    with pytest.raises(RobotError, match="unknown robot 'pand'; known robots: baxter"):
        load_robot("pand")


def test_missing_example_robot_data_says_how_to_install(monkeypatch):
    def missing(name):
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(importlib.metadata, "distribution", missing)
    with pytest.raises(RobotError, match=r'pip install -e "\.\[robots\]"'):
        load_robot("ur5")


def test_non_serial_chain_names_the_joints(tmp_path):
    path = write_arm(tmp_path, branch=True)
    with pytest.raises(
        RobotError, match="link 'link2' carries two moving joints .*'j3', 'j_extra'"
    ):
        load_robot(str(path))
    # locking the branch makes it serial
    assert load_robot({"urdf": str(path), "lock": {"j_extra": 0.0}}).num_joints == 3


@needs_erd
def test_panda_without_locks_names_the_finger_joints():
    urdf = robots.robot_config("panda").urdf
    with pytest.raises(RobotError, match="panda_finger_joint1.*panda_finger_joint2"):
        load_robot(urdf)


@needs_erd
@pytest.mark.parametrize(
    "spec, message",
    [
        ({"name": "panda", "ready": [0.0] * 7}, "ready: panda_joint4 = 0 is outside"),
        ({"name": "panda", "ready": [0.0] * 6}, "ready must have 7 values"),
        ({"name": "panda", "ready": {"nope": 1.0}}, "ready: no moving joint 'nope'"),
        ({"name": "panda", "lock": {"nope": 0.0}}, "lock: the URDF panda.urdf has no"),
        ({"name": "panda", "lock": {"panda_finger_joint1": 0.5}}, "outside its range"),
        ({"name": "panda", "base": "panda_link3"}, "is not the URDF's root link"),
        ({"name": "panda", "end_effector": "tool"}, "no frame 'tool'"),
        ({"name": "panda", "joint_damping": "model"}, "joint_damping must be one of"),
        ({"name": "panda", "colour": "red"}, "unknown key 'colour'"),
        ({"urdf": "/nonexistent/arm.urdf"}, "does not exist"),
    ],
)
def test_bad_configs(spec, message):
    with pytest.raises(RobotError, match=message):
        load_robot(spec)
