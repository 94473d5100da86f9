"""Issue 18, logs read by `drakeft identify`: strict parsing, one-line errors.

Each test drives the real CLI in-process (drakeft.cli.main) on a small synthetic
Baxter log (3 s at ~1 kHz) damaged one way; the case numbers are the issue's.
"""

import json
import warnings

import numpy as np
import pytest

import drakeft
from drakeft.cli import main
from drakeft.identification import IdentificationModel
from drakeft.identification.synthetic import SyntheticConfig, simulate_log
from drakeft.logs import JointLog, LogError, write_csv

ROBOT = "baxter"
#: Held-out RMSE bound of a clean 3-s log (the clean fit gives ~0.07 N m).
GOOD_RMSE = 0.2


@pytest.fixture(scope="module")
def model():
    return IdentificationModel(ROBOT)


@pytest.fixture(scope="module")
def log(model):
    return simulate_log(ROBOT, SyntheticConfig(duration=3.0), model=model).log


def _run(capsys, tmp_path, path, *extra):
    """(exit code, stderr, identification.json or None) of identify --method batch."""
    out = tmp_path / "out"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        code = main(["identify", str(path), "--robot", ROBOT, "--out", str(out),
                     "--method", "batch", *extra])  # fmt: skip
    err = capsys.readouterr().err
    runtime = [w for w in caught if issubclass(w.category, RuntimeWarning)]
    assert not runtime, [str(w.message) for w in runtime]
    assert "Traceback" not in err
    data = None
    if code == 0:
        data = json.loads((out / "identification.json").read_text())
    else:
        assert not out.exists()
    return code, err, data


def _error(capsys, tmp_path, path, *extra) -> str:
    """The one stderr line of a refused identify (exit 2), naming the file."""
    code, err, _ = _run(capsys, tmp_path, path, *extra)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


def _rmse(data) -> float:
    return data["methods"]["batch"]["validation"]["torque_rmse_overall"]


def _npz(tmp_path, log, name="log.npz", **change):
    data = dict(t=log.t, q=log.q, v=log.v, tau=log.tau,
                joint_names=np.array(log.joint_names))  # fmt: skip
    data.update(change)
    path = tmp_path / name
    np.savez(path, **data)
    return path


# ---- 10: CSV rows with extra cells are removed and counted, not read shifted ---


def test_10_csv_rows_with_extra_cells_are_removed_and_counted(capsys, tmp_path, log):
    write_csv(log, tmp_path / "clean.csv")
    lines = (tmp_path / "clean.csv").read_text().splitlines()
    damaged = 0
    for k in range(5, len(lines), 20):  # a decimal comma in 5 % of the rows
        cells = lines[k].split(",")
        if "." in cells[1]:
            cells[1] = cells[1].replace(".", ",", 1)
            lines[k] = ",".join(cells)
            damaged += 1
    assert damaged > 100
    path = tmp_path / "comma.csv"
    path.write_text("\n".join(lines) + "\n")
    code, err, data = _run(capsys, tmp_path, path)
    assert code == 0, err
    assert data["removed_rows"] == damaged
    assert any("cell count differs" in s for s in data["log"]["issues"])
    assert f"removed {damaged} of {log.num_samples} rows" in err
    assert _rmse(data) < GOOD_RMSE


# ---- 12: one finite out-of-range sample is removed and counted -----------------


@pytest.mark.parametrize(
    "key, value", [("q", 1e6), ("v", 1e3), ("tau", 1e4), ("q", -4.0)]
)
def test_12_out_of_range_sample_is_removed_and_counted(
    capsys, tmp_path, log, key, value
):
    a = getattr(log, key).copy()
    a[1500, 0] = value  # left_s0: q in [-1.70, 1.70], v limit 1.5, effort 50
    path = _npz(tmp_path, log, **{key: a})
    code, err, data = _run(capsys, tmp_path, path)
    assert code == 0, err
    assert data["removed_rows"] == 1
    (issue,) = data["log"]["issues"]
    assert f"out of range in {key}" in issue and "left_s0" in issue
    assert "removed 1 of" in err
    assert _rmse(data) < GOOD_RMSE
    assert _rmse(data) < data["nominal_validation"]["torque_rmse_overall"] / 5


def test_12_a_log_mostly_out_of_range_is_refused(capsys, tmp_path, log):
    path = _npz(tmp_path, log, q=np.degrees(log.q), v=np.degrees(log.v))
    line = _error(capsys, tmp_path, path)
    assert str(path) in line and "of the rows are out of the robot's range" in line
    assert "degrees" in line


# ---- 13: complex data is refused ----------------------------------------------


def test_13_complex_npz_is_refused(capsys, tmp_path, log):
    path = _npz(tmp_path, log, q=log.q + 1e-3j)
    line = _error(capsys, tmp_path, path)
    assert str(path) in line and "'q'" in line and "complex" in line


# ---- 14: empty, truncated, corrupt NPZ ------------------------------------------


@pytest.mark.parametrize("damage", ["empty", "truncated", "corrupt"])
def test_14_empty_truncated_corrupt_npz(capsys, tmp_path, log, damage):
    raw = _npz(tmp_path, log, name="clean.npz").read_bytes()
    if damage == "empty":
        raw = b""
    elif damage == "truncated":
        raw = raw[: len(raw) // 2]
    else:  # the zip directory intact, data of the q member overwritten
        raw = bytearray(raw)
        k = raw.index(b"q.npy")
        raw[k + 300 : k + 2300] = bytes(2000)
        raw = bytes(raw)
    path = tmp_path / f"{damage}.npz"
    path.write_bytes(raw)
    line = _error(capsys, tmp_path, path)
    assert str(path) in line
    want = {"empty": "empty file", "truncated": "truncated", "corrupt": "key 'q'"}
    assert want[damage] in line


# ---- 15: a CSV cell over the csv module's limit --------------------------------


def test_15_over_long_csv_cell(capsys, tmp_path, log):
    write_csv(log, tmp_path / "clean.csv")
    lines = (tmp_path / "clean.csv").read_text().splitlines()
    lines[10] = "1" * 200_000 + lines[10]
    path = tmp_path / "long.csv"
    path.write_text("\n".join(lines) + "\n")
    line = _error(capsys, tmp_path, path)
    assert str(path) in line and "line 11" in line and "longer than" in line


# ---- 16: invalid YAML in a --columns map ---------------------------------------


def test_16_invalid_yaml_column_map(capsys, tmp_path, log):
    write_csv(log, tmp_path / "log.csv")
    mapping = tmp_path / "map.yaml"
    mapping.write_text("t: [stamp\nq: {a\n")
    line = _error(capsys, tmp_path, tmp_path / "log.csv", "--columns", str(mapping))
    assert str(mapping) in line and "invalid YAML" in line
    mapping.write_text("t: t\nq: q_left_s0\ntau: [tau_left_s0]\n")  # not a list
    line = _error(capsys, tmp_path, tmp_path / "log.csv", "--columns", str(mapping))
    assert str(mapping) in line and "'q' must be a list" in line


# ---- 21: tau = 1e300 ------------------------------------------------------------


def test_21_huge_torques_are_removed_by_the_effort_bound(capsys, tmp_path, log):
    tau = log.tau.copy()
    tau[[700, 701, 1800], 1] = 1e300
    path = _npz(tmp_path, log, tau=tau)
    code, err, data = _run(capsys, tmp_path, path)  # no RuntimeWarning either
    assert code == 0, err
    assert data["removed_rows"] == 3
    assert "out of range in tau" in data["log"]["issues"][0]
    assert _rmse(data) < GOOD_RMSE


def test_21_huge_torques_without_effort_limits_are_one_line(monkeypatch, model, log):
    monkeypatch.setattr(model.robot, "effort_limit", np.full(7, np.inf))
    tau = log.tau.copy()
    tau[700, 1] = 1e300
    bad = JointLog(t=log.t, q=log.q, v=log.v, tau=tau, joint_names=log.joint_names)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        with pytest.raises(LogError, match=r"tau of left_s1 is 1e\+300 .*too large"):
            drakeft.identify(bad, ROBOT, model=model, methods="batch")


# ---- 22: one stamp in the future -------------------------------------------------


def test_22_one_future_stamp_removes_only_its_row(capsys, tmp_path, log):
    t = log.t.copy()
    t[1000] += 100.0
    path = _npz(tmp_path, log, t=t)
    code, err, data = _run(capsys, tmp_path, path)
    assert code == 0, err
    assert data["removed_rows"] == 1
    (issue,) = data["log"]["issues"]
    assert "jumps ahead" in issue and "t[1000]" in issue
    assert "removed 1 of" in err and "jumps ahead" in err
    assert _rmse(data) < GOOD_RMSE


def test_22_a_future_last_stamp_is_named(capsys, tmp_path, log):
    t = log.t.copy()
    t[-1] += 1000.0
    path = _npz(tmp_path, log, t=t)
    line = _error(capsys, tmp_path, path)
    assert str(path) in line
    assert "the stamps jump by 1000 s" in line and "is one stamp wrong?" in line


# ---- 23: messages that name the file and the key --------------------------------


def test_23_non_utf8_csv_names_the_file(capsys, tmp_path, log):
    write_csv(log, tmp_path / "clean.csv")
    raw = (tmp_path / "clean.csv").read_bytes()
    k = raw.index(b"\n", 1000)
    path = tmp_path / "latin.csv"
    path.write_bytes(raw[:k] + b"\xff" + raw[k:])
    line = _error(capsys, tmp_path, path)
    assert str(path) in line and "not UTF-8" in line and "0xff" in line


def test_23_object_array_names_the_file_and_key(capsys, tmp_path, log):
    names = np.array(list(log.joint_names), dtype=object)
    path = _npz(tmp_path, log, joint_names=names)
    line = _error(capsys, tmp_path, path)
    assert str(path) in line and "'joint_names'" in line and "object" in line


def test_23_text_renamed_npz(capsys, tmp_path, log):
    write_csv(log, tmp_path / "log.csv")
    path = tmp_path / "log.npz"
    path.write_bytes((tmp_path / "log.csv").read_bytes())
    line = _error(capsys, tmp_path, path)
    assert str(path) in line and "not an NPZ archive" in line
    assert "pickle" not in line


# ---- 24: a UTF-8 CSV with a byte-order mark -------------------------------------


def test_24_csv_with_byte_order_mark_is_read(capsys, tmp_path, log):
    write_csv(log, tmp_path / "clean.csv")
    path = tmp_path / "bom.csv"
    path.write_bytes(b"\xef\xbb\xbf" + (tmp_path / "clean.csv").read_bytes())
    code, err, data = _run(capsys, tmp_path, path)
    assert code == 0, err
    assert data["removed_rows"] == 0 and data["log"]["samples"] == log.num_samples


# ---- 27: stamps in nanoseconds / microseconds -----------------------------------


@pytest.mark.parametrize("unit, scale", [("nanoseconds", 1e9), ("microseconds", 1e6)])
def test_27_stamps_not_in_seconds_are_named(capsys, tmp_path, log, unit, scale):
    path = _npz(tmp_path, log, t=np.round(log.t * scale))
    line = _error(capsys, tmp_path, path)
    assert str(path) in line and f"the stamps look like {unit}, not seconds" in line
    assert "too little excitation" not in line


def test_22_kept_stamps_are_the_first_longest_increasing_run():
    """clean_rows against a brute force over every subset of 9 stamps."""
    from itertools import combinations

    from drakeft.logs import clean_rows

    rng = np.random.default_rng(3)
    for _ in range(40):
        t = rng.integers(0, 6, 9).astype(float)
        expected = None
        for size in range(9, 0, -1):  # combinations come in lexicographic order
            for rows in combinations(range(9), size):
                if np.all(np.diff(t[list(rows)]) > 0):
                    expected = t[list(rows)]
                    break
            if expected is not None:
                break
        if expected.size < 2:
            continue
        dut = clean_rows(t, np.zeros((9, 1)), np.zeros((9, 1)))
        np.testing.assert_array_equal(dut.t, expected)
        assert dut.removed_rows == 9 - expected.size
