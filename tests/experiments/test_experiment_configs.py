"""The experiment configs of the second layout: tagged controllers and
estimators, the first layout's shorthands and flat fields, robot:, one loader."""

import dataclasses

import pytest
from pydrake.common.yaml import yaml_dump_typed

from drakeft.configs import ConfigError, load_config
from drakeft.experiments import registry
from drakeft.experiments.dynamic import (
    AdaptiveFiniteTime,
    DynamicExperimentConfig,
    DynamicFiniteTime,
    Na2015,
    NoEstimator,
    OnlineEstimator,
    Pid,
    SlotineLi,
    controller_kind,
    excitation_path,
    make_dynamic_diagram,
    repo_root,
    run_dynamic_experiment,
)
from drakeft.experiments.kinematic import KinematicExperimentConfig


def _load(tmp_path, text, experiment="dynamic"):
    path = tmp_path / "c.yaml"
    path.write_text(text)
    return load_config(path, experiment)[1]


@pytest.mark.parametrize(
    "name, controller, estimator, reduction",
    [
        ("ft", AdaptiveFiniteTime(), DynamicFiniteTime(), True),
        ("ft_full", AdaptiveFiniteTime(), DynamicFiniteTime(), False),
        ("slotine_li", SlotineLi(), NoEstimator(), True),
        ("na2015", Na2015(), DynamicFiniteTime(), True),
        ("pid", Pid(), NoEstimator(), True),
    ],
)
def test_first_layout_controller_strings_are_shorthands(
    tmp_path, name, controller, estimator, reduction
):
    dut = _load(tmp_path, f"controller: {name}\n")
    assert dut.controller == controller and dut.estimator == estimator
    assert dut.model_reduction is reduction
    assert controller_kind(dut) == name
    # The same in Python.
    assert DynamicExperimentConfig(controller=name) == dut


def test_tagged_form_round_trips_through_yaml_dump_typed(tmp_path):
    config = DynamicExperimentConfig(
        robot="panda",
        controller=Pid(kp=[1.0] * 7),
        estimator=DynamicFiniteTime(forgetting=0.5, regressor="filtered"),
        duration=3.0,
        excitation_file="diagrams/dynamic_excitation.yaml",
    )
    text = yaml_dump_typed(config)
    # The first alternative (DynamicFiniteTime) is written untagged.
    assert "controller: !Pid" in text and "regressor: filtered" in text
    assert _load(tmp_path, text) == config
    # Untagged mappings are the first alternative, as in Drake.
    dut = _load(tmp_path, "controller: {robust_term: sign}\nestimator: {}\n")
    assert dut.controller == AdaptiveFiniteTime(robust_term="sign")
    assert dut.estimator == DynamicFiniteTime()
    dut = _load(tmp_path, "controller: !Pid {}\nestimator: none\n")
    assert dut.estimator == NoEstimator()


def test_flat_fields_go_into_the_chosen_config(tmp_path):
    dut = _load(
        tmp_path,
        "controller: slotine_li\nslotine_li_gain: 7.0\npid_kp: [1, 2, 3, 4, 5, 6, 7]\n"
        "forgetting: 0.5\n",
    )
    # pid_kp belongs to another controller: ignored, as in the first layout
    # (but checked: a bad value is an error under its own name).
    assert dut.controller == SlotineLi(adaptation_gain=7.0)
    assert dut.estimator == NoEstimator()
    dut = _load(
        tmp_path,
        "controller: pid\npid_kp: [1, 2, 3, 4, 5, 6, 7]\nestimator: ft\n"
        "forgetting: 0.5\nestimator_time_step: 0.002\n",
    )
    assert dut.controller == Pid(kp=[1, 2, 3, 4, 5, 6, 7])
    assert dut.estimator == DynamicFiniteTime(forgetting=0.5, time_step=0.002)
    dut = _load(
        tmp_path, "controller: ft\nK2: [0, 0, 0, 0, 0, 0, 0]\nleakage: explicit\n"
    )
    assert dut.controller == AdaptiveFiniteTime(K2=[0.0] * 7, leakage="explicit")


@pytest.mark.parametrize(
    "text, expected",
    [
        ("controller: lqr\n", "controller: expected one of ['ft', 'ft_full'"),
        (
            "controller: !Pid {}\npid_kp: [1, 1, 1, 1, 1, 1, 1]\n",
            "pid_kp: a field of the first layout; with a tagged controller write "
            "it inside controller: !Pid {kp: ...}",
        ),
        ("controller: !Lqr {}\n", "controller: unknown tag !Lqr"),
        (
            "controller: !Pid {kp: [1, -2, 3, 4, 5, 6, 7]}\n",
            "controller.kp[1]: expected a finite number > 0, got -2",
        ),
        (
            "controller: !Pid {kp: [1, 2]}\n",
            "controller.kp: expected a list of 7 finite numbers > 0, got 2 entries",
        ),
        ("controller: pid\npid_kp: [1, 2]\n", "pid_kp: expected a list of 7"),
        (
            "controller: slotine_li\npid_ki: [-1, 0, 0, 0, 0, 0, 0]\n",
            "pid_ki[0]: expected a finite number >= 0, got -1",
        ),
        ("controller: ft\nestimator: none\n", "estimator: expected an estimator"),
        ("estimator: !DynamicFiniteTime {regressor: magic}\n", "estimator.regressor"),
        ("robot: nobody\n", "nobody"),
    ],
)
def test_bad_dynamic_configs_say_what_to_write(tmp_path, text, expected):
    with pytest.raises(ConfigError) as info:
        _load(tmp_path, text)
    message = str(info.value)
    assert len(message.splitlines()) == 1
    assert expected in message, message


def test_robot_field_forms(tmp_path):
    assert _load(tmp_path, "robot: baxter\n").robot.name == "baxter"
    # A URDF path is relative to the YAML file (the robot loads at validation;
    # tests/robots/test_experiments_robots.py runs one).
    with pytest.raises(ConfigError) as info:
        _load(tmp_path, "robot: {urdf: arm.urdf, lock: {finger: 0.0}}\n")
    message = str(info.value)
    assert f"robot: URDF file {(tmp_path / 'arm.urdf').resolve()} does not" in message
    k = _load(tmp_path, "robot: baxter\nestimator: gradient\n", "kinematic")
    assert isinstance(k, KinematicExperimentConfig) and k.estimator == "gradient"


def test_registry_dispatches_on_the_config_type():
    for config, reads in (
        (AdaptiveFiniteTime(), "parameter_target"),
        (Na2015(), "information"),
        (SlotineLi(), None),
        (Pid(), None),
    ):
        assert registry.controller_entry(config).reads == reads

    @dataclasses.dataclass
    class Unknown:
        pass

    with pytest.raises(ValueError, match="Unknown is not registered"):
        registry.controller_entry(Unknown())
    assert set(registry.kinematic_estimators()) >= {"ft", "gradient"}


def test_split_estimator_chain_builds_behind_the_same_ports():
    for form, block in (
        ("acceleration", "AccelerationRegressor"),
        ("filtered", "FilteredRegressor"),
    ):
        config = DynamicExperimentConfig(estimator=DynamicFiniteTime(regressor=form))
        diagram, parts = make_dynamic_diagram(config)
        names = [type(s).__name__ for s in diagram.GetSystems()]
        assert block in names and "EstimatorSystem" in names
        assert "DynamicFiniteTimeEstimator" not in names
        assert not parts.controller.HasAnyDirectFeedthrough()
    # Na2015 reads the information of the split chain too.
    config = DynamicExperimentConfig(
        controller=Na2015(), estimator=DynamicFiniteTime(regressor="acceleration")
    )
    make_dynamic_diagram(config)[0].CreateDefaultContext()


def test_excitation_file_next_to_the_config(tmp_path):
    source = repo_root() / "diagrams" / "dynamic_excitation.yaml"
    (tmp_path / "mine.yaml").write_text(source.read_text())
    dut = _load(tmp_path, "excitation_file: mine.yaml\n")
    assert dut.excitation_file == str((tmp_path / "mine.yaml").resolve())
    # Not there: the source tree (the shipped configs' rule).
    dut = _load(tmp_path, "excitation_file: diagrams/dynamic_excitation.yaml\n")
    assert excitation_path(dut) == source


def test_online_registry_estimator_plugs_into_the_chain(tmp_path):
    """estimator: !OnlineEstimator {kind: ...}: any drakeft.online.registry kind
    behind the same ports; the FT controller reads its estimate."""
    dut = _load(
        tmp_path,
        "estimator: !OnlineEstimator {kind: rls, options: {forgetting: 0.5}}\n",
    )
    assert dut.estimator == OnlineEstimator(kind="rls", options={"forgetting": 0.5})
    with pytest.raises(ConfigError, match="unknown estimator kind 'magic'"):
        _load(tmp_path, "estimator: !OnlineEstimator {kind: magic}\n")
    result = run_dynamic_experiment(dataclasses.replace(dut, duration=2.0))
    # Exact data: RLS reaches the base parameters within 2 s (the paper's FT
    # estimator with eta = 1 is still 0.28 off then).
    assert result.metrics["final_qb_rel_error"] < 1e-3
    assert result.metrics["estimator_holds"] == 0
