"""Issue 21: identification from real logs (logs as they come, smoothing chosen
from the data, validation on other logs, the identified model as a robot).

The CLI is driven in-process (drakeft.cli.main) on short synthetic logs
(drakeft.identification.synthetic), so that the same file runs against older
commits: on those, the new flags and outputs are missing and the tests fail.
"""

import dataclasses
import json
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest

import drakeft
from drakeft.cli import main
from drakeft.identification import IdentificationModel
from drakeft.identification.synthetic import SyntheticConfig, simulate_log

ROBOT = "baxter"
NAMES = ("left_s0", "left_s1", "left_e0", "left_e1", "left_w0", "left_w1", "left_w2")
#: Held-out RMSE bound of a clean 3-s Baxter log (the fit gives ~0.07 N m).
GOOD_RMSE = 0.2


@pytest.fixture(scope="module")
def model():
    return IdentificationModel(ROBOT)


@pytest.fixture(scope="module")
def log(model):
    return simulate_log(ROBOT, SyntheticConfig(duration=3.0), model=model).log


def _npz(tmp_path, log, name="log.npz", names=None, **change):
    """``log`` as an NPZ; ``names`` None: the log's; () : no joint_names key."""
    data = dict(t=log.t, q=log.q, v=log.v, tau=log.tau)
    names = log.joint_names if names is None else names
    if names:
        data["joint_names"] = np.array(names)
    data.update(change)
    path = tmp_path / name
    np.savez(path, **data)
    return path


def _run(capsys, tmp_path, args, out="out"):
    """(exit code, stderr, identification.json or None) of ``drakeft ARGS``."""
    out = tmp_path / out
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        code = main([*map(str, args), "--out", str(out)])
    err = capsys.readouterr().err
    runtime = [w for w in caught if issubclass(w.category, RuntimeWarning)]
    assert not runtime, [str(w.message) for w in runtime]
    assert "Traceback" not in err
    data = None
    if code == 0:
        files = list(out.glob("*.json"))
        name = "identification.json" if args[0] == "identify" else "validation.json"
        assert out / name in files, files
        data = json.loads((out / name).read_text())
    else:
        assert not out.exists()
    return code, err, data


def _identify(capsys, tmp_path, path, *extra, robot=ROBOT, method="batch", out="out"):
    args = ["identify", path, "--robot", robot, "--method", method, *extra]
    return _run(capsys, tmp_path, args, out)


def _error(capsys, tmp_path, args) -> str:
    """The one stderr line of a refused command (exit 2)."""
    code, err, _ = _run(capsys, tmp_path, args)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


def _rmse(data, method="batch", key="validation") -> float:
    return data["methods"][method][key]["torque_rmse_overall"]


# ---- 1. logs as they come: joint names ------------------------------------------


def test_log_without_joint_names_is_read_in_the_robot_order(capsys, tmp_path, log):
    path = _npz(tmp_path, log, names=())
    code, err, data = _identify(capsys, tmp_path, path)
    assert code == 0, err
    (warning,) = [s for s in err.splitlines() if "names no joints" in s]
    assert str(path) in warning and "warning" in warning
    assert ", ".join(NAMES) in warning
    assert data["joint_names"] == list(NAMES)
    assert _rmse(data) < GOOD_RMSE


def test_names_with_a_common_prefix_map_as_a_table(capsys, tmp_path, log):
    # the log drops the robot's prefix "left_", like joint1 vs panda_joint1
    order = [3, 0, 6, 1, 5, 2, 4]
    short = [NAMES[i].removeprefix("left_") for i in order]
    path = _npz(
        tmp_path, log, names=short, q=log.q[:, order], v=log.v[:, order],
        tau=log.tau[:, order],
    )  # fmt: skip
    code, err, data = _identify(capsys, tmp_path, path)
    assert code == 0, err
    lines = err.splitlines()
    title = next(i for i, s in enumerate(lines) if "joint names mapped" in s)
    assert "drops prefix 'left_'" in lines[title]
    rows = [s.split() for s in lines[title + 2 : title + 9]]
    assert rows == [[s, f"left_{s}"] for s in short]
    assert _rmse(data) < GOOD_RMSE


def test_names_with_a_common_suffix_map(capsys, tmp_path, log):
    path = _npz(tmp_path, log, names=[f"{s}_joint" for s in NAMES])
    code, err, data = _identify(capsys, tmp_path, path)
    assert code == 0, err
    assert "adds suffix '_joint'" in err
    assert _rmse(data) < GOOD_RMSE


def test_joint_names_flag_names_any_columns(capsys, tmp_path, log):
    order = [6, 5, 4, 3, 2, 1, 0]
    path = _npz(
        tmp_path, log, names=[f"m{i}" for i in range(7)], q=log.q[:, order],
        v=log.v[:, order], tau=log.tau[:, order],
    )  # fmt: skip
    given = ",".join(NAMES[i] for i in order)
    code, err, data = _identify(capsys, tmp_path, path, "--joint-names", given)
    assert code == 0, err
    assert _rmse(data) < GOOD_RMSE
    # a YAML mapping (log name: robot name) gives the same fit
    yaml = tmp_path / "map.yaml"
    yaml.write_text("".join(f"m{k}: {NAMES[i]}\n" for k, i in enumerate(order)))
    code, err, again = _identify(
        capsys, tmp_path, path, "--joint-names", yaml, out="out2"
    )
    assert code == 0, err
    assert _rmse(again) == pytest.approx(_rmse(data), rel=1e-12)


def test_unmappable_joint_names_are_one_line(capsys, tmp_path, log):
    path = _npz(tmp_path, log, names=[f"axis_{i}" for i in range(7)])
    line = _error(capsys, tmp_path, ["identify", path, "--robot", ROBOT])
    assert str(path) in line and "axis_0" in line and "left_w2" in line
    assert "--joint-names" in line


def test_ambiguous_joint_names_are_one_line(capsys, tmp_path, log):
    # commanded and measured columns of every joint: two suffixes both map
    names = [f"{s}_cmd" for s in NAMES] + [f"{s}_meas" for s in NAMES]
    path = _npz(
        tmp_path, log, names=names, q=np.hstack([log.q, log.q]),
        v=np.hstack([log.v, log.v]), tau=np.hstack([log.tau, log.tau]),
    )  # fmt: skip
    line = _error(capsys, tmp_path, ["identify", path, "--robot", ROBOT])
    assert str(path) in line and "2 ways" in line
    assert "left_s0_cmd" in line and "'left_s0'" in line


def test_unnamed_log_with_another_joint_count_is_one_line(capsys, tmp_path, log):
    path = _npz(
        tmp_path, log, names=(), q=log.q[:, :6], v=log.v[:, :6], tau=log.tau[:, :6]
    )
    line = _error(capsys, tmp_path, ["identify", path, "--robot", ROBOT])
    assert str(path) in line and "6 joint columns" in line and "7 joints" in line


@pytest.mark.parametrize(
    "value, words",
    [
        ("left_s0,left_s1", ["2 names", "7 joint columns"]),
        (",".join(["left_s0"] * 7), ["more than once"]),
        (",".join([*NAMES[:6], "elbow"]), ["'elbow'", "not joints of"]),
    ],
)
def test_bad_joint_names_flag_is_one_line(capsys, tmp_path, log, value, words):
    path = _npz(tmp_path, log)
    args = ["identify", path, "--robot", ROBOT, "--joint-names", value]
    line = _error(capsys, tmp_path, args)
    assert "--joint-names" in line
    for w in words:
        assert w in line, line


# ---- 2. smoothing chosen from the data ------------------------------------------


def test_zero_phase_butterworth_matches_its_closed_form_gain():
    from drakeft.identification.smoothing import (
        butterworth_sos,
        filtfilt,
        zero_phase_gain,
    )

    h, cutoff = 1e-3, 5.0
    dut = butterworth_sos(4, cutoff, h)
    t = h * np.arange(20000)
    mid = slice(5000, 15000)
    for f in (1.0, 3.0, 5.0, 8.0, 20.0):
        x = np.sin(2 * np.pi * f * t + 0.3)
        y = filtfilt(dut, x, 400)
        # zero phase: the output is the input scaled by the closed-form gain
        # 1 / (1 + (tan(pi f h) / tan(pi f_c h))^8), 1/2 at the cut-off
        g = 1.0 / (1.0 + (np.tan(np.pi * f * h) / np.tan(np.pi * cutoff * h)) ** 8)
        assert zero_phase_gain(f, cutoff, h) == pytest.approx(g, rel=1e-12)
        np.testing.assert_allclose(y[mid], g * x[mid], atol=1e-9)
    assert zero_phase_gain(cutoff, cutoff, h) == pytest.approx(0.5)


def test_cutoff_is_chosen_by_cross_validation_and_recorded(capsys, tmp_path, log):
    path = _npz(tmp_path, log)
    code, err, data = _identify(capsys, tmp_path, path, method="all")
    assert code == 0, err
    sm = data["smoothing"]
    curve = sm["cv_curve"]
    assert "parallel" in sm["method"] and "cross-validation" in sm["chosen_by"]
    assert len(curve["cutoff_hz"]) == len(curve["cv_torque_rmse"]) >= 8
    best = int(np.argmin(curve["cv_torque_rmse"]))
    assert sm["cutoff_hz"] == curve["cutoff_hz"][best]
    assert 0.0 < sm["cutoff_hz"] < sm["nyquist_hz"]
    assert (tmp_path / "out" / "cv_curve.png").stat().st_size > 0
    for name in ("batch", "physical", "online"):
        m = data["methods"][name]
        assert len(m["validation_filtered"]["torque_rmse"]) == 7
        assert m["validation_filtered"]["torque_rmse_overall"] > 0.0
        assert m["validation"]["torque_rmse_overall"] < GOOD_RMSE, name
    assert "against the filtered torque" in (tmp_path / "out/report.md").read_text()


def test_cutoff_choice_follows_the_noise(model):
    """Noisier velocities (so a noisier acceleration) get a lower cut-off."""
    from drakeft.identification import identify

    chosen = []
    for v_noise in (5e-4, 3e-2):
        config = SyntheticConfig(duration=3.0, v_noise=v_noise)
        synthetic = simulate_log(ROBOT, config, model=model)
        dut = identify(synthetic.log, ROBOT, model=model, methods="batch")
        chosen.append(dut.smoothing["cutoff_hz"])
    assert chosen[1] < chosen[0] / 2, chosen


def test_cutoff_flag_overrides_the_choice(capsys, tmp_path, log):
    path = _npz(tmp_path, log)
    code, err, data = _identify(capsys, tmp_path, path, "--cutoff", "7.5")
    assert code == 0, err
    assert data["smoothing"]["cutoff_hz"] == 7.5
    assert data["smoothing"]["chosen_by"] == "--cutoff"
    assert data["smoothing"]["cv_curve"] is None
    assert _rmse(data) < GOOD_RMSE


@pytest.mark.parametrize("value", ["600", "0", "-3", "nan"])
def test_cutoff_at_or_above_nyquist_is_one_line(capsys, tmp_path, log, value):
    path = _npz(tmp_path, log)
    args = ["identify", path, "--robot", ROBOT, "--cutoff", value]
    line = _error(capsys, tmp_path, args)
    assert str(path) in line and "--cutoff" in line and "Nyquist" in line


def test_huber_loss_resists_torque_spikes(model):
    """1 % of the torque samples 20 sigma too high (sensor glitches): the Huber
    fits predict the clean held-out torque better than least squares."""
    from drakeft.identification import identify

    synthetic = simulate_log(ROBOT, SyntheticConfig(duration=6.0), model=model)
    log = synthetic.log
    rng = np.random.default_rng(1)
    tau = log.tau.copy()
    spikes = rng.random(tau.shape) < 0.01
    tau[spikes] += 20 * SyntheticConfig().tau_noise
    spiky = dataclasses.replace(log, tau=tau)
    clean = {}
    for robust in (None, "huber"):
        dut = identify(spiky, ROBOT, model=model, methods=("batch", "physical"),
                       robust=robust, cutoff=14.0)  # fmt: skip
        truth = synthetic.exact[3][-dut.validation_log.num_samples :]
        for name, m in dut.methods.items():
            clean[robust, name] = np.sqrt(np.mean((m.predicted - truth) ** 2))
            if robust:
                assert m.fit.extra["robust"]["clipped_fraction"] > 0.01
    for name in ("batch", "physical"):
        assert clean["huber", name] < 0.9 * clean[None, name], clean


# ---- 4. the identified model as a robot -----------------------------------------


@pytest.fixture(scope="module")
def identified(tmp_path_factory, log):
    """An identify run (all methods) on the 3-s log: its output folder."""
    from drakeft.logs import write_npz

    root = tmp_path_factory.mktemp("identified")
    write_npz(log, root / "log.npz")
    out = root / "out"
    args = ["identify", root / "log.npz", "--robot", ROBOT, "--out", out]
    assert main([str(a) for a in args]) == 0
    return out


def test_identified_urdf_loads_in_drake_without_warnings(identified):
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    dut = identified / "identified.urdf"
    plant = MultibodyPlant(0.0)
    parser = Parser(plant)
    parser.SetStrictParsing()  # any parser warning raises
    parser.AddModels(str(dut))
    text = dut.read_text()
    assert "friction=" not in text
    data = json.loads((identified / "identification.json").read_text())
    armature = data["methods"]["physical"]["friction"]["armature"]
    viscous = data["methods"]["physical"]["friction"]["viscous"]
    assert text.count("drake:rotor_inertia") == 7
    assert text.count("drake:gear_ratio") == 7
    from drakeft.robots import load_robot

    robot = load_robot(identified / "identified_robot.yaml")
    assert robot.parser_warnings == ()
    np.testing.assert_allclose(robot.reflected_inertia, armature, rtol=1e-12)
    np.testing.assert_allclose(robot.joint_damping, viscous, rtol=1e-12)


def test_identified_robot_yaml_is_a_robot_of_drakeft_run(identified, tmp_path):
    """identified_robot.yaml as `robot:` of an experiment YAML (what drakeft run
    loads; a 0.5-s `drakeft run` of it is in the report); the Coulomb friction
    is in it as a comment."""
    from drakeft.configs import load_config
    from drakeft.identification.outputs import read_coulomb_friction

    robot_yaml = identified / "identified_robot.yaml"
    data = json.loads((identified / "identification.json").read_text())
    assert data["identified_robot"] == "identified_robot.yaml"
    coulomb = data["methods"]["physical"]["friction"]["coulomb"]
    np.testing.assert_allclose(read_coulomb_friction(robot_yaml), coulomb)
    experiment = tmp_path / "run.yaml"
    excitation = Path(drakeft.__file__).parents[1] / "diagrams/dynamic_excitation.yaml"
    experiment.write_text(
        f"robot: {robot_yaml}\nduration: 0.5\nexcitation_file: {excitation}\n"
    )
    kind, config = load_config(experiment, "dynamic")
    assert kind == "dynamic"
    assert config.robot.name == f"{ROBOT}_identified"
    assert config.robot.urdf == str(identified / "identified.urdf")
    assert config.robot.joint_damping == "keep"
    assert config.robot.rotor_inertia == "keep"
    # The folder can be moved: the robot YAML names its URDF relative to itself.
    moved = tmp_path / "moved"
    shutil.copytree(identified, moved)
    experiment.write_text(
        f"robot: moved/identified_robot.yaml\nduration: 0.5\n"
        f"excitation_file: {excitation}\n"
    )
    _, config = load_config(experiment, "dynamic")
    assert config.robot.urdf == str(moved / "identified.urdf")


# ---- 3. validation on another log -----------------------------------------------


@pytest.fixture(scope="module")
def other_log(model):
    """The same arm as ``log``'s on another trajectory (other stamps, noise)."""
    config = SyntheticConfig(duration=3.0, trajectory_seed=1)
    return simulate_log(ROBOT, config, model=model).log


def test_validate_log_scores_every_method_on_another_log(
    capsys, tmp_path, log, other_log
):
    assert not np.allclose(other_log.q[:100], log.q[:100])
    path, path2 = _npz(tmp_path, log), _npz(tmp_path, other_log, "other.npz")
    code, err, data = _identify(
        capsys, tmp_path, path, "--validate-log", path2, method="all"
    )
    assert code == 0, err
    sigma = SyntheticConfig().tau_noise
    nominal = data["validation_log"]["nominal"]["torque_rmse_overall"]
    assert data["validation_log"]["source"] == "other.npz"
    # 2.1 s identify here; the online estimate (started at 0) needs more
    # (20-s logs: benchmarks/bench_identify_real.py)
    bound = {"batch": 1.6 * sigma, "physical": 1.6 * sigma, "online": 2.5 * sigma}
    for name in ("batch", "physical", "online"):
        other = data["methods"][name]["validation_log"]
        assert len(other["torque_rmse"]) == 7
        assert other["torque_rmse_overall"] < bound[name], name
        assert other["torque_rmse_overall"] < nominal / 10, name
        assert f"{name:>9}: {path2}: torque RMSE" in err


def test_validate_log_of_another_robot_is_one_line(capsys, tmp_path, log):
    path = _npz(tmp_path, log)
    panda = [f"panda_joint{i + 1}" for i in range(7)]
    path2 = _npz(tmp_path, log, "panda.npz", names=panda)
    args = ["identify", path, "--robot", ROBOT, "--validate-log", path2]
    line = _error(capsys, tmp_path, args)
    assert str(path2) in line and "panda_joint1" in line and "left_s0" in line


def test_validate_log_with_another_joint_count_is_one_line(capsys, tmp_path, log):
    path = _npz(tmp_path, log)
    path2 = _npz(
        tmp_path, log, "six.npz", names=(), q=log.q[:, :6], v=log.v[:, :6],
        tau=log.tau[:, :6],
    )  # fmt: skip
    args = ["identify", path, "--robot", ROBOT, "--validate-log", path2]
    line = _error(capsys, tmp_path, args)
    assert str(path2) in line and "6 joint columns" in line


def test_validate_scores_a_model_next_to_the_nominal_urdf(
    capsys, tmp_path, identified, other_log
):
    path2 = _npz(tmp_path, other_log, "other.npz")
    sigma = SyntheticConfig().tau_noise
    scores = {}
    # the same smoothing for the three (a URDF or YAML has none of its own: its
    # cut-off would be chosen again, by cross-validation on the other log)
    ident = json.loads((identified / "identification.json").read_text())
    cutoff = ["--cutoff", ident["smoothing"]["cutoff_hz"]]
    for name in ("identification.json", "identified_robot.yaml", "identified.urdf"):
        args = ["validate", identified / name, path2, "--robot", ROBOT]
        if name != "identification.json":
            args += cutoff
        code, err, data = _run(capsys, tmp_path, args, out=f"v-{name}")
        assert code == 0, err
        assert data["nominal"]["torque_rmse_overall"] > 10 * sigma
        scores[name] = data["torque_rmse_overall"]
    assert scores["identification.json"] < 1.6 * sigma
    # the robot YAML has the physical fit's parameters, Coulomb friction included
    assert scores["identified_robot.yaml"] == pytest.approx(
        scores["identification.json"], rel=1e-6
    )
    # the URDF alone lacks the Coulomb friction (Drake has no URDF field for it)
    assert scores["identification.json"] < scores["identified.urdf"]


@pytest.mark.parametrize("kind", ["npz", "other json", "other robot"])
def test_validate_bad_model_is_one_line(capsys, tmp_path, identified, log, kind):
    path2 = _npz(tmp_path, log)
    if kind == "npz":
        model, words = path2, ["unknown model kind '.npz'"]
    elif kind == "other json":
        model = tmp_path / "metrics.json"
        model.write_text('{"rmse": 1}')
        words = ["not an identification.json"]
    else:
        data = json.loads((identified / "identification.json").read_text())
        data["robot"] = "panda"
        model = tmp_path / "identification.json"
        model.write_text(json.dumps(data))
        words = ["identified for panda", "not for baxter"]
    line = _error(capsys, tmp_path, ["validate", model, path2, "--robot", ROBOT])
    assert str(model) in line
    for w in words:
        assert w in line, line
