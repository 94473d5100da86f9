"""Tests of ``drakeft benchmark`` (drakeft.campaigns): grid validation, a tiny grid
on a LocalCluster, resume after a kill, and the same grid on an external
dask-scheduler with two dask-worker processes."""

import csv
import math
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("distributed")

from drakeft.campaigns import cell as cell_module
from drakeft.campaigns.config import (
    expand_cells,
    parse_benchmark,
)
from drakeft.campaigns.runner import COLUMNS, read_results
from drakeft.cli import main

REQUIRED = [
    "robot",
    "estimator",
    "sensors",
    "seed",
    "final_rel_error",
    "time_to_rel_error_1pct",
    "torque_rmse_validation",
    "batch_ls_rel_error",
    "update_cost_us",
    "wall_time_s",
    "diverged",
    "error",
]
#: Columns that depend on the machine's speed, not on the computation.
TIMING = {"update_cost_us", "wall_time_s", "cpu_time_s"}

TINY = """\
robots: [baxter]
estimators:
  rls: {kind: rls, forgetting: 0.5}
  drem: {kind: drem, gain: 50.0}
sensors:
  clean: {}
  noisy: {torque_noise_sigma: 0.05}
seeds: [3]
duration: 0.4
"""


def _grid(tmp_path, text, name="bench.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _deterministic(rows):
    """The rows without the timing columns (NaN as a string: NaN != NaN)."""

    def value(v):
        return "nan" if isinstance(v, float) and math.isnan(v) else v

    return {
        r["cell"]: {k: value(v) for k, v in r.items() if k not in TIMING} for r in rows
    }


@pytest.mark.parametrize(
    "edit, message",
    [
        (("kind: drem", "kind: kalman"), "unknown estimator kind 'kalman'"),
        (("[baxter]", "[baxterr]"), "unknown robot 'baxterr'"),
        (("seeds: [3]", "seeds: [3]\nwarmup: 1"), "unknown key 'warmup'"),
        (("gain: 50.0", "gian: 50.0"), "unknown field 'gian'"),
        (("torque_noise_sigma", "torque_sigma"), "unknown field 'torque_sigma'"),
        (("forgetting: 0.5", "forgetting: -0.5"), "forgetting must be finite"),
        (("duration: 0.4", "duration: -1"), "duration must be finite and > 0"),
        (("seeds: [3]", "seeds: [3, 3]"), "seeds has duplicates"),
    ],
)
def test_bad_grids_fail_before_anything_runs(tmp_path, capsys, edit, message):
    bench = _grid(tmp_path, TINY.replace(*edit))
    out = tmp_path / "out"
    code = main(["benchmark", str(bench), "--out", str(out), "--workers", "1"])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and err.count("\n") == 1, err
    assert not out.exists()


def test_unreachable_scheduler_is_one_line(tmp_path, capsys):
    bench = _grid(tmp_path, TINY)
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    code = main(
        [
            "benchmark",
            str(bench),
            "--out",
            str(tmp_path / "out"),
            "--scheduler",
            f"tcp://127.0.0.1:{port}",
        ]
    )
    err = capsys.readouterr().err
    assert code == 1
    assert "cannot reach the Dask scheduler" in err and err.count("\n") == 1, err


def test_settling_time():
    t = np.arange(6.0)
    e = np.array([1.0, 0.5, 0.005, 0.02, 0.009, 0.001])
    assert cell_module.settling_time(t, e, 0.01) == 4.0
    assert cell_module.settling_time(t, e, 2.0) == 0.0
    assert math.isnan(cell_module.settling_time(t, e, 1e-4))


def test_a_cell_that_raises_is_recorded_with_its_reason(monkeypatch):
    config = parse_benchmark(
        {
            "robots": ["baxter"],
            "estimators": {"rls": {"kind": "rls"}},
            "sensors": {"clean": {}},
            "seeds": 1,
            "duration": 0.1,
        }
    )
    (dut,) = expand_cells(config)

    def boom(cell):
        raise RuntimeError("solver blew up")

    monkeypatch.setattr(cell_module, "_simulate", boom)
    row, curve = cell_module.run_cell(dut)
    assert curve is None
    assert row["error"].startswith("RuntimeError: solver blew up")
    assert math.isnan(row["final_rel_error"]) and not row["diverged"]


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    """The tiny grid on a 2-worker LocalCluster."""
    tmp = tmp_path_factory.mktemp("bench")
    bench = _grid(tmp, TINY)
    out = tmp / "out"
    code = main(["benchmark", str(bench), "--out", str(out), "--workers", "2"])
    assert code == 0
    return bench, out


def test_tiny_grid_on_a_local_cluster(local_run):
    _, out = local_run
    with (out / "results.csv").open() as f:
        header = next(csv.reader(f))
    assert header == list(COLUMNS) and set(REQUIRED) <= set(header)
    rows = read_results(out / "results.csv")
    assert len(rows) == 4 and not any(r["error"] for r in rows)
    by = {(r["estimator"], r["sensors"]): r for r in rows}
    # Clean data: the batch LS of the run is exact up to the conditioning of
    # 0.4 s of excitation (1e-9 after 1 s); noise moves it off.
    clean = by["rls", "clean"]["batch_ls_rel_error"]
    assert clean < 1e-3
    assert by["rls", "noisy"]["batch_ls_rel_error"] > 10 * clean
    # The same data (one seed) for every estimator of a sensor setting.
    assert by["drem", "noisy"]["batch_ls_rel_error"] == pytest.approx(
        by["rls", "noisy"]["batch_ls_rel_error"], rel=1e-9
    )
    for r in rows:
        assert 0 < r["final_rel_error"] < 1.5 and r["update_cost_us"] > 0
        assert (out / "curves").is_dir()
    report = (out / "report.md").read_text()
    assert "## Finite time under noise" in report
    assert "box_final_error.png" in report and (out / "convergence.png").is_file()
    pytest.importorskip("pyarrow")
    import pyarrow.parquet as pq

    assert pq.read_table(out / "results.parquet").num_rows == 4


def test_resume_runs_only_the_missing_cells(local_run, tmp_path):
    bench, out = local_run
    rows = read_results(out / "results.csv")
    # A "killed" campaign: two finished rows and a torn third line.
    killed = tmp_path / "killed"
    killed.mkdir()
    lines = (out / "results.csv").read_text().splitlines(keepends=True)
    (killed / "results.csv").write_text("".join(lines[:3]) + lines[3][:40])
    code = main(
        ["benchmark", str(bench), "--out", str(killed), "--resume", "--workers", "1"]
    )
    assert code == 0
    resumed = read_results(killed / "results.csv")
    assert len(resumed) == 4
    assert _deterministic(resumed) == _deterministic(rows)
    # Nothing left to do: a second resume submits nothing and keeps the rows.
    t0 = time.perf_counter()
    assert main(["benchmark", str(bench), "--out", str(killed), "--resume"]) == 0
    assert time.perf_counter() - t0 < 30
    assert _deterministic(read_results(killed / "results.csv")) == _deterministic(
        resumed
    )
    # Without --resume an existing results.csv is not overwritten.
    assert main(["benchmark", str(bench), "--out", str(killed)]) == 2


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_external_scheduler_gives_identical_rows(local_run, tmp_path):
    bench, out = local_run
    dask = Path(sys.executable).parent / "dask"
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [
        subprocess.Popen(
            [
                str(dask),
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                str(port),
                "--no-dashboard",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    ]
    try:
        time.sleep(3)
        for _ in range(2):
            procs.append(
                subprocess.Popen(
                    [str(dask), "worker", address, "--nthreads", "1", "--no-dashboard"],
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                )
            )
        time.sleep(3)
        remote = tmp_path / "remote"
        code = main(
            ["benchmark", str(bench), "--out", str(remote), "--scheduler", address]
        )
        assert code == 0
    finally:
        for p in reversed(procs):  # only the processes this test started
            p.terminate()
        for p in procs:
            p.wait(timeout=30)
    local = read_results(out / "results.csv")
    assert _deterministic(read_results(remote / "results.csv")) == _deterministic(local)
