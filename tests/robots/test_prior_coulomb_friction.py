"""Issue 21, item 4: Coulomb friction is a field of the robot config
(RobotConfig.coulomb_friction), written by ``drakeft identify`` into
identified_robot.yaml and read back by ``drakeft run``."""

import json

import numpy as np
import pytest

from drakeft.robots import RobotError, load_robot, robot_config

F_C = [0.3, 0.2, 0.1, 0.1, 0.05, 0.05, 0.02]


def test_coulomb_friction_is_a_robot_config_field(tmp_path):
    path = tmp_path / "arm.yaml"
    path.write_text(f"name: panda\ncoulomb_friction: {F_C}\n")
    config = robot_config(path)
    assert config.coulomb_friction == F_C
    assert load_robot(config).config.coulomb_friction == F_C
    assert robot_config("panda").coulomb_friction == []  # default: none


@pytest.mark.parametrize(
    "value, message",
    [
        ("[-0.1, 0, 0, 0, 0, 0, 0]", "coulomb_friction[0] must be finite and >= 0"),
        ("[0.1, 0.2]", "coulomb_friction has 2 values, the robot has 7"),
        ("[0.1, .nan, 0, 0, 0, 0, 0]", "coulomb_friction[1] must be finite"),
        ("[a, b]", "coulomb_friction[0] must be a number"),
        ("0.5", "coulomb_friction must be a list of numbers"),
    ],
)
def test_bad_coulomb_friction_is_one_line(tmp_path, value, message):
    path = tmp_path / "arm.yaml"
    path.write_text(f"name: panda\ncoulomb_friction: {value}\n")
    with pytest.raises(RobotError) as err:
        load_robot(robot_config(path))
    assert message in str(err.value)
    assert len(str(err.value).splitlines()) == 1


def test_identify_writes_coulomb_friction_and_run_reads_it(tmp_path):
    from drakeft.cli import main
    from drakeft.configs import load_config
    from drakeft.experiments.dynamic import excitation_path
    from drakeft.experiments.dynamic.build import make_dynamic_diagram
    from drakeft.identification import IdentificationModel
    from drakeft.identification.synthetic import SyntheticConfig, simulate_log
    from drakeft.logs import write_npz

    model = IdentificationModel("baxter")
    write_npz(
        simulate_log("baxter", SyntheticConfig(duration=3.0), model=model).log,
        tmp_path / "log.npz",
    )
    out = tmp_path / "ident"
    args = ["identify", tmp_path / "log.npz", "--robot", "baxter", "--out", out]
    assert main([str(a) for a in [*args, "--method", "physical"]]) == 0
    text = (out / "identified_robot.yaml").read_text()
    assert "\ncoulomb_friction: [" in text
    data = json.loads((out / "identification.json").read_text())
    fc = np.maximum(data["methods"]["physical"]["friction"]["coulomb"], 0.0)
    robot = load_robot(out / "identified_robot.yaml")
    np.testing.assert_allclose(robot.config.coulomb_friction, fc, rtol=1e-12)
    # drakeft run: the plant gets the robot's Coulomb friction.
    run = tmp_path / "run.yaml"
    excitation = excitation_path(load_config_default())
    run.write_text(
        "robot: ident/identified_robot.yaml\nduration: 0.1\n"
        f"excitation_file: {excitation}\n"
    )
    _, config = load_config(run)
    assert config.robot.coulomb_friction == list(fc)
    diagram, parts = make_dynamic_diagram(config)
    names = [s.get_name() for s in diagram.GetSystems()]
    assert "coulomb_friction" in names
    np.testing.assert_allclose(parts.joint_terms.coulomb, fc, rtol=1e-12)
    # An experiment's own friction.coulomb replaces the robot's.
    run.write_text(run.read_text() + "friction: {coulomb: [1, 1, 1, 1, 1, 1, 1]}\n")
    _, config = load_config(run)
    _, parts = make_dynamic_diagram(config)
    np.testing.assert_allclose(parts.joint_terms.coulomb, np.ones(7))


def load_config_default():
    from drakeft.experiments.dynamic import DynamicExperimentConfig

    return DynamicExperimentConfig()


def test_config_record_leaves_out_the_new_fields_at_their_defaults():
    from drakeft.experiments.dynamic import DynamicExperimentConfig, config_record

    record = config_record(DynamicExperimentConfig())
    assert "prior" not in record
    assert "coulomb_friction" not in record["robot"]
    config = DynamicExperimentConfig(prior="baxter")
    config.robot.coulomb_friction = list(F_C)
    record = config_record(config)
    assert record["prior"] == "baxter"
    assert record["robot"]["coulomb_friction"] == F_C
