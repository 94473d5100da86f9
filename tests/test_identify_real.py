"""Issue 21: identification from real logs (logs as they come, smoothing chosen
from the data, validation on other logs, the identified model as a robot).

The CLI is driven in-process (drakeft.cli.main) on short synthetic logs
(drakeft.identification.synthetic), so that the same file runs against older
commits: on those, the new flags and outputs are missing and the tests fail.
"""

import json
import warnings

import numpy as np
import pytest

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
