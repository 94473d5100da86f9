"""Issue 18, the inputs part: design-excitation --out and --html never replace a
file without --force and are checked before the work (cases 4, 5, 17), the
design-excitation flags are one-line errors that name the flag (case 25), a
robot YAML's paths are relative to that file (case 6), non-physical URDF
inertias (case 11) and invalid robot YAML (case 16) are one-line errors.

The commands run in this process (drakeft.cli.main, capsys) or as a subprocess
of the drakeft that the test imports, so that this file also runs against an
older drakeft. The data-loss cases hold a user file that must survive byte for
byte.
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

import drakeft
from drakeft import cli
from drakeft.configs import load_config

#: The drakeft under test (its source tree: diagrams/, the package's parent).
ROOT = Path(drakeft.__file__).resolve().parents[1]
KINEMATIC = ROOT / "diagrams" / "kinematic_estimation.yaml"
USER_TEXT = "my own notes, not drakeft's\n"
MANIFEST = ".drakeft-manifest.json"
#: A search that is quick but real (baxter: 43 base parameters, >= 7 samples).
QUICK_SEARCH = ["--random", "2", "--refine", "0", "--samples", "40"]


def _env() -> dict:
    env = dict(os.environ)
    paths = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    if str(ROOT) not in paths:
        env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *paths])
    return env


def drakeft_cmd(*args, cwd=None, timeout=300):
    """Runs the real command line; returns the CompletedProcess."""
    return subprocess.run(
        [sys.executable, "-m", "drakeft.cli", *map(str, args)],
        cwd=cwd,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def start_drakeft(*args, cwd=None):
    return subprocess.Popen(
        [sys.executable, "-m", "drakeft.cli", *map(str, args)],
        cwd=cwd,
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def main(argv, capsys) -> tuple[int, str]:
    """drakeft.cli.main in this process: (exit code, stderr)."""
    capsys.readouterr()
    try:
        code = cli.main([str(a) for a in argv])
    except SystemExit as e:  # argparse
        code = e.code
    return code, capsys.readouterr().err


def one_line(err: str) -> str:
    lines = [
        line
        for line in err.strip().splitlines()
        if not line.startswith("INFO:drake:Meshcat")  # Drake's own notice
    ]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def user_file(folder: Path, name: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_text(USER_TEXT)
    return path


def partials(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if ".partial" in p.name)


@pytest.fixture
def no_search(monkeypatch):
    """Makes the excitation search fail loudly: a check that must come before
    it then proves that it does."""
    import drakeft.excitation

    def search(*args, **kwargs):
        raise AssertionError("the search started before the checks")

    monkeypatch.setattr(drakeft.excitation, "design_excitation", search)
    monkeypatch.setattr(drakeft.excitation, "search_excitation", search)


# ------------------------------------------------------------------------------
# Case 4, 17: design-excitation --out
# ------------------------------------------------------------------------------


def test_case4_design_excitation_keeps_an_existing_file_unless_force(tmp_path, capsys):
    mine = user_file(tmp_path, "user.yaml")
    argv = ["design-excitation", "--robot", "baxter", "--out", mine, *QUICK_SEARCH]
    code, err = main(argv, capsys)
    assert code == 2
    line = one_line(err)
    assert "--out" in line and "user.yaml" in line and "--force" in line, line
    assert mine.read_text() == USER_TEXT
    assert partials(tmp_path) == []
    # --force replaces it, atomically, with the design.
    code, err = main([*argv, "--force"], capsys)
    assert code == 0, err
    assert "period" in yaml.safe_load(mine.read_text())
    assert partials(tmp_path) == []


def test_case4_design_excitation_refuses_before_the_search(tmp_path, capsys, no_search):
    mine = user_file(tmp_path, "user.yaml")
    argv = ["design-excitation", "--robot", "baxter", "--out", mine]
    code, err = main(argv, capsys)
    assert code == 2 and "user.yaml" in one_line(err)
    assert mine.read_text() == USER_TEXT


@pytest.mark.parametrize(
    "where, expected",
    [
        ("folder", "is a folder"),
        ("under_a_file", "is a file, not a folder"),
        ("/proc/drakeft-x.yaml", "/proc is not a place for results"),
        ("/sys/drakeft-x.yaml", "/sys is not a place for results"),
    ],
)
def test_case17_design_excitation_bad_out_is_one_line_before_the_search(
    tmp_path, capsys, no_search, where, expected
):
    mine = user_file(tmp_path, "notes.txt")
    if where == "folder":
        out = tmp_path / "folder"
        user_file(out, "inside.txt")
    elif where == "under_a_file":
        out = mine / "x.yaml"
    else:
        out = Path(where)
    argv = ["design-excitation", "--robot", "baxter", "--out", out]
    code, err = main(argv, capsys)
    assert code == 2
    line = one_line(err)
    assert "--out" in line and expected in line, line
    assert mine.read_text() == USER_TEXT
    assert partials(tmp_path) == []


def test_case17_design_excitation_into_a_folder_leaves_no_partial(tmp_path):
    """The real command (no patched search): exit 2, one line, the folder and
    its file untouched, no .NAME.partial beside it."""
    folder = tmp_path / "designs"
    mine = user_file(folder, "keep.txt")
    proc = drakeft_cmd(
        "design-excitation", "--robot", "baxter", "--out", folder, *QUICK_SEARCH
    )
    assert proc.returncode == 2, proc.stderr
    assert "is a folder" in one_line(proc.stderr)
    assert mine.read_text() == USER_TEXT
    assert sorted(p.name for p in tmp_path.iterdir()) == ["designs"]
    assert sorted(p.name for p in folder.iterdir()) == ["keep.txt"]


def test_design_excitation_sigterm_during_the_search_writes_nothing(tmp_path):
    out = tmp_path / "x.yaml"
    proc = start_drakeft(
        "design-excitation", "--robot", "baxter", "--out", out, "--random", "100000"
    )
    time.sleep(4.0)  # imports, the model, then the search
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------------------
# Case 25: design-excitation flags
# ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "flag, value",
    [
        ("--harmonics", "-2"),
        ("--harmonics", "1"),
        ("--samples", "0"),
        ("--samples", "3"),  # fewer rows than Baxter's 43 base parameters
        ("--seed", "-1"),
        ("--random", "0"),
        ("--refine", "-1"),
        ("--period", "0"),
        ("--period", "nan"),
        ("--time-step", "0"),
        ("--time-step", "-1e-3"),
        ("--time-step", "inf"),
    ],
)
def test_case25_bad_design_flags_name_the_flag(
    tmp_path, capsys, no_search, flag, value
):
    out = tmp_path / "x.yaml"
    # FLAG=VALUE: argparse would read "-1e-3" alone as an option
    argv = ["design-excitation", "--robot", "baxter", "--out", out, f"{flag}={value}"]
    code, err = main(argv, capsys)
    assert code == 2
    line = one_line(err)
    assert line.startswith("drakeft: ") and flag in line, line
    assert not out.exists() and partials(tmp_path) == []


def test_case25_time_step_10_says_what_is_wrong(tmp_path, capsys, no_search):
    """h = 10 s: the damping alone is stable (its ratio is 0.4, below 2), the
    adaptation is not; the old message said "reaches 0.409 (must stay below
    2)". Checked before the search."""
    out = tmp_path / "x.yaml"
    argv = ["design-excitation", "--robot", "baxter", "--out", out]
    code, err = main([*argv, "--time-step", "10"], capsys)
    assert code == 2
    line = one_line(err)
    assert "--time-step 10" in line, line
    assert "must stay below 2" not in line, line
    assert "adaptation step ratio" in line and "lower the time step" in line, line
    assert not out.exists()


def test_unstable_damping_message_still_says_below_2():
    """The other cause keeps its message: a damping step ratio above 2."""
    import dataclasses

    from drakeft import stability
    from drakeft.robots import load_robot

    model = load_robot("baxter")
    h = 5e-4
    gains = stability.default_gains(model, h)
    gains = dataclasses.replace(gains, K1=[20 * k for k in gains.K1])
    rest = model.q_ready[None, :]
    zero = np.zeros_like(rest)
    with pytest.raises(ValueError, match=r"reaches .* \(must stay below 2"):
        stability.stable_adaptation_gain(model, gains, h, rest, zero, zero)


# ------------------------------------------------------------------------------
# Case 5: --html
# ------------------------------------------------------------------------------


def _run(tmp_path, *extra, duration="0.05"):
    return drakeft_cmd(
        "run", KINEMATIC, "--duration", duration, "--out", tmp_path / "out", *extra
    )


def test_case5_html_keeps_an_existing_file_before_the_simulation(tmp_path):
    mine = user_file(tmp_path, "mine.html")
    proc = _run(tmp_path, "--html", mine)
    assert proc.returncode == 2, proc.stderr
    line = one_line(proc.stderr)
    assert "--html" in line and "mine.html" in line and "--force" in line, line
    assert mine.read_text() == USER_TEXT
    # checked before the run: nothing was written
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.html"]


@pytest.mark.parametrize(
    "where, expected",
    [
        ("folder", "is a folder"),
        ("under_a_file", "is a file, not a folder"),
        ("/proc/drakeft.html", "/proc is not a place for results"),
    ],
)
def test_case5_bad_html_is_one_line_before_the_simulation(tmp_path, where, expected):
    mine = user_file(tmp_path, "notes.txt")
    if where == "folder":
        html = tmp_path / "DIR"
        user_file(html, "inside.txt")
    elif where == "under_a_file":
        html = mine / "x.html"
    else:
        html = Path(where)
    proc = _run(tmp_path, "--html", html)
    assert proc.returncode == 2, proc.stderr
    line = one_line(proc.stderr)
    assert "--html" in line and expected in line, line
    assert mine.read_text() == USER_TEXT
    names = sorted(p.name for p in tmp_path.iterdir())
    assert "out" not in names and partials(tmp_path) == [], names
    if where == "folder":
        assert sorted(p.name for p in html.iterdir()) == ["inside.txt"]


def test_case5_html_naming_the_out_folder_is_one_line(tmp_path):
    proc = _run(tmp_path, "--html", tmp_path / "out")
    assert proc.returncode == 2, proc.stderr
    assert "is the --out folder" in one_line(proc.stderr)
    assert list(tmp_path.iterdir()) == []


def test_html_force_replaces_and_leaves_no_partial(tmp_path):
    mine = user_file(tmp_path, "mine.html")
    proc = _run(tmp_path, "--html", mine, "--force")
    assert proc.returncode == 0, proc.stderr
    text = mine.read_text()
    assert len(text) > 100_000 and "<script" in text[:5000].lower()
    assert partials(tmp_path) == []


def test_case5_html_inside_out_is_listed_in_the_manifest(tmp_path):
    """A replay written into --out belongs to the output folder: its manifest
    lists it, so the next run may replace the folder."""
    out = tmp_path / "out"
    proc = _run(tmp_path, "--html", out / "replay.html")
    assert proc.returncode == 0, proc.stderr
    assert (out / "replay.html").stat().st_size > 100_000
    import json

    assert "replay.html" in json.loads((out / MANIFEST).read_text())["files"]
    again = _run(tmp_path)
    assert again.returncode == 0, again.stderr


def test_case5_reproduce_checks_html_before_any_work(tmp_path, capsys, monkeypatch):
    import drakeft.experiments.paper as paper

    def work(*args, **kwargs):
        raise AssertionError("reproduce started before checking --html")

    for name in ("reproduce_kinematic", "reproduce_dynamic", "RunPool"):
        monkeypatch.setattr(paper, name, work)
    mine = user_file(tmp_path, "mine.html")
    argv = ["reproduce", "--quick", "--out", tmp_path / "res", "--html", mine]
    code, err = main(argv, capsys)
    assert code == 2
    assert "mine.html" in one_line(err)
    assert mine.read_text() == USER_TEXT
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.html"]


def test_html_sigterm_during_the_run_leaves_nothing(tmp_path):
    html = tmp_path / "new.html"
    proc = start_drakeft(
        "run", KINEMATIC, "--duration", "1000", "--out", tmp_path / "out", "--html",
        html,
    )  # fmt: skip
    start = time.perf_counter()
    while not partials(tmp_path) and time.perf_counter() - start < 120:
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.2)
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------------------
# Case 6: a robot YAML's paths
# ------------------------------------------------------------------------------

LINK = """
  <link name="{name}">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="{mass}"/>
      <inertia {inertia}/>
    </inertial>
  </link>"""
JOINT = """
  <joint name="{name}" type="revolute">
    <parent link="{parent}"/>
    <child link="{child}"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="{axis}"/>
    <limit lower="-2" upper="2.5" effort="40" velocity="3"/>
  </joint>"""
GOOD = 'ixx="0.02" ixy="0.001" ixz="0" iyy="0.03" iyz="0.002" izz="0.02"'


def write_urdf(path: Path, mass2="1.2", inertia2=GOOD, mass1="1.5") -> Path:
    """A 3-joint arm; link2's inertial is given."""
    links = [
        LINK.format(name="base", mass=2.0, inertia=GOOD),
        LINK.format(name="link1", mass=mass1, inertia=GOOD),
        LINK.format(name="link2", mass=mass2, inertia=inertia2),
        LINK.format(name="link3", mass=0.9, inertia=GOOD),
    ]
    joints = [
        JOINT.format(name="j1", parent="base", child="link1", axis="0 0 1"),
        JOINT.format(name="j2", parent="link1", child="link2", axis="0 1 0"),
        JOINT.format(name="j3", parent="link2", child="link3", axis="1 0 0"),
    ]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(
        '<?xml version="1.0"?>\n<robot name="arm">'
        + "".join(links + joints)
        + "\n</robot>\n"
    )
    return path


def _layout(tmp_path):
    """exp/exp.yaml names ../robots/arm.yaml, which names arm.urdf (beside
    it); exp/arm.urdf is another arm of the same name (the wrong one)."""
    real = write_urdf(tmp_path / "robots" / "arm.urdf")
    decoy = write_urdf(tmp_path / "exp" / "arm.urdf", mass1="7.5")
    (tmp_path / "robots" / "arm.yaml").write_text("urdf: arm.urdf\n")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    return real, decoy, elsewhere


def test_case6_urdf_of_a_robot_yaml_is_relative_to_that_yaml(tmp_path, monkeypatch):
    """exp/exp.yaml names robots/arm.yaml, whose urdf: arm.urdf is
    exp/robots/arm.urdf, not the same-named exp/arm.urdf."""
    from drakeft.robots import robot_config

    decoy = write_urdf(tmp_path / "exp" / "arm.urdf", mass1="7.5")
    real = write_urdf(tmp_path / "exp" / "robots" / "arm.urdf")
    (tmp_path / "exp" / "robots" / "arm.yaml").write_text("urdf: arm.urdf\n")
    exp = tmp_path / "exp" / "exp.yaml"
    exp.write_text("experiment: kinematic\nrobot: robots/arm.yaml\n")
    monkeypatch.chdir(tmp_path / "exp")
    _, config = load_config(exp)
    assert config.robot.urdf == str(real.resolve()) != str(decoy.resolve())
    assert robot_config("robots/arm.yaml", exp.parent).urdf == str(real.resolve())


def test_case6_robot_yaml_is_relative_to_the_experiment_yaml(tmp_path, monkeypatch):
    """robot: ../robots/arm.yaml in exp/exp.yaml, loaded from a third folder."""
    real, decoy, elsewhere = _layout(tmp_path)
    exp = tmp_path / "exp" / "exp.yaml"
    exp.write_text("experiment: kinematic\nrobot: ../robots/arm.yaml\n")
    monkeypatch.chdir(elsewhere)
    _, config = load_config(Path("..") / "exp" / "exp.yaml")
    assert config.robot.urdf == str(real.resolve())


def test_case6_run_from_another_folder_uses_the_robot_yamls_urdf(tmp_path):
    """The real command, run from a third folder: exit 0 on the right arm."""
    from drakeft.excitation import design_excitation
    from drakeft.robots import load_robot

    real, decoy, elsewhere = _layout(tmp_path)
    design = design_excitation(
        load_robot(str(tmp_path / "robots" / "arm.yaml")),
        num_random=2,
        num_refine=0,
        num_samples=40,
    )
    design.save(tmp_path / "exp" / "excitation.yaml")
    (tmp_path / "exp" / "exp.yaml").write_text(
        "experiment: dynamic\nrobot: ../robots/arm.yaml\n"
        "excitation_file: excitation.yaml\n"
    )
    # From the experiment's folder (the old code took exp/arm.urdf and exited
    # 0), and from a third one (the old code looked for ../robots/arm.yaml
    # there).
    for cwd in (tmp_path / "exp", elsewhere):
        proc = drakeft_cmd(
            "run", "../exp/exp.yaml", "--duration", "0.05", "--out", "out", cwd=cwd
        )
        assert proc.returncode == 0, proc.stderr
        written = yaml.safe_load((cwd / "out" / "config.yaml").read_text())
        assert written["robot"]["urdf"] == str(real.resolve()), cwd


def test_registered_robot_names_keep_working(tmp_path, monkeypatch):
    from drakeft.robots import robot_config

    (tmp_path / "named.yaml").write_text("robot: baxter\n")
    monkeypatch.chdir(tmp_path)
    assert robot_config("named.yaml").name == "baxter"
    exp = tmp_path / "exp.yaml"
    exp.write_text("experiment: kinematic\nrobot: baxter\n")
    assert load_config(exp)[1].robot.name == "baxter"


# ------------------------------------------------------------------------------
# Case 11: non-physical URDF inertias
# ------------------------------------------------------------------------------

BAD_INERTIALS = {
    "negative_mass": (dict(mass2="-1"), "negative mass -1 kg"),
    "zero_mass_with_inertia": (dict(mass2="0"), "zero mass with a non-zero inertia"),
    "triangle": (
        dict(inertia2='ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.05"'),
        "triangle inequality",
    ),
    "not_psd": (
        dict(inertia2='ixx="0.01" ixy="0.5" ixz="0" iyy="0.01" iyz="0" izz="0.01"'),
        "not positive semidefinite",
    ),
    "negative_moment": (
        dict(inertia2='ixx="-0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"'),
        "not positive semidefinite",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD_INERTIALS))
def test_case11_model_refuses_a_non_physical_link(tmp_path, capsys, case):
    kwargs, expected = BAD_INERTIALS[case]
    urdf = write_urdf(tmp_path / "bad.urdf", **kwargs)
    code, err = main(["model", "--robot", urdf], capsys)
    assert code == 2
    line = one_line(err)
    assert "link2" in line and expected in line and "bad.urdf" in line, line


@pytest.mark.parametrize("command", ["design-excitation", "identify", "run"])
def test_case11_every_command_refuses_it(tmp_path, capsys, command):
    urdf = write_urdf(tmp_path / "negmass.urdf", mass2="-1")
    if command == "design-excitation":
        argv = [command, "--robot", urdf, "--out", tmp_path / "x.yaml"]
    elif command == "identify":
        log = tmp_path / "log.csv"
        log.write_text("t,q_j1\n0,0\n")
        argv = [command, log, "--robot", urdf, "--out", tmp_path / "id"]
    else:
        exp = tmp_path / "exp.yaml"
        exp.write_text("experiment: dynamic\nrobot: negmass.urdf\n")
        argv = [command, exp, "--out", tmp_path / "out"]
    code, err = main(argv, capsys)
    assert code == 2
    line = one_line(err)
    assert "link2" in line and "negative mass" in line, line


def test_physical_and_massless_links_still_load(tmp_path):
    from drakeft.robots import load_robot

    massless = 'ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"'
    dut = load_robot(str(write_urdf(tmp_path / "m.urdf", "0", massless)))
    np.testing.assert_allclose(dut.phi[::10], [1.5, 0.0, 0.9])
    assert not any("inertia" in w for w in dut.parser_warnings)


# ------------------------------------------------------------------------------
# Case 16: invalid YAML in a robot YAML or an experiment config
# ------------------------------------------------------------------------------

INVALID = {
    "parser": ("urdf: [arm.urdf\nbase: x\n", "line 2"),
    "scanner": ("urdf: a: b\n", "line 1"),
}


@pytest.mark.parametrize("kind", sorted(INVALID))
@pytest.mark.parametrize("command", ["model", "design-excitation", "identify", "run"])
def test_case16_invalid_robot_yaml_is_one_line(tmp_path, capsys, command, kind):
    text, where = INVALID[kind]
    robot = tmp_path / "my_robot.yaml"
    robot.write_text(text)
    if command == "model":
        argv = [command, "--robot", robot]
    elif command == "design-excitation":
        argv = [command, "--robot", robot, "--out", tmp_path / "x.yaml"]
    elif command == "identify":
        log = tmp_path / "log.csv"
        log.write_text("t,q_j1\n0,0\n")
        argv = [command, log, "--robot", robot, "--out", tmp_path / "id"]
    else:
        exp = tmp_path / "exp.yaml"
        exp.write_text("experiment: dynamic\nrobot: my_robot.yaml\n")
        argv = [command, exp, "--out", tmp_path / "out"]
    code, err = main(argv, capsys)
    assert code == 2
    line = one_line(err)
    assert "my_robot.yaml" in line and "not valid YAML" in line and where in line
    assert not (tmp_path / "out").exists() and not (tmp_path / "x.yaml").exists()


def test_case16_invalid_experiment_yaml_is_one_line(tmp_path):
    exp = tmp_path / "exp.yaml"
    exp.write_text("experiment: dynamic\nrobot: {name: baxter\nduration: 1\n")
    proc = drakeft_cmd("run", exp, "--out", tmp_path / "out")
    assert proc.returncode == 2
    line = one_line(proc.stderr)
    assert "exp.yaml" in line and "not valid YAML" in line and "line 3" in line


@pytest.mark.parametrize(
    "name, text, expected",
    [
        ("r.yaml", "robot: 5\n", "robot: expected a name"),
        ("r.yaml", "lock: 5\n", "lock must map joint names to numbers"),
        ("r.yaml", "lock: {j1: abc}\n", "lock must map joint names to numbers"),
        ("e.urdf", ("effort", 'effort="40"', 'effort="abc"'), "e.urdf"),
        ("e.urdf", ("origin", 'xyz="0 0 0.2"', 'xyz="0 0.2"'), "e.urdf"),
    ],
)
def test_other_bad_robot_files_are_one_line(tmp_path, capsys, name, text, expected):
    path = tmp_path / name
    if isinstance(text, tuple):
        good = write_urdf(tmp_path / "good.urdf").read_text()
        path.write_text(good.replace(text[1], text[2], 1))
    else:
        path.write_text(text)
    code, err = main(["model", "--robot", path], capsys)
    assert code == 2
    line = one_line(err)
    assert name in line and expected in line, line


def test_stale_partial_file_of_a_killed_run_is_removed_by_the_next_write(tmp_path):
    """A SIGKILLed run leaves its .NAME.partial-PID@HOST-XXXX file; the next
    atomic write of NAME removes it if PID is gone, and nothing else: not a live
    owner's, not a user's look-alike."""
    import socket

    from drakeft.io import atomic_output_file

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    host = socket.gethostname()
    out = tmp_path / "exc.yaml"
    stale = tmp_path / f".exc.yaml.partial-{dead.pid}@{host}-abc123"
    live = tmp_path / f".exc.yaml.partial-{os.getpid()}@{host}-def456"
    lookalike = tmp_path / ".exc.yaml.partial-mine"
    other = tmp_path / f".other.yaml.partial-{dead.pid}@{host}-abc123"
    for p in (stale, live, lookalike, other):
        p.write_text(USER_TEXT)
    with atomic_output_file(out) as tmp:
        tmp.write_text("x")
    assert out.read_text() == "x"
    assert not stale.exists()
    for p in (live, lookalike, other):
        assert p.read_text() == USER_TEXT, p


# ------------------------------------------------------------------------------
# An output never replaces, and a replaced folder never holds, an input of the
# command: not even with --force (found by an independent check of issue 18)
# ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def small_log(tmp_path_factory):
    from drakeft.identification.synthetic import SyntheticConfig, simulate_log
    from drakeft.logs import write_npz

    path = tmp_path_factory.mktemp("log") / "log.npz"
    write_npz(simulate_log("baxter", SyntheticConfig(duration=3.0)).log, path)
    return path


def test_identify_force_never_deletes_the_log_it_reads(tmp_path, capsys, small_log):
    folder = tmp_path / "logdir"
    folder.mkdir()
    log = folder / "log.npz"
    log.write_bytes(small_log.read_bytes())
    notes = user_file(folder, "notes.txt")
    argv = ["identify", log, "--robot", "baxter", "--out", folder, "--method", "batch"]
    code, err = main([*argv, "--force"], capsys)
    assert code == 2
    line = one_line(err)
    assert "log.npz" in line and "input" in line, line
    assert log.read_bytes() == small_log.read_bytes()
    assert notes.read_text() == USER_TEXT


def test_a_drakeft_folder_holding_the_log_is_not_replaced_by_its_identification(
    tmp_path, capsys, small_log
):
    """A drakeft-written folder (drakeft drive's DIR/log.npz) may be replaced
    without --force, but not by a command that reads a file inside it."""
    from drakeft.io import write_manifest

    folder = tmp_path / "drive"
    folder.mkdir()
    log = folder / "log.npz"
    log.write_bytes(small_log.read_bytes())
    write_manifest(folder, command="drive")
    code, err = main(
        ["identify", log, "--robot", "baxter", "--out", folder, "--method", "batch"],
        capsys,
    )
    assert code == 2
    assert "input" in one_line(err)
    assert log.read_bytes() == small_log.read_bytes()


def test_run_force_never_deletes_its_config_nor_overwrites_it_with_html(tmp_path):
    folder = tmp_path / "cfgdir"
    folder.mkdir()
    config = folder / "kin.yaml"
    config.write_text(Path(KINEMATIC).read_text())
    text = config.read_text()
    for extra in (
        ["--out", folder, "--force"],
        ["--out", tmp_path / "r", "--html", config, "--force"],
    ):
        proc = drakeft_cmd("run", config, "--duration", "0.05", *extra)
        assert proc.returncode == 2, proc.stderr
        assert "input" in one_line(proc.stderr)
        assert config.read_text() == text
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cfgdir"]


def test_design_excitation_force_never_overwrites_its_robot_yaml(
    tmp_path, capsys, no_search
):
    robot = tmp_path / "robot.yaml"
    robot.write_text(f"urdf: {ROOT / 'models' / 'baxter_left_arm.urdf'}\n")
    text = robot.read_text()
    code, err = main(
        ["design-excitation", "--robot", robot, "--out", robot, "--force"], capsys
    )
    assert code == 2
    assert "input" in one_line(err)
    assert robot.read_text() == text
