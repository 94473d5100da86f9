"""The one config schema (issue 19, item 6): one YAML reader, one error type,
the kinematic estimator as a tagged union, Drake's SimulatorConfig."""

import dataclasses

import pytest
from pydrake.systems.analysis import SimulatorConfig

from drakeft.campaigns.config import BenchmarkConfigError, load_benchmark
from drakeft.configs import ConfigError, load_config
from drakeft.experiments.dynamic.config import (
    DynamicExperimentConfig,
    simulator_config,
)
from drakeft.experiments.kinematic.config import (
    KinematicExperimentConfig,
    KinematicFiniteTime,
    KinematicGradient,
    KinematicPosition,
    KinematicRls,
)
from drakeft.robots import RobotError
from drakeft.schema import FieldError, positive, read_yaml
from drakeft.validation import FieldError as OldFieldError

GRID = """\
robots: [baxter]
estimators:
  rls: {kind: rls, forgetting: 0.5}
sensors:
  clean: {}
seeds: 1
duration: 0.4
time_step: 1e-3
initial_estimates: {zero: 0.0}
"""


def _write(tmp_path, text, name="config.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


# ------------------------------------------------------------ the YAML reader


def test_one_reader_reads_1e_3_as_a_float(tmp_path):
    dut = read_yaml(_write(tmp_path, "a: 1e-3\nb: 1E+3\nc: .5\nd: 5\n"))
    assert dut == {"a": 1e-3, "b": 1e3, "c": 0.5, "d": 5}
    assert isinstance(dut["a"], float) and isinstance(dut["d"], int)


def test_the_benchmark_grid_reads_1e_3_as_a_float(tmp_path):
    dut = load_benchmark(_write(tmp_path, GRID, "bench.yaml"))
    assert dut.time_step == 1e-3
    assert isinstance(dut.time_step, float)


def test_the_benchmark_grid_rejects_a_key_given_twice(tmp_path):
    text = GRID + "duration: 0.5\n"
    with pytest.raises(BenchmarkConfigError, match="given twice"):
        load_benchmark(_write(tmp_path, text, "bench.yaml"))


# --------------------------------------------------------- the one error type


def test_every_config_error_is_a_config_error_and_a_value_error(tmp_path):
    with pytest.raises(FieldError) as field:
        positive("gain", -1.0)
    assert str(field.value) == "gain: expected a finite number > 0, got -1.0"
    with pytest.raises(BenchmarkConfigError) as bench:
        load_benchmark(tmp_path / "missing.yaml")
    for e in (field.value, bench.value):
        assert isinstance(e, ConfigError) and isinstance(e, ValueError)
    assert OldFieldError is FieldError
    # The robot's error stays a ValueError too (callers catch ValueError).
    assert issubclass(RobotError, ValueError)


def test_a_config_error_survives_pickling():
    import pickle

    for dut in (
        ConfigError("a.yaml", "gain", "expected a finite number > 0, got -1.0"),
        FieldError("gain", "a finite number > 0", -1.0),
        BenchmarkConfigError("seeds has duplicates"),
    ):
        again = pickle.loads(pickle.dumps(dut))
        assert type(again) is type(dut)
        assert str(again) == str(dut)
        assert (again.filename, again.field, again.message) == (
            dut.filename,
            dut.field,
            dut.message,
        )


def test_a_config_error_names_the_file_and_the_field(tmp_path):
    path = _write(tmp_path, "experiment: kinematic\ngain: -1.0\n")
    with pytest.raises(ConfigError) as e:
        load_config(path)
    assert e.value.filename == str(path)
    assert e.value.field == "gain"
    assert str(e.value) == f"{path}: gain: expected a finite number > 0, got -1.0"


# ------------------------------------- the kinematic estimator, a tagged union


@pytest.mark.parametrize(
    "tagged, flat",
    [
        (
            "estimator: !KinematicGradient {gain: 1000.0, forgetting: 0.02}",
            "estimator: gradient\ngradient_gain: 1000.0\nforgetting: 0.02",
        ),
        (
            "estimator: !KinematicFiniteTime {gain: 0.03, discretization: explicit}",
            "estimator: ft\ngain: 0.03\ndiscretization: explicit",
        ),
        ("estimator: {gain: 0.03}", "estimator: ft\ngain: 0.03"),
        (
            "estimator: !KinematicPosition {gain: 0.03}",
            "estimator: position\ngain: 0.03",
        ),
        (
            "estimator: !KinematicRls {forgetting: 0.5}",
            "estimator: rls\nforgetting: 0.5",
        ),
    ],
)
def test_a_tagged_kinematic_estimator_equals_its_shorthand(tmp_path, tagged, flat):
    _, dut = load_config(_write(tmp_path, tagged + "\n", "tagged.yaml"))
    _, expected = load_config(_write(tmp_path, flat + "\n", "flat.yaml"))
    assert dut == expected
    assert dut != KinematicExperimentConfig()


def test_a_tagged_kinematic_estimator_in_python():
    cases = [
        (KinematicFiniteTime(gain=0.03), dict(estimator="ft", gain=0.03)),
        (KinematicGradient(gain=1e3), dict(estimator="gradient", gradient_gain=1e3)),
        (KinematicPosition(), dict(estimator="position")),
        (KinematicRls(forgetting=0.5), dict(estimator="rls", forgetting=0.5)),
    ]
    for tagged, flat in cases:
        assert KinematicExperimentConfig(estimator=tagged) == (
            KinematicExperimentConfig(**flat)
        )
    config = dataclasses.replace(
        KinematicExperimentConfig(), estimator=KinematicGradient(gain=5.0)
    )
    assert (config.estimator, config.gradient_gain) == ("gradient", 5.0)


@pytest.mark.parametrize(
    "text, message",
    [
        ("estimator: !KinematicKalman {gain: 1.0}", "estimator: unknown tag"),
        ("estimator: !KinematicRls {gain: 1.0}", "estimator.gain: unknown key"),
        ("estimator: {gain: fast}", "estimator.gain: expected a number"),
        (
            "estimator: !KinematicGradient {gain: 1.0}\ngradient_gain: 2.0",
            "gradient_gain: given twice: here and inside estimator",
        ),
        (
            "estimator: !KinematicGradient {gain: -1.0}",
            "estimator.gain: expected a finite number > 0, got -1.0",
        ),
        (
            "estimator: !KinematicRls {initial_estimate: [0.1]}",
            "estimator.initial_estimate: expected a list of 6 finite numbers",
        ),
        (
            "estimator: !KinematicRls {initial_estimate: [0, 0, 0, 0, 0, .inf]}",
            "estimator.initial_estimate[5]: expected a finite number",
        ),
    ],
)
def test_a_bad_tagged_kinematic_estimator_is_one_line(tmp_path, text, message):
    path = _write(tmp_path, text + "\n")
    with pytest.raises(ConfigError) as e:
        load_config(path, "kinematic")
    assert message in str(e.value) and "\n" not in str(e.value), str(e.value)


# --------------------------------------------------- Drake's SimulatorConfig


def test_the_integration_scheme_is_the_shorthand_of_a_simulator_config():
    config = DynamicExperimentConfig()
    dut = simulator_config(config)
    assert isinstance(dut, SimulatorConfig)
    assert dut.integration_scheme == config.integration_scheme == "runge_kutta2"
    assert dut.max_step_size == config.time_step
    assert not dut.use_error_control
    assert dut.target_realtime_rate == 0.0
    assert not dut.publish_every_time_step


def test_a_simulator_config_in_yaml(tmp_path):
    text = (
        "experiment: dynamic\nduration: 1.0\nsimulator:\n"
        "  integration_scheme: runge_kutta3\n  max_step_size: 2.5e-4\n"
        "  accuracy: 1e-5\n  use_error_control: true\n"
    )
    _, config = load_config(_write(tmp_path, text))
    dut = simulator_config(config)
    assert dut.integration_scheme == "runge_kutta3"
    assert dut.max_step_size == 2.5e-4
    assert dut.accuracy == 1e-5
    assert dut.use_error_control
    bad = text.replace("runge_kutta3", "runge_kutta9")
    with pytest.raises(ConfigError, match="simulator.integration_scheme"):
        load_config(_write(tmp_path, bad, "bad.yaml"))
    typo = text.replace("accuracy", "acuracy")
    with pytest.raises(ConfigError, match=r"simulator.acuracy: unknown key"):
        load_config(_write(tmp_path, typo, "typo.yaml"))
    word = text.replace("2.5e-4", "fast")
    with pytest.raises(ConfigError, match="simulator.max_step_size: expected a num"):
        load_config(_write(tmp_path, word, "word.yaml"))


# ------------------------------------------- the split keeps every name


FIRST_NAMES = {
    "drakeft.experiments.dynamic.config": (
        "AdaptiveFiniteTime COMPOSITE_REGRESSORS CONTROLLERS CONTROLLER_SHORTHANDS "
        "Composite ControllerConfig DISCRETIZATIONS DynamicExperimentConfig "
        "DynamicFiniteTime ESTIMATOR_REGRESSORS ESTIMATOR_SHORTHANDS EstimatorConfig "
        "FLAT_FIELDS FrictionConfig LEAKAGES MIN_BASE_SAMPLES NOMINAL_INERTIAS Na2015 "
        "NoEstimator OnlineEstimator PAPER_ADAPTATION_GAIN PAPER_EXCITATION_FILE "
        "PAPER_K1 PAPER_K2 Pid ROBUST_TERMS SlotineLi apply_controller_shorthand "
        "check_flat_fields check_sensors controller_kind estimator_from_shorthand "
        "excitation_path real_signals repo_root resolved_regressor validate"
    ),
    "drakeft.configs": (
        "ConfigError DuplicateKeyError EXPERIMENTS PAPER_CONFIGS VALIDATORS "
        "detect_experiment load_config load_paper_config normalize_dynamic read_yaml"
    ),
    "drakeft.experiments.registry": (
        "ControllerEntry DynamicBlockContext EstimatorPorts add_controller "
        "add_estimator add_kinematic_estimator controller_entry "
        "kinematic_estimator_is_finite_time kinematic_estimators register_controller "
        "register_estimator register_kinematic_estimator wire_measurement "
        "KINEMATIC_ESTIMATORS"
    ),
    "drakeft.experiments.paper": (
        "DYNAMIC_KEYS DYNAMIC_RUNS KINEMATIC_DIAGNOSTIC_KEYS KINEMATIC_RUN_KEYS "
        "RunPool SIGMAS SWEEP_GAINS dynamic_logs dynamic_run_configs "
        "kinematic_metrics kinematic_run_configs reproduce_dynamic "
        "reproduce_kinematic save_logs"
    ),
    "drakeft.validation": (
        "MAX_VALUE_CHARS FieldError choice integer nonnegative number positive "
        "short_repr vector"
    ),
}


@pytest.mark.parametrize("module", sorted(FIRST_NAMES))
def test_every_first_name_stays_importable(module):
    import importlib

    dut = importlib.import_module(module)
    missing = [n for n in FIRST_NAMES[module].split() if not hasattr(dut, n)]
    assert not missing


def test_the_dynamic_blocks_are_registered_by_the_package():
    from drakeft.experiments import registry
    from drakeft.experiments.dynamic.config import AdaptiveFiniteTime, Pid

    for config in (AdaptiveFiniteTime(), Pid()):
        assert registry.controller_entry(config) is not None
    assert set(registry.kinematic_estimators()) >= {"ft", "gradient", "position", "rls"}
    assert registry.KINEMATIC_ESTIMATORS["position"][1] == "position"


def test_robot_yaml_is_read_by_the_one_reader(tmp_path):
    # A robot YAML reads 1e-3 as a float and refuses a key given twice, as every
    # other drakeft YAML does (it used pydrake's yaml_load, YAML 1.1: a string).
    from drakeft.robots import RobotError, read_robot_yaml

    path = tmp_path / "arm.yaml"
    path.write_text("name: arm\nlock: {j1: 1e-3}\n")
    assert read_robot_yaml(path)["lock"]["j1"] == 1e-3
    path.write_text("name: arm\nname: other\n")
    with pytest.raises(RobotError, match="given twice"):
        read_robot_yaml(path)


def test_a_robot_error_is_the_one_config_error_type():
    import pickle

    from drakeft.robots import RobotError, load_robot
    from drakeft.schema import ConfigError

    with pytest.raises(ConfigError, match="unknown robot|not a registered") as err:
        load_robot("no-such-arm")
    assert isinstance(err.value, RobotError) and isinstance(err.value, ValueError)
    again = pickle.loads(pickle.dumps(err.value))
    assert type(again) is RobotError and str(again) == str(err.value)
