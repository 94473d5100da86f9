"""drakeft.logs: JointLog, readers and writers, row cleaning."""

import numpy as np
import pytest

from drakeft.logs import (
    JointLog,
    LogError,
    clean_rows,
    read_log,
    write_bag,
    write_csv,
    write_npz,
)

NAMES = ("j1", "j2", "j3")


def _log(k=200, seed=0, velocity=True) -> JointLog:
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.0007, 0.009, k)) + 1.7e9 / 1e3  # jittery stamps
    q = rng.standard_normal((k, 3))
    return JointLog(
        t=t,
        q=q,
        v=rng.standard_normal((k, 3)) if velocity else None,
        tau=rng.standard_normal((k, 3)),
        joint_names=NAMES,
    )


def _assert_same(a: JointLog, b: JointLog, atol=0.0):
    np.testing.assert_allclose(a.t, b.t, rtol=0, atol=max(atol, 0.0))
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.tau, b.tau)
    if a.v is None:
        assert b.v is None
    else:
        np.testing.assert_array_equal(a.v, b.v)
    assert a.joint_names == b.joint_names


@pytest.mark.parametrize("velocity", [True, False])
def test_npz_and_csv_round_trip(tmp_path, velocity):
    log = _log(velocity=velocity)
    write_npz(log, tmp_path / "a.npz")
    write_csv(log, tmp_path / "a.csv")
    for name in ("a.npz", "a.csv"):
        dut = read_log(tmp_path / name)
        _assert_same(log, dut)
        assert dut.removed_rows == 0 and dut.issues == ()


@pytest.mark.parametrize("storage", ["sqlite3", "mcap", "ros1"])
def test_bag_round_trip(tmp_path, storage):
    log = _log()
    path = tmp_path / ("a.bag" if storage == "ros1" else "bag")
    write_bag(log, path, storage=storage)
    dut = read_log(path)
    # stamps are integer nanoseconds in a bag
    _assert_same(log, dut, atol=1e-9 * max(1.0, log.t.max()) * 1e-3 + 1e-9)
    assert dut.removed_rows == 0


def test_bag_file_inside_ros2_folder_and_joint_order(tmp_path):
    log = _log()
    write_bag(log, tmp_path / "bag", storage="mcap")
    (mcap,) = (tmp_path / "bag").glob("*.mcap")
    dut = read_log(mcap, joint_names=("j3", "j1"))
    assert dut.joint_names == ("j3", "j1")
    np.testing.assert_array_equal(dut.q, log.q[:, [2, 0]])


def test_clean_rows_counts_every_removed_row():
    t = np.array([0.0, 0.001, 0.001, 0.0005, 0.003, 0.004, 0.005])
    q = np.arange(21.0).reshape(7, 3)
    tau = q.copy()
    tau[4, 1] = np.nan
    dut = clean_rows(t, q, tau, joint_names=NAMES)
    # row 2 duplicates t = 0.001, row 3 goes back, row 4 has NaN
    np.testing.assert_array_equal(dut.t, [0.0, 0.001, 0.004, 0.005])
    np.testing.assert_array_equal(dut.q[:, 0], [0, 3, 15, 18])
    assert dut.removed_rows == 3
    text = " ".join(dut.issues)
    assert "1 rows with NaN" in text and "(in tau)" in text
    assert "1 rows with a duplicate" in text
    assert "1 rows whose time stamp goes backwards" in text


def test_csv_bad_cells_and_mapping(tmp_path):
    path = tmp_path / "raw.csv"
    path.write_text(
        "stamp_ns,p_a,p_b,e_a,e_b,extra\n"
        "0,1,2,3,4,x\n"
        "1000000,1,2,,4,x\n"  # empty cell: removed and counted
        "2000000,1,2,3,4,x\n"
        "3000000,1,2,3,4\n"  # a cell short: removed and counted, never shifted
    )
    mapping = tmp_path / "map.yaml"
    mapping.write_text(
        "t: stamp_ns\ntime_scale: 1.0e-9\njoint_names: [a, b]\n"
        "q: [p_a, p_b]\ntau: [e_a, e_b]\n"
    )
    dut = read_log(path, columns=mapping)
    np.testing.assert_allclose(dut.t, [0.0, 0.002])
    assert dut.joint_names == ("a", "b") and dut.v is None
    assert dut.removed_rows == 2
    assert any("cell count differs" in s and "line 5" in s for s in dut.issues)


def test_bad_inputs_name_the_problem(tmp_path):
    with pytest.raises(LogError, match="no such file"):
        read_log(tmp_path / "missing.npz")
    (tmp_path / "a.txt").write_text("1,2\n")
    with pytest.raises(LogError, match="unknown log format '.txt'"):
        read_log(tmp_path / "a.txt")
    with pytest.raises(LogError, match="unknown log format 'parquet'"):
        read_log(tmp_path / "a.txt", format="parquet")
    (tmp_path / "b.csv").write_text("t,q_a,v_a\n0,1,2\n1,1,2\n")
    with pytest.raises(LogError, match=r"missing columns \['tau_a'\]"):
        read_log(tmp_path / "b.csv")
    np.savez(tmp_path / "c.npz", t=np.arange(3.0), q=np.zeros((3, 2)))
    with pytest.raises(LogError, match=r"missing keys \['tau'\]"):
        read_log(tmp_path / "c.npz")
    log = _log()
    with pytest.raises(LogError, match=r"missing \['k9'\]"):
        log.reorder(("j1", "k9"))


def test_reorder_and_split():
    log = _log(k=101)
    dut = log.reorder(("j2", "j1"))
    np.testing.assert_array_equal(dut.tau, log.tau[:, [1, 0]])
    assert any("j3" in s for s in dut.issues)
    first, last = log.split(0.3)
    assert first.num_samples + last.num_samples == log.num_samples
    assert first.t[-1] < log.t[0] + 0.7 * log.duration <= last.t[0]
    with pytest.raises(LogError, match="validate_fraction"):
        log.split(1.0)


def test_joint_log_rejects_unclean_data():
    with pytest.raises(LogError, match="strictly increasing"):
        JointLog(t=[0.0, 0.0], q=np.zeros((2, 1)), tau=np.zeros((2, 1)))
    with pytest.raises(LogError, match="finite"):
        JointLog(t=[0.0, 1.0], q=[[np.nan], [0.0]], tau=np.zeros((2, 1)))
    with pytest.raises(LogError, match="tau must have shape"):
        JointLog(t=[0.0, 1.0], q=np.zeros((2, 2)), tau=np.zeros((2, 1)))
