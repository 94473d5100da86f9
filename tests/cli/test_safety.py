"""Issue 9: never lose a user's files, one-line config errors, divergence is a
failure, library input checks, rejected-sample counts.

The CLI cases run the real command in a subprocess (exit codes and messages);
the data-loss cases run in temporary folders that hold a user file that must
survive.
"""

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus, LeafSystem

from drakeft.configs import ConfigError, load_config

ROOT = Path(__file__).resolve().parents[2]
KINEMATIC = ROOT / "diagrams" / "kinematic_estimation.yaml"
USER_TEXT = "my thesis draft\n"
#: drakeft.io.MANIFEST (spelled out so that this file runs against old code too).
MANIFEST = ".drakeft-manifest.json"


def drakeft(*args, cwd=None, env=None, timeout=300, preexec_fn=None):
    """Runs the real command line; returns the CompletedProcess."""
    full_env = dict(os.environ)
    full_env["PYTHONPATH"] = os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]
    )
    full_env.update(env or {})
    return subprocess.run(
        [sys.executable, "-m", "drakeft.cli", *map(str, args)],
        cwd=cwd,
        env=full_env,
        capture_output=True,
        text=True,
        timeout=timeout,
        preexec_fn=preexec_fn,
    )


def start_drakeft(*args, cwd=None):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]
    )
    return subprocess.Popen(
        [sys.executable, "-m", "drakeft.cli", *map(str, args)],
        cwd=cwd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def one_line(proc) -> str:
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    return lines[0]


def user_file(folder: Path, name="thesis.txt") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_text(USER_TEXT)
    return path


def partials(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if ".partial-" in p.name)


# ------------------------------------------------------------------ 1. --out


def test_out_current_folder_with_a_user_file_is_refused(tmp_path):
    mine = user_file(tmp_path)
    proc = drakeft("run", KINEMATIC, "--duration", "0.05", "--out", ".", cwd=tmp_path)
    assert proc.returncode == 2
    assert one_line(proc).startswith("drakeft: --out: ")
    assert mine.read_text() == USER_TEXT
    assert sorted(p.name for p in tmp_path.iterdir()) == ["thesis.txt"]


def test_out_a_folder_of_scripts_is_refused(tmp_path):
    # A copy of the repository's diagrams/ (never the real one).
    scripts = tmp_path / "diagrams"
    shutil.copytree(ROOT / "diagrams", scripts)
    before = sorted(p.name for p in scripts.iterdir())
    proc = drakeft(
        "run", KINEMATIC, "--duration", "0.05", "--out", "diagrams", cwd=tmp_path
    )
    assert proc.returncode == 2
    line = one_line(proc)
    assert "was not written by drakeft" in line and "--force" in line, line
    assert sorted(p.name for p in scripts.iterdir()) == before
    assert (scripts / "kinematic_estimation.py").read_text() == (
        ROOT / "diagrams" / "kinematic_estimation.py"
    ).read_text()


def test_out_home_folder_is_refused_even_with_force(tmp_path):
    home = tmp_path / "home"
    mine = user_file(home)
    work = tmp_path / "work"
    work.mkdir()
    for extra in ([], ["--force"]):
        proc = drakeft(
            "run",
            KINEMATIC,
            "--duration",
            "0.05",
            "--out",
            home,
            *extra,
            cwd=work,
            env={"HOME": str(home)},
        )
        assert proc.returncode == 2, proc.stderr
        assert one_line(proc).startswith("drakeft: --out: ")
        assert mine.read_text() == USER_TEXT
    assert sorted(p.name for p in tmp_path.iterdir()) == ["home", "work"]


def test_out_naming_a_file_is_refused(tmp_path):
    mine = user_file(tmp_path, "results")
    proc = drakeft("run", KINEMATIC, "--duration", "0.05", "--out", mine)
    assert proc.returncode == 2
    assert one_line(proc) == f"drakeft: --out: {mine} exists and is not a folder"
    assert mine.read_text() == USER_TEXT
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]


def test_drakeft_folder_is_replaced_but_not_with_a_user_file_inside(tmp_path):
    out = tmp_path / "out"
    first = drakeft("run", KINEMATIC, "--duration", "0.05", "--out", out)
    assert first.returncode == 0, first.stderr
    manifest = json.loads((out / MANIFEST).read_text())
    assert manifest["files"] == ["config.yaml", "logs.npz", "metrics.json"]
    # drakeft's own folder: replaced.
    (out / "metrics.json").write_text("{}")
    again = drakeft("run", KINEMATIC, "--duration", "0.05", "--out", out)
    assert again.returncode == 0, again.stderr
    assert json.loads((out / "metrics.json").read_text())["experiment"] == "kinematic"
    # A user's file inside it: refused, the file survives.
    notes = user_file(out, "notes.txt")
    proc = drakeft("run", KINEMATIC, "--duration", "0.05", "--out", out)
    assert proc.returncode == 2
    assert "notes.txt" in one_line(proc)
    assert notes.read_text() == USER_TEXT
    # --force replaces it.
    forced = drakeft("run", KINEMATIC, "--duration", "0.05", "--out", out, "--force")
    assert forced.returncode == 0, forced.stderr
    assert not notes.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_force_replaces_a_foreign_folder_and_empty_folders_are_used(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    proc = drakeft("run", KINEMATIC, "--duration", "0.05", "--out", empty)
    assert proc.returncode == 0, proc.stderr
    assert (empty / MANIFEST).is_file()
    foreign = tmp_path / "foreign"
    user_file(foreign)
    proc = drakeft("run", KINEMATIC, "--duration", "0.05", "--out", foreign, "--force")
    assert proc.returncode == 0, proc.stderr
    assert (foreign / MANIFEST).is_file() and not (foreign / "thesis.txt").exists()


def test_unwritable_out_is_found_before_the_simulation(tmp_path):
    mine = user_file(tmp_path)
    start = time.perf_counter()
    # 1000 simulated seconds would take minutes: the error must come first.
    proc = drakeft("run", KINEMATIC, "--duration", "1000", "--out", mine / "sub")
    assert proc.returncode == 2
    assert one_line(proc).startswith(f"drakeft: --out: cannot create {mine}")
    assert time.perf_counter() - start < 60
    assert mine.read_text() == USER_TEXT
    if os.geteuid() != 0:  # root writes anywhere
        locked = tmp_path / "locked"
        locked.mkdir()
        locked.chmod(0o500)
        try:
            proc = drakeft(
                "run", KINEMATIC, "--duration", "1000", "--out", locked / "o"
            )
        finally:
            locked.chmod(0o700)
        assert proc.returncode == 2
        assert "cannot write in" in one_line(proc)


def _wait_for_partial(parent: Path, proc, timeout=120.0) -> Path:
    start = time.perf_counter()
    while time.perf_counter() - start < timeout:
        found = [p for p in parent.iterdir() if ".partial-" in p.name]
        if found:
            time.sleep(0.5)  # the marker is written right after the folder
            return found[0]
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.2)
    raise AssertionError("no partial folder appeared")


@pytest.mark.parametrize(
    "sig, code, delays",
    [
        # Several moments: building the diagram, numba kernels, the simulation
        # (a signal raised inside a C++ callback was once swallowed or crashed).
        (signal.SIGTERM, 128 + 15, (0.0, 0.3, 0.7, 1.5)),
        (signal.SIGHUP, 128 + 1, (1.0,)),
        (signal.SIGINT, 128 + 2, (1.0,)),
    ],
)
def test_sigterm_and_sighup_clean_up_like_ctrl_c(tmp_path, sig, code, delays):
    out = tmp_path / "out"
    assert drakeft("run", KINEMATIC, "--duration", "0.05", "--out", out).returncode == 0
    old = (out / "metrics.json").read_text()
    mine = user_file(tmp_path)
    for delay in delays:
        proc = start_drakeft("run", KINEMATIC, "--duration", "1000", "--out", out)
        _wait_for_partial(tmp_path, proc)
        time.sleep(delay)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=120)
        assert proc.returncode == code, (delay, err)
        assert "no results were written" in err and "Traceback" not in err, err
        assert partials(tmp_path) == []
        assert (out / "metrics.json").read_text() == old
        assert mine.read_text() == USER_TEXT


def test_stale_partial_of_a_killed_run_is_removed_by_the_next_run(tmp_path):
    out = tmp_path / "out"
    proc = start_drakeft("run", KINEMATIC, "--duration", "1000", "--out", out)
    stale = _wait_for_partial(tmp_path, proc)
    proc.kill()  # SIGKILL: no cleanup can run
    proc.communicate(timeout=60)
    assert stale.is_dir()
    # A user's folder that only looks like drakeft's (no marker) survives.
    lookalike = tmp_path / ".out.partial-mine"
    mine = user_file(lookalike)
    done = drakeft("run", KINEMATIC, "--duration", "0.05", "--out", out)
    assert done.returncode == 0, done.stderr
    assert not stale.exists()
    assert mine.read_text() == USER_TEXT
    assert sorted(p.name for p in tmp_path.iterdir()) == [".out.partial-mine", "out"]


@pytest.mark.parametrize("umask", [0o022, 0o027])
def test_output_folder_gets_the_users_umask(tmp_path, umask):
    out = tmp_path / "out"
    proc = drakeft(
        "run",
        KINEMATIC,
        "--duration",
        "0.05",
        "--out",
        out,
        preexec_fn=lambda: os.umask(umask),
    )
    assert proc.returncode == 0, proc.stderr
    assert out.stat().st_mode & 0o777 == 0o777 & ~umask


# -------------------------------------------------------------- 2. bad configs

N7 = "[1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]"
BAD_CONFIGS = {
    "missing excitation_file": (
        "experiment: dynamic\nexcitation_file: /nonexistent/exc.yaml\n",
        "excitation_file: expected a FourierExcitationConfig YAML file (period, "
        "a, b, offset), got '/nonexistent/exc.yaml' (no such file",
    ),
    "wrong-schema excitation_file": (
        "experiment: dynamic\nexcitation_file: {wrong}\n",
        "excitation_file: expected a FourierExcitationConfig YAML file",
    ),
    "NaN in kp": (
        "estimator: ft\nkp: [.nan, 100, 100, 100, 100, 100, 100]\n",
        "kp[0]: expected a finite number > 0, got nan",
    ),
    "NaN in initial_estimate": (
        "estimator: ft\ninitial_estimate: [0.05, .nan, 0.05, 0.2, 0.19, 0.1]\n",
        "initial_estimate[1]: expected a finite number, got nan",
    ),
    "negative noise_seed": (
        "estimator: ft\nnoise_seed: -1\n",
        "noise_seed: expected an integer >= 0 and < 4294967296, got -1",
    ),
    "NaN trajectory frequency": (
        "estimator: ft\ntrajectory:\n  frequency: .nan\n",
        "trajectory.frequency: expected a finite number > 0, got nan",
    ),
    "1-entry amplitude": (
        "estimator: ft\ntrajectory:\n  amplitude: [0.5]\n",
        "trajectory.amplitude: expected a list of 7 finite numbers, got 1 entry: [0.5]",
    ),
    "reversed interval": (
        "estimator: ft\ntrajectory:\n  moving_intervals: [[12.0, 0.0]]\n",
        "trajectory.moving_intervals[0]: expected start < end, got [12.0, 0.0]",
    ),
    "unknown integration_scheme": (
        "experiment: dynamic\nintegration_scheme: rk9\n",
        "integration_scheme: expected one of ['bogacki_shampine3', ",
    ),
    "unknown kinematic integration_scheme": (
        "estimator: ft\nintegrator:\n  integration_scheme: rk9\n",
        "integrator.integration_scheme: expected one of [",
    ),
    "base_samples 0": (
        "experiment: dynamic\nbase_samples: 0\n",
        "base_samples: expected an integer >= 10, got 0",
    ),
    "gain lists of the wrong length": (
        "experiment: dynamic\n"
        + "".join(
            f"{k}: [1.0, 1.0, 1.0]\n"
            for k in ("K1", "K2", "pid_kp", "pid_ki", "pid_kd")
        ),
        "K1: expected a list of 7 finite numbers > 0, got 3 entries: [1.0, 1.0, 1.0]",
    ),
    "pid_kd of zero": (
        f"experiment: dynamic\ncontroller: pid\npid_kd: {N7.replace('1.0', '0.0')}\n",
        "pid_kd[0]: expected a finite number > 0, got 0.0",
    ),
    "unknown discretization": (
        "estimator: ft\ndiscretization: trapezoid\n",
        "discretization: expected one of ['implicit', 'explicit'], got 'trapezoid'",
    ),
    "duplicated key": (
        "estimator: ft\ngain: 0.025\ngain: 0.05\n",
        "gain: given twice (line 3)",
    ),
    "negative integral gain": (
        "estimator: ft\nki: [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\n",
        "ki[0]: expected a finite number >= 0, got -1.0",
    ),
    "negative dynamic integral gain": (
        "experiment: dynamic\npid_ki: [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\n",
        "pid_ki[0]: expected a finite number >= 0, got -1.0",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD_CONFIGS))
def test_bad_config_is_one_line_and_exit_2_before_simulating(tmp_path, case):
    text, expected = BAD_CONFIGS[case]
    wrong = tmp_path / "wrong_schema.yaml"
    wrong.write_text("period: 10.0\nharmonics: 3\n")
    path = tmp_path / "bad.yaml"
    path.write_text(text.replace("{wrong}", str(wrong)))
    out = tmp_path / "out"
    proc = drakeft("run", path, "--out", out)
    assert proc.returncode == 2, proc.stderr
    line = one_line(proc)
    assert line.startswith(f"drakeft: bad config: {path}: {expected}"), line
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "bad.yaml",
        "wrong_schema.yaml",
    ]


def test_every_field_error_is_a_config_error_in_process(tmp_path):
    # The same validators are what load_config runs (no CLI needed).
    path = tmp_path / "bad.yaml"
    path.write_text(BAD_CONFIGS["NaN in kp"][0])
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert info.value.field == "kp[0]"


def test_jobs_0_is_a_one_line_flag_error():
    proc = drakeft("reproduce", "--quick", "--jobs", "0")
    assert proc.returncode == 2
    assert one_line(proc) == (
        "drakeft: argument --jobs: expected an integer >= 1, got '0' "
        "(see drakeft reproduce --help)"
    )


def test_bad_duration_names_the_flag_not_the_file(tmp_path):
    for bad in ("-1", "nan", "inf", "soon", "0"):
        proc = drakeft("run", KINEMATIC, "--duration", bad, "--out", tmp_path / "o")
        assert proc.returncode == 2
        line = one_line(proc)
        assert line.startswith("drakeft: argument --duration: expected a finite "), line
        assert str(KINEMATIC) not in line
    assert not (tmp_path / "o").exists()


def test_a_directory_as_config_is_reported_as_a_directory(tmp_path):
    proc = drakeft("run", tmp_path, "--out", tmp_path / "o")
    assert proc.returncode == 2
    assert one_line(proc) == (
        f"drakeft: bad config: {tmp_path}: is a directory, expected a YAML config file"
    )


def test_long_bad_values_are_cut_to_80_characters(tmp_path):
    from drakeft.experiments.registry import kinematic_estimators

    value = "x" * 500
    path = tmp_path / "bad.yaml"
    path.write_text(f"estimator: {value}\n")
    proc = drakeft("run", path, "--out", tmp_path / "o")
    assert proc.returncode == 2
    line = one_line(proc)
    head = (
        f"drakeft: bad config: {path}: estimator: "
        f"expected one of {list(kinematic_estimators())}, got "
    )
    assert line.startswith(head), line
    shown = line[len(head) :]
    assert len(shown) == 80 and shown.endswith("...") and shown.startswith("'xxx")


def test_yaml_1e_minus_6_is_a_number(tmp_path):
    path = tmp_path / "k.yaml"
    path.write_text("estimator: ft\nforgetting: 1e-6\ngain: 2.5E-2\nduration: 1e1\n")
    name, config = load_config(path)
    assert name == "kinematic"
    assert config.forgetting == 1e-6 and config.gain == 0.025
    assert config.duration == 10.0 and isinstance(config.duration, float)
    # Strings stay strings and integers stay integers.
    path.write_text("estimator: ft\nnoise_seed: 12\n")
    assert load_config(path)[1].noise_seed == 12


def test_a_config_that_passes_validation_builds_and_runs():
    # The edge values the validators allow must build and run: the arm moves,
    # its state and the controller's torque stay finite.
    from pydrake.systems.analysis import Simulator

    from drakeft.experiments.dynamic import (
        MIN_BASE_SAMPLES,
        DynamicExperimentConfig,
        make_dynamic_diagram,
    )
    from drakeft.experiments.dynamic import validate as validate_dynamic

    config = DynamicExperimentConfig(
        controller="pid",
        base_samples=MIN_BASE_SAMPLES,
        pid_ki=[0.0] * 7,
        estimator_time_step=3e-3,
    )
    validate_dynamic(config)
    diagram, parts = make_dynamic_diagram(config)
    simulator = Simulator(diagram)
    simulator.AdvanceTo(0.03)
    root = simulator.get_context()
    plant = parts.plant
    x = plant.GetPositionsAndVelocities(plant.GetMyContextFromRoot(root))
    assert np.all(np.isfinite(x))
    assert np.linalg.norm(x[plant.num_positions() :]) > 1e-6
    assert parts.estimator is None  # PID: no estimator to run
    tau = parts.controller.get_output_port_actuation().Eval(
        parts.controller.GetMyContextFromRoot(root)
    )
    assert np.all(np.isfinite(tau)) and np.any(tau != 0.0)


# ------------------------------------------------------------- 3. divergence

REPRO = "experiment: dynamic\nduration: 1\ntime_step: 0.01\n"


def test_diverged_run_exits_3_with_results_so_far(tmp_path):
    path = tmp_path / "d.yaml"
    path.write_text(REPRO)
    out = tmp_path / "out"
    proc = drakeft("run", path, "--out", out)
    assert proc.returncode == 3, proc.stderr
    line = one_line(proc)
    assert line.startswith("drakeft: run diverged at t = "), line
    assert f"results so far in {out}" in line
    metrics = json.loads((out / "metrics.json").read_text())
    d = metrics["diverged"]
    assert 0 < d["time"] < 1.0 and d["reason"] in line
    assert metrics["sim_time_s"] == pytest.approx(d["time"])
    # Stopped early, before the torques of 1e11 N m of the unchecked run.
    assert max(metrics["max_abs_torque"]) < 1e9
    with np.load(out / "logs.npz") as logs:
        assert logs["run/t"][-1] == pytest.approx(d["time"])
    assert (out / MANIFEST).is_file() and (out / "config.yaml").is_file()


def test_divergence_monitor_stops_at_the_bound_of_a_closed_form():
    from drakeft.progress import DivergenceMonitor, advance_or_diverge, bound_check

    class Growth(LeafSystem):
        """x' = x, x(0) = 1: x(t) = e^t."""

        def __init__(self):
            super().__init__()
            state = self.DeclareContinuousState(1)
            self.DeclareStateOutputPort("x", state)

        def DoCalcTimeDerivatives(self, context, derivatives):
            derivatives.get_mutable_vector().SetFromVector(
                context.get_continuous_state_vector().CopyToVector()
            )

    system = Growth()
    simulator = Simulator(system)
    simulator.get_mutable_context().SetContinuousState([1.0])
    simulator.get_mutable_integrator().set_maximum_step_size(1e-3)
    port = system.get_output_port()
    check = bound_check("x", "m", lambda c: port.Eval(c), 1000.0)
    dut = DivergenceMonitor([check], check_period=0.0)
    dut.attach(simulator)
    advance_or_diverge(simulator, 20.0, dut)
    t = dut.diverged["time"]
    # The first step past e^t = 1000, t = ln(1000) = 6.9078 s.
    assert math.log(1000.0) <= t <= math.log(1000.0) + 2e-3
    assert dut.diverged["reason"].startswith("|x_1| = 1e+03 m > 1e+03 m")
    assert simulator.get_context().get_time() == pytest.approx(t)


class _Growth(LeafSystem):
    """x' = x, x(0) = 1: x(t) = e^t; a second output raises above ``limit``."""

    def __init__(self, limit=float("inf")):
        super().__init__()
        state = self.DeclareContinuousState(1)
        self.DeclareStateOutputPort("x", state)
        self._limit = limit
        self.DeclarePeriodicPublishEvent(1e-3, 0.0, self._publish)

    def DoCalcTimeDerivatives(self, context, derivatives):
        derivatives.get_mutable_vector().SetFromVector(
            context.get_continuous_state_vector().CopyToVector()
        )

    def _publish(self, context):
        x = context.get_continuous_state_vector()[0]
        if x > self._limit:
            raise ValueError(f"block: x = {x} is too large")


def test_an_error_of_a_block_on_a_bad_state_counts_as_divergence():
    from drakeft.progress import DivergenceMonitor, advance_or_diverge, bound_check

    system = _Growth(limit=1000.0)
    port = system.get_output_port()
    simulator = Simulator(system)
    simulator.get_mutable_context().SetContinuousState([1.0])
    # Checks every 100 s: only the block's error can stop this run.
    check = bound_check("x", "m", lambda c: port.Eval(c), 1000.0)
    dut = DivergenceMonitor([check], check_period=100.0)
    dut.attach(simulator)
    advance_or_diverge(simulator, 20.0, dut)
    assert dut.diverged["reason"].startswith("|x_1| = 1e+03 m > 1e+03 m (")
    assert "block: x = " in dut.diverged["reason"]
    assert math.log(1000.0) <= dut.diverged["time"] < math.log(1000.0) + 2e-3
    # The same error with a state that passes the checks is a bug: it propagates.
    simulator = Simulator(_Growth(limit=1000.0))
    simulator.get_mutable_context().SetContinuousState([1.0])
    loose = DivergenceMonitor([lambda c: None], check_period=100.0)
    loose.attach(simulator)
    with pytest.raises(ValueError, match="block: x = "):
        advance_or_diverge(simulator, 20.0, loose)


def test_divergence_monitor_keeps_the_progress_monitor():
    from drakeft.progress import DivergenceMonitor, advance_or_diverge

    calls = []

    def inner(context):
        calls.append(context.get_time())
        return EventStatus.DidNothing()

    class Clock(LeafSystem):
        def __init__(self):
            super().__init__()
            self.DeclarePeriodicPublishEvent(0.1, 0.0, lambda c: None)

    simulator = Simulator(Clock())
    simulator.set_monitor(inner)
    dut = DivergenceMonitor([lambda c: None], check_period=0.0)
    dut.attach(simulator)
    advance_or_diverge(simulator, 1.0, dut)
    assert dut.diverged is None and len(calls) >= 10


def test_reproduce_marks_a_diverged_run_in_report_md(tmp_path, monkeypatch):
    import drakeft.configs as configs
    from drakeft import cli

    original = configs.load_paper_config

    def paper(experiment, **overrides):
        if experiment == "dynamic":  # 1 kHz: documented to diverge
            overrides.update(duration=0.2, time_step=1e-3)
        else:
            overrides.update(duration=0.1)
        return original(experiment, **overrides)

    monkeypatch.setattr(configs, "load_paper_config", paper)
    out = tmp_path / "results"
    assert cli.main(["reproduce", "--quick", "--jobs", "1", "--out", str(out)]) == 3
    report = (out / "report.md").read_text()
    dyn = json.loads((out / "dynamic" / "metrics.json").read_text())
    d = dyn["controllers"]["ft"]["diverged"]
    assert d is not None and d["time"] < 0.2
    assert f"| ft **DIVERGED at t = {d['time']:.3g} s: {d['reason']}** |" in report
    assert "**Diverged runs: dynamic/ft (t = " in report
    summary = json.loads((out / "summary.json").read_text())
    assert summary["diverged"]
    # A diverged kinematic run is marked the same way.
    from drakeft.report import diverged_runs, kinematic_section

    kin = json.loads((out / "kinematic" / "metrics.json").read_text())
    assert diverged_runs(kin, None) == []
    kin["diagnostics"]["gradient"]["diverged"] = {"time": 0.05, "reason": "r"}
    lines = kinematic_section(kin, "kinematic")
    assert any(
        x.startswith("| gradient **DIVERGED at t = 0.05 s: r** |") for x in lines
    )
    assert diverged_runs(kin, None) == ["kinematic/gradient (t = 0.05 s: r)"]


# --------------------------------------------------------- 4. library inputs


@pytest.fixture(scope="module")
def regressor():
    from drakeft.dynamics import InertialRegressor
    from drakeft.models import make_baxter_plant

    return InertialRegressor(make_baxter_plant())


@pytest.fixture(scope="module")
def base(regressor):
    from drakeft.dynamics import BaseParameters

    return BaseParameters.from_regressor(regressor)


def test_complex_arrays_are_rejected(regressor, base):
    from drakeft.kinematics import BAXTER_DH
    from drakeft.systems.controllers import PidBaseline

    z = np.zeros(7)
    with pytest.raises(ValueError, match="q must be real"):
        regressor.regressor(z + 1e-3j, z, z)
    with pytest.raises(ValueError, match="v_r must be real"):
        regressor.slotine_li(z, z, z + 1j, z)
    with pytest.raises(ValueError, match="Q must be real"):
        regressor.regressor_batch(np.zeros((2, 7), complex), np.zeros((2, 7)), z[None])
    with pytest.raises(ValueError, match="Phi must be real"):
        base.project(np.zeros(70, complex))
    with pytest.raises(ValueError, match="S must be real"):
        base.reduce(np.zeros((7, 70), complex))
    with pytest.raises(ValueError, match="q must be real"):
        BAXTER_DH.position(z + 0j)
    with pytest.raises(ValueError, match="kp must be real"):
        PidBaseline(kp=[1.0 + 1j] * 7, ki=[0.0] * 7, kd=[1.0] * 7)


def test_non_finite_regressor_output_raises(regressor):
    z = np.zeros(7)
    with pytest.raises(ValueError, match="not finite"):
        regressor.regressor(z, z + 1e200, z)
    with pytest.raises(ValueError, match="not finite"):
        regressor.slotine_li(z, z + 1e160, z + 1e160, z)
    with pytest.raises(ValueError, match="not finite"):
        regressor.regressor_batch(z[None], z[None] + 1e200, z[None])
    # Large but representable inputs still work (the oracle: S Phi = tau).
    assert np.all(np.isfinite(regressor.regressor(z, z + 1e3, z)))


def test_dh_chain_rejects_non_integer_unknowns():
    from drakeft.kinematics import BAXTER_DH, DHChain

    c = BAXTER_DH
    for bad in ((0.5,), (True,), (1, 2.0)):
        with pytest.raises(ValueError, match="unknown indices must be integers"):
            DHChain(c.alpha, c.a, c.d, c.theta_offset, unknown=bad)
    dut = DHChain(c.alpha, c.a, c.d, c.theta_offset, unknown=(np.int64(0), 1))
    assert dut.unknown == (0, 1)


def test_dynamic_estimator_takes_numpy_floats_and_rejects_bools(regressor, base):
    from drakeft.systems.dynamic_estimator import DynamicFiniteTimeEstimator

    dut = DynamicFiniteTimeEstimator(
        regressor,
        base,
        forgetting=np.float64(2.0),
        initial_information=np.float32(1.0),
        time_step=np.float64(4e-3),
    )
    assert dut.num_parameters == base.num_base
    for name in ("forgetting", "initial_information", "time_step"):
        with pytest.raises(ValueError, match=f"{name} must be finite and > 0"):
            DynamicFiniteTimeEstimator(regressor, base, **{name: True})


def test_none_for_a_regressor_or_base_raises_value_error(regressor, base):
    from drakeft.dynamics import BaseParameters
    from drakeft.systems.controllers import (
        AdaptiveFiniteTimeController,
        SlotineLiController,
    )
    from drakeft.systems.dynamic_estimator import DynamicFiniteTimeEstimator

    gains = dict(K1=[1.0] * 7, lambda_=1.0, adaptation_gain=1.0)
    with pytest.raises(ValueError, match="regressor must be an InertialRegressor"):
        DynamicFiniteTimeEstimator(None, base)
    with pytest.raises(ValueError, match="regressor must be an InertialRegressor"):
        SlotineLiController(None, base, **gains)
    with pytest.raises(ValueError, match="regressor must be an InertialRegressor"):
        AdaptiveFiniteTimeController(None, base, K2=[0.0] * 7, **gains)
    with pytest.raises(ValueError, match="base_parameters must be a BaseParameters"):
        DynamicFiniteTimeEstimator(regressor, "base")
    with pytest.raises(ValueError, match="regressor must be an InertialRegressor"):
        BaseParameters.from_regressor(None)
    with pytest.raises(ValueError, match="Phi must have 70 entries"):
        base.project(None)
    with pytest.raises(ValueError, match="S must have 70 columns"):
        base.reduce(None)


def test_pid_baseline_with_no_joints_is_rejected():
    from drakeft.systems.controllers import PidBaseline

    with pytest.raises(ValueError, match=">= 1 joint"):
        PidBaseline(kp=[], ki=[], kd=[])


def test_base_parameters_from_too_few_samples_raise_with_the_count(regressor):
    from drakeft.dynamics import BaseParameters

    with pytest.raises(
        ValueError, match=r"6 samples x 7 joints = 42 rows reach rank 42"
    ):
        BaseParameters.from_regressor(regressor, num_samples=6)
    # Enough rows: the rank is the 43 base parameters (below the row count).
    assert BaseParameters.from_regressor(regressor, num_samples=7).num_base == 43
    assert BaseParameters.from_regressor(regressor, num_samples=10).num_base == 43


# ------------------------------------------------------ 5. rejected samples


def test_metrics_json_counts_rejections_of_filter_and_estimator(tmp_path):
    path = tmp_path / "d.yaml"
    path.write_text(REPRO)
    proc = drakeft("run", path, "--out", tmp_path / "dyn")
    assert proc.returncode == 3
    dyn = json.loads((tmp_path / "dyn" / "metrics.json").read_text())
    assert dyn["rejected_samples"] == {"estimator": dyn["estimator_holds"]}
    proc = drakeft("run", KINEMATIC, "--duration", "0.05", "--out", tmp_path / "kin")
    assert proc.returncode == 0, proc.stderr
    kin = json.loads((tmp_path / "kin" / "metrics.json").read_text())
    assert kin["rejected_samples"] == {"filter": 0, "estimator": 0}
    assert kin["diagnostics"]["run"]["rejected_samples"] == {
        "filter": 0,
        "estimator": 0,
    }


def test_filter_rejections_reach_the_metrics(monkeypatch):
    """NaN measurements during 20 <= t < 30 ms: the filter rejects those 10
    samples and holds, so the estimator sees none."""
    import drakeft.experiments.kinematic as kinematic
    from drakeft.systems.sensors import EndEffectorPositionSensor

    class Dropout(EndEffectorPositionSensor):
        def _calc_position(self, context, output):
            super()._calc_position(context, output)
            if 0.02 - 1e-9 <= context.get_time() < 0.03 - 1e-9:
                output.SetFromVector(np.full(3, np.nan))

    # The builder's module (drakeft.experiments.kinematic.build) makes the sensor.
    monkeypatch.setattr(kinematic.build, "EndEffectorPositionSensor", Dropout)
    config = kinematic.KinematicExperimentConfig(duration=0.1)
    dut = kinematic.run_kinematic_experiment(config)
    assert dut["rejected_samples"] == {"filter": 10, "estimator": 0}
    assert dut["diverged"] is None
