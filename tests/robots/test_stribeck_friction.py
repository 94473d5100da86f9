"""The identified robot carries the Stribeck term of ``drakeft identify``
(RobotConfig.stribeck, written into identified_robot.yaml), and ``drakeft
run`` on it puts the term in the plant (the CoulombFriction block), saying
that the estimator's joint-term model cannot carry it."""

import json

import numpy as np
import pytest

from drakeft.robots import RobotError, load_robot, robot_config

F_C = [0.3, 0.2, 0.1, 0.1, 0.05, 0.05, 0.02]
F_S = [0.15, 0.1, 0.05, 0.05, 0.02, 0.02, 0.01]
STRIBECK = (
    f"stribeck: {{excess_coulomb: {F_S}, velocity: 0.05, coulomb_velocity: 0.01}}"
)


def closed_form(v, fc, v_c_run, fs, v_s, v_c):
    """Coulomb plus Stribeck friction per joint (N m) at the velocities v."""
    v = np.asarray(v, dtype=float)
    coulomb = np.asarray(fc) * np.tanh(v / v_c_run)
    return coulomb + np.asarray(fs) * np.tanh(v / v_c) * np.exp(-((v / v_s) ** 2))


def test_stribeck_is_a_robot_config_field(tmp_path):
    path = tmp_path / "arm.yaml"
    path.write_text(f"name: panda\ncoulomb_friction: {F_C}\n{STRIBECK}\n")
    stribeck = load_robot(robot_config(path)).config.stribeck
    assert (stribeck.excess_coulomb, stribeck.velocity) == (F_S, 0.05)
    assert stribeck.coulomb_velocity == 0.01
    path.write_text(f"name: panda\ncoulomb_friction: {F_C}\n")  # the old layout
    assert robot_config(path).stribeck is None
    assert robot_config("panda").stribeck is None


def test_config_record_leaves_out_stribeck_unless_set():
    import dataclasses

    from drakeft.experiments.dynamic import DynamicExperimentConfig, config_record

    config = DynamicExperimentConfig()
    assert "stribeck" not in config_record(config)["robot"]
    term = robot_config(
        {
            "name": "panda",
            "stribeck": {
                "excess_coulomb": F_S,
                "velocity": 0.05,
                "coulomb_velocity": 0.01,
            },
        }
    ).stribeck
    config.robot = dataclasses.replace(config.robot, stribeck=term)
    assert config_record(config)["robot"]["stribeck"]["excess_coulomb"] == F_S


@pytest.mark.parametrize(
    "value, message",
    [
        ("{excess_coulomb: [0.1, 0.2], velocity: 0.05, coulomb_velocity: 0.01}",
         "stribeck.excess_coulomb has 2 values, the robot has 7"),
        ("{excess_coulomb: [-0.5, 0, 0, 0, 0, 0, 0], velocity: 0.05, "
         "coulomb_velocity: 0.01}", "excess_coulomb[0] must be finite and >= -"),
        (f"{{excess_coulomb: {F_S}, velocity: 0, coulomb_velocity: 0.01}}",
         "stribeck.velocity must be finite and > 0"),
        (f"{{excess_coulomb: {F_S}, velocty: 0.05}}", "unknown key 'velocty'"),
        ("0.5", "stribeck must be a mapping"),
    ],
)  # fmt: skip
def test_bad_stribeck_is_one_line(tmp_path, value, message):
    path = tmp_path / "arm.yaml"
    path.write_text(f"name: panda\ncoulomb_friction: {F_C}\nstribeck: {value}\n")
    with pytest.raises(RobotError) as err:
        load_robot(robot_config(path))
    assert message in str(err.value)
    assert len(str(err.value).splitlines()) == 1


def test_identify_writes_stribeck_and_run_puts_it_in_the_plant(tmp_path, capsys):
    from drakeft.cli import main
    from drakeft.configs import load_config
    from drakeft.experiments.dynamic import DynamicExperimentConfig, excitation_path
    from drakeft.experiments.dynamic.build import make_dynamic_diagram
    from drakeft.identification import IdentificationModel
    from drakeft.identification.synthetic import SyntheticConfig, simulate_log
    from drakeft.logs import write_npz

    model = IdentificationModel("baxter")
    truth = SyntheticConfig(duration=3.0, stick_slip=0.5)
    write_npz(simulate_log("baxter", truth, model=model).log, tmp_path / "log.npz")
    out = tmp_path / "ident"
    args = ["identify", tmp_path / "log.npz", "--robot", "baxter", "--out", out]
    assert main([str(a) for a in [*args, "--method", "physical"]]) == 0
    data = json.loads((out / "identification.json").read_text())
    entry = data["smoothing"]["stribeck"]
    v_s = entry["velocity_rad_s"]
    assert v_s is not None and 0.5 * 0.05 < v_s < 2.0 * 0.05, entry
    fc = np.maximum(data["methods"]["physical"]["friction"]["coulomb"], 0.0)
    fs = np.maximum(entry["excess_coulomb_nm"], -fc)
    # the oracle: the identified parameters, in the robot config
    stribeck = load_robot(out / "identified_robot.yaml").config.stribeck
    np.testing.assert_allclose(stribeck.excess_coulomb, fs, rtol=1e-12)
    assert stribeck.velocity == v_s
    assert stribeck.coulomb_velocity == model.coulomb_velocity

    # drakeft run on the identified robot: the plant's friction block
    run = tmp_path / "run.yaml"
    excitation = excitation_path(DynamicExperimentConfig())
    run.write_text(
        "robot: ident/identified_robot.yaml\nduration: 0.01\n"
        f"excitation_file: {excitation}\n"
    )
    _, config = load_config(run)
    diagram, parts = make_dynamic_diagram(config)
    block = diagram.GetSubsystemByName("coulomb_friction")
    assert parts.joint_terms.stribeck == stribeck
    v_c_run = config.friction.coulomb_velocity
    n = fc.size
    tau_in = np.linspace(-1.0, 1.0, n)
    for speed in (-0.2, -0.03, 0.01, 0.05, 0.12):
        v = speed * np.linspace(0.5, 1.5, n)
        context = block.CreateDefaultContext()
        block.get_input_port_actuation().FixValue(context, tau_in)
        block.get_input_port_estimated_state().FixValue(
            context, np.concatenate([np.zeros(n), v])
        )
        got = block.get_output_port_actuation().Eval(context)
        want = tau_in - closed_form(v, fc, v_c_run, fs, v_s, model.coulomb_velocity)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-14)
    # the Stribeck part is not negligible at these speeds (the test can fail)
    v = np.full(n, 0.01)
    part = closed_form(v, 0 * fc, 1.0, fs, v_s, model.coulomb_velocity)
    assert np.max(np.abs(part)) > 0.02, part

    # the run's printout says the estimator cannot model it
    assert main(["run", str(run), "--out", str(tmp_path / "run")]) == 0
    err = capsys.readouterr().err
    assert "robot.stribeck: the plant has the stick-slip friction" in err
    assert "no Stribeck column" in err

    # an experiment's friction.coulomb replaces the robot's friction, Stribeck too
    run.write_text(run.read_text() + "friction: {coulomb: [1, 1, 1, 1, 1, 1, 1]}\n")
    _, config = load_config(run)
    diagram, parts = make_dynamic_diagram(config)
    assert parts.joint_terms.stribeck is None
    assert diagram.GetSubsystemByName("coulomb_friction").stribeck is None

    # an identified_robot.yaml written before the field: loads, no term
    text = (out / "identified_robot.yaml").read_text()
    old = out / "old_robot.yaml"
    old.write_text(text.split("# stribeck:")[0])
    assert robot_config(old).stribeck is None
    assert robot_config(old).coulomb_friction == list(fc)

    # drakeft validate on the identified robot adds the term to its prediction,
    # as on identification.json; without it (the old file) the fit is worse
    rmse = {}
    for name, model_file in (("yaml", "identified_robot.yaml"),
                             ("old", "old_robot.yaml"),
                             ("json", "identification.json")):  # fmt: skip
        args = ["validate", out / model_file, tmp_path / "log.npz", "--robot",
                "baxter", "--out", tmp_path / f"val-{name}"]  # fmt: skip
        assert main([str(a) for a in args]) == 0
        data = json.loads((tmp_path / f"val-{name}" / "validation.json").read_text())
        rmse[name] = data["methods"]["physical" if name == "json" else "model"]
        rmse[name] = rmse[name]["torque_rmse_overall"]
    assert data["smoothing"]["stribeck"]["velocity_rad_s"] == v_s
    assert rmse["yaml"] < 0.8 * rmse["old"], rmse
    assert abs(rmse["yaml"] - rmse["json"]) < 0.1 * rmse["json"], rmse
