"""Issue 18, ``drakeft benchmark``: --out keeps the manifest rules, --resume never
loses or miscounts a row, and every bad input or signal gives one line.

The cases run the real command line: in a subprocess (``python -m drakeft.cli``,
exit codes, messages, signals) or in-process through ``drakeft.cli.main``. The
data-loss cases create a user file first and check that it survives byte for byte.
Cells are real (the tiniest grid: Baxter, RLS, 0.05 s); only the rows of the large
results.csv of case 3 are made up, because that case is about the file.
"""

import csv
import io
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("distributed")

from drakeft.cli import main  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
KINEMATIC = ROOT / "diagrams" / "kinematic_estimation.yaml"
USER_TEXT = b"my thesis draft\n"
#: drakeft.io.MANIFEST (spelled out so that this file runs against old code too).
MANIFEST = ".drakeft-manifest.json"
#: drakeft.campaigns.runner.LOCK (it holds the pid of the last campaign).
LOCK = ".drakeft-benchmark.lock"
FOREIGN = b"name,score\nalice,3\nbob,4\n"

GRID = """\
robots: [baxter]
estimators:
  rls: {kind: rls, forgetting: 0.5}
sensors:
  clean: {}
seeds: [1, 10]
duration: 0.05
"""
ONE_CELL = GRID.replace("seeds: [1, 10]", "seeds: [1]")


def drakeft(*args, cwd=None, env=None, timeout=300):
    """Runs the real command line (the drakeft that PYTHONPATH names)."""
    return subprocess.run(
        [sys.executable, "-m", "drakeft.cli", *map(str, args)],
        cwd=cwd,
        env={**os.environ, **(env or {})},
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def start_drakeft(*args, cwd=None):
    return subprocess.Popen(
        [sys.executable, "-m", "drakeft.cli", *map(str, args)],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def one_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    return lines[0]


def grid(folder: Path, text: str = GRID, name: str = "bench.yaml") -> Path:
    path = folder / name
    path.write_text(text)
    return path


def listing(folder: Path) -> dict[str, bytes]:
    """Every file below ``folder`` and its bytes (but the campaign lock's pid)."""
    return {
        p.relative_to(folder).as_posix(): b"" if p.name == LOCK else p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def csv_rows(path: Path) -> list[dict]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def run_in_process(capsys, *args) -> tuple[int, str]:
    code = main(["benchmark", *map(str, args)])
    return code, capsys.readouterr().err


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """A finished campaign of GRID (two cells, seeds 1 and 10) by the real
    command."""
    tmp = tmp_path_factory.mktemp("campaign")
    bench = grid(tmp)
    out = tmp / "out"
    proc = drakeft("benchmark", bench, "--out", out, "--workers", "1")
    assert proc.returncode == 0, proc.stderr
    return out


@pytest.fixture
def copy(campaign, tmp_path):
    """A copy of the finished campaign's folder, to change."""
    out = tmp_path / "out"
    shutil.copytree(campaign, out)
    return out


# ------------------------------------------------- 1. --out keeps a user's folder


def test_1_a_user_folder_with_report_md_is_refused_and_kept(tmp_path, capsys):
    user = tmp_path / "mine"
    user.mkdir()
    (user / "report.md").write_bytes(USER_TEXT)
    (user / "notes.txt").write_bytes(USER_TEXT)
    before = listing(user)
    code, err = run_in_process(capsys, grid(tmp_path), "--out", user, "--workers", 1)
    assert code == 2
    line = one_line(err)
    assert str(user) in line and "not written by drakeft" in line, line
    assert "--force" in line, line
    assert listing(user) == before


def test_1_out_current_folder_is_refused_even_with_force(tmp_path):
    work = tmp_path / "work"
    work.mkdir()
    (work / "thesis.txt").write_bytes(USER_TEXT)
    bench = grid(tmp_path)
    for extra in ([], ["--force"]):
        proc = drakeft("benchmark", bench, "--out", ".", *extra, cwd=work)
        assert proc.returncode == 2
        line = one_line(proc.stderr)
        assert "current folder" in line and "--out" in line, line
        assert listing(work) == {"thesis.txt": USER_TEXT}


def test_1_out_home_folder_is_refused_even_with_force(tmp_path):
    home = tmp_path / "home"
    home.mkdir()
    (home / "thesis.txt").write_bytes(USER_TEXT)
    work = tmp_path / "work"
    work.mkdir()
    bench = grid(tmp_path)
    for extra in ([], ["--force"]):
        proc = drakeft(
            "benchmark", bench, "--out", home, *extra, cwd=work, env={"HOME": str(home)}
        )
        assert proc.returncode == 2
        line = one_line(proc.stderr)
        assert "home folder" in line, line
        assert listing(home) == {"thesis.txt": USER_TEXT}


def test_1_force_writes_into_a_foreign_folder_and_keeps_the_other_files(tmp_path):
    user = tmp_path / "mine"
    user.mkdir()
    (user / "notes.txt").write_bytes(USER_TEXT)
    bench = grid(tmp_path, ONE_CELL)
    proc = drakeft("benchmark", bench, "--out", user, "--force", "--workers", "1")
    assert proc.returncode == 0, proc.stderr
    assert (user / "notes.txt").read_bytes() == USER_TEXT
    assert len(csv_rows(user / "results.csv")) == 1
    manifest = json.loads((user / MANIFEST).read_text())
    assert "notes.txt" not in manifest["files"]
    assert {"results.csv", "report.md"} <= set(manifest["files"])
    # drakeft run may not replace the folder: it holds a file drakeft did not write.
    run = drakeft("run", KINEMATIC, "--duration", "0.05", "--out", user)
    assert run.returncode == 2
    assert (user / "notes.txt").read_bytes() == USER_TEXT


def test_1_a_campaign_folder_lists_every_file_it_wrote(campaign):
    manifest = json.loads((campaign / MANIFEST).read_text())
    assert manifest["written_by"] == "drakeft" and manifest["command"] == "benchmark"
    present = {
        p.relative_to(campaign).as_posix()
        for p in campaign.rglob("*")
        if p.is_file() and p.name != MANIFEST
    }
    assert set(manifest["files"]) == present
    assert {"results.csv", "report.md", "convergence.png"} <= present


# ------------------------------------------------------------ 18. --out FILE


def test_18_out_naming_a_file_is_one_line(tmp_path, capsys):
    user = tmp_path / "thesis.txt"
    user.write_bytes(USER_TEXT)
    bench = grid(tmp_path)
    for out in (user, user / "sub"):
        code, err = run_in_process(capsys, bench, "--out", out, "--workers", 1)
        assert code == 2
        line = one_line(err)
        assert line.startswith("drakeft benchmark: --out: ") and str(user) in line
    assert user.read_bytes() == USER_TEXT
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bench.yaml", "thesis.txt"]


# ------------------------------------------- 2. a results.csv drakeft did not write


@pytest.mark.parametrize("force", [[], ["--force"]])
def test_2_resume_on_a_foreign_results_csv_is_refused_and_kept(tmp_path, force):
    out = tmp_path / "scores"
    out.mkdir()
    (out / "results.csv").write_bytes(FOREIGN)
    bench = grid(tmp_path)
    proc = drakeft("benchmark", bench, "--out", out, "--resume", *force)
    assert proc.returncode == 2
    line = one_line(proc.stderr)
    assert "results.csv" in line and "not written by drakeft" in line, line
    assert listing(out) == {"results.csv": FOREIGN}


def test_2_foreign_results_csv_in_a_campaign_folder_is_refused_and_kept(copy, capsys):
    (copy / "results.csv").write_bytes(FOREIGN)
    before = listing(copy)
    code, err = run_in_process(capsys, grid(copy.parent), "--out", copy, "--resume")
    assert code == 2
    line = one_line(err)
    assert str(copy / "results.csv") in line and "'name,score'" in line, line
    assert listing(copy) == before


@pytest.mark.parametrize(
    "damage",
    [
        lambda h: h.replace(b"final_rel_error", b"final_rel_eror"),
        lambda h: h.replace(b",cell", b""),
        lambda h: h.replace(b"robot,", b"robot;"),
    ],
    ids=["renamed", "column-missing", "bad-separator"],
)
def test_2_a_damaged_header_is_refused_and_every_row_kept(copy, capsys, damage):
    text = (copy / "results.csv").read_bytes()
    header, rest = text.split(b"\n", 1)
    (copy / "results.csv").write_bytes(damage(header) + b"\n" + rest)
    before = listing(copy)
    code, err = run_in_process(capsys, grid(copy.parent), "--out", copy, "--resume")
    assert code == 2
    line = one_line(err)
    assert "results.csv" in line and "header" in line, line
    assert listing(copy) == before


# ------------------------------------------ 19. text in a numeric column or a seed


def _edit_row(path: Path, column: str, value: str) -> None:
    rows = csv_rows(path)
    rows[0][column] = value
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    path.write_text(buffer.getvalue(), newline="")


@pytest.mark.parametrize(
    "column, value, expected",
    [
        ("seed", "one", "'seed'"),
        ("final_rel_error", "about 1e-3", "'final_rel_error'"),
        ("duration", "0.05 s", "'duration'"),
        ("seed", "-1", "'seed'"),
        ("diverged", "maybe", "'diverged'"),
    ],
)
def test_19_resume_with_text_in_a_numeric_column_is_one_line(
    copy, capsys, column, value, expected
):
    _edit_row(copy / "results.csv", column, value)
    before = listing(copy)
    code, err = run_in_process(capsys, grid(copy.parent), "--out", copy, "--resume")
    assert code == 2
    line = one_line(err)
    assert "results.csv line 2" in line and expected in line, line
    assert listing(copy) == before


def test_19_a_line_with_the_wrong_number_of_fields_is_refused(copy, capsys):
    path = copy / "results.csv"
    lines = path.read_bytes().splitlines(keepends=True)
    lines[1] = lines[1].replace(b",False,", b",False,extra,", 1)
    path.write_bytes(b"".join(lines))
    before = listing(copy)
    code, err = run_in_process(capsys, grid(copy.parent), "--out", copy, "--resume")
    assert code == 2
    line = one_line(err)
    from drakeft.campaigns.results import COLUMNS

    fields = f"{len(COLUMNS) + 1} fields"
    assert "results.csv line 2" in line and fields in line, line
    assert listing(copy) == before


def test_19_every_bad_line_is_counted(copy, capsys):
    path = copy / "results.csv"
    text = path.read_text()
    path.write_text(re.sub(r",zero,(1|10),", r",zero,x\1,", text), newline="")
    before = listing(copy)
    code, err = run_in_process(capsys, grid(copy.parent), "--out", copy, "--resume")
    assert code == 2
    line = one_line(err)
    assert "results.csv line 2" in line and "2 such lines in all" in line, line
    assert listing(copy) == before


# ----------------------------------------- 7. a row torn inside its cell field


def test_7_a_row_torn_inside_its_cell_field_is_dropped_and_counted(copy):
    path = copy / "results.csv"
    header, first, second = path.read_bytes().splitlines(keepends=True)
    ten = first if csv_rows(path)[0]["seed"] == "10" else second
    # The campaign stopped while it wrote a row: its cell field lost its end.
    path.write_bytes(header + ten + ten.rstrip(b"\r\n")[:-1])
    proc = drakeft("benchmark", grid(copy.parent), "--out", copy, "--resume")
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    assert re.search(r"dropped 1 torn last line", proc.stderr), proc.stderr
    rows = csv_rows(path)
    assert sorted(int(r["seed"]) for r in rows) == [1, 10]
    for r in rows:  # each row's cell is its own
        assert r["cell"].split("|")[4] == r["seed"]
    assert path.read_bytes().startswith(header + ten)
    assert (copy / "report.md").read_text().startswith("# Online estimator benchmark")
    assert "\n2 cells" in (copy / "report.md").read_text()


# -------------------------------------------- 8. stale rows after a grid change


@pytest.mark.parametrize(
    "edit",
    [("duration: 0.05", "duration: 0.06"), ("forgetting: 0.5", "forgetting: 0.6")],
    ids=["duration", "gain"],
)
def test_8_a_changed_parameter_reruns_its_cells(copy, edit):
    bench = grid(copy.parent, GRID.replace(*edit), name="changed.yaml")
    old = csv_rows(copy / "results.csv")
    proc = drakeft("benchmark", bench, "--out", copy, "--resume", "--workers", "1")
    assert proc.returncode == 0, proc.stderr
    assert "2 cells run, 0 skipped" in proc.stderr, proc.stderr
    rows = csv_rows(copy / "results.csv")
    assert rows[: len(old)] == old  # the old rows stay in the file
    assert len(rows) == 4
    report = (copy / "report.md").read_text()
    assert "\n2 cells" in report
    if edit[0].startswith("duration"):
        assert "0.06 s each" in report and "0.05 s each" not in report


def test_8_the_report_counts_only_cells_of_the_current_grid(copy, capsys):
    bench = grid(copy.parent, GRID.replace("seeds: [1, 10]", "seeds: [10]"), "s.yaml")
    before = (copy / "results.csv").read_bytes()
    code, err = run_in_process(capsys, bench, "--out", copy, "--resume")
    assert code == 0, err
    assert "0 cells run, 1 skipped" in err, err
    assert "Traceback" not in err
    report = (copy / "report.md").read_text()
    assert "\n1 cells" in report, report[:300]
    assert (copy / "results.csv").read_bytes() == before  # nothing lost
    assert "1 rows of other cells" in err, err


# ------------------------------------------------ 9. two campaigns on one --out


def test_9_a_second_campaign_on_the_same_out_is_refused(tmp_path, capsys):
    bench = grid(tmp_path, ONE_CELL.replace("duration: 0.05", "duration: 1.0"))
    out = tmp_path / "out"
    first = start_drakeft("benchmark", bench, "--out", out, "--resume", "--workers", 1)
    try:
        deadline = time.monotonic() + 60
        while not (out / "results.csv").exists():
            assert first.poll() is None, first.communicate()
            assert time.monotonic() < deadline
            time.sleep(0.02)
        code, err = run_in_process(capsys, bench, "--out", out, "--resume")
        assert code == 2
        line = one_line(err)
        assert "in use by another drakeft benchmark" in line and str(out) in line
        _, first_err = first.communicate(timeout=120)
    finally:
        if first.poll() is None:
            first.kill()
            first.wait()
    assert first.returncode == 0, first_err
    assert len(csv_rows(out / "results.csv")) == 1
    assert "\n1 cells" in (out / "report.md").read_text()
    # The lock is released: the next campaign resumes with nothing left to do.
    code, err = run_in_process(capsys, bench, "--out", out, "--resume")
    assert code == 0 and "0 cells run, 1 skipped" in err, err


def test_9_duplicated_rows_of_two_old_campaigns_are_counted_once(copy, capsys):
    path = copy / "results.csv"
    header, *rows = path.read_bytes().splitlines(keepends=True)
    path.write_bytes(header + b"".join(rows) + b"".join(rows))  # 4 rows, 2 cells
    before = path.read_bytes()
    code, err = run_in_process(capsys, grid(copy.parent), "--out", copy, "--resume")
    assert code == 0, err
    report = (copy / "report.md").read_text()
    assert "\n2 cells" in report, report[:200]
    assert "0 cells run, 2 skipped" in err and "2 duplicate rows" in err, err
    assert path.read_bytes() == before


# ---------------------------------------------- 20, 26. no distributed, no scheduler


def test_20_without_distributed_says_which_extra_to_install(tmp_path):
    bench = grid(tmp_path)
    out = tmp_path / "out"
    code = (
        "import sys; sys.modules['distributed'] = None; "
        "from drakeft.cli import main; "
        f"sys.exit(main(['benchmark', {str(bench)!r}, '--out', {str(out)!r}]))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2
    line = one_line(proc.stderr)
    assert "pip install 'drakeft[dask]'" in line, line
    assert not out.exists()  # case 26: nothing left behind


def test_26_an_unreachable_scheduler_leaves_nothing_behind(tmp_path, capsys):
    bench = grid(tmp_path)
    out = tmp_path / "out"
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    code, err = run_in_process(capsys, bench, "--out", out, "--scheduler", address)
    assert code == 1
    line = one_line(err)
    assert "cannot reach the Dask scheduler" in line, line
    assert not out.exists()


def test_26_a_header_only_results_csv_does_not_block_the_plain_rerun(tmp_path):
    # What an unreachable scheduler left behind before this fix.
    out = tmp_path / "out"
    (out / "curves").mkdir(parents=True)
    with (out / "results.csv").open("w", newline="") as f:
        csv.writer(f).writerow(csv_rows_header())
    proc = drakeft("benchmark", grid(tmp_path, ONE_CELL), "--out", out, "--workers", 1)
    assert proc.returncode == 0, proc.stderr
    assert len(csv_rows(out / "results.csv")) == 1


def csv_rows_header() -> list[str]:
    from drakeft.campaigns.runner import COLUMNS

    return list(COLUMNS)


# ------------------------------------------ 3, 28. signals keep every finished row


def _wait_for_write(proc, folder: Path, mark: str, size: int) -> None:
    """Returns as soon as the command creates a file whose name holds ``mark``
    in ``folder`` (the lock, a temporary file) or changes results.csv's size."""
    deadline = time.monotonic() + 60
    path = folder / "results.csv"
    while time.monotonic() < deadline and proc.poll() is None:
        if any(mark in n for n in os.listdir(folder)):
            return
        try:
            if path.stat().st_size != size:
                return
        except FileNotFoundError:
            return
        time.sleep(0.001)
    pytest.fail(f"the command never wrote into {folder}: {proc.communicate()}")


N_BIG = 100_000
BIG = GRID.replace("seeds: [1, 10]", f"seeds: {N_BIG + 1}")


@pytest.fixture(scope="module")
def big_results(tmp_path_factory) -> tuple[bytes, bytes]:
    """(the rows, the file): N_BIG finished rows of the BIG grid (made-up metrics),
    then a torn line (as a killed campaign leaves it)."""
    from pydrake.common.yaml import yaml_load

    from drakeft.campaigns.config import expand_cells, parse_benchmark
    from drakeft.campaigns.runner import COLUMNS

    cells = expand_cells(parse_benchmark(yaml_load(data=BIG)))
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(COLUMNS)
    metrics = {
        "final_rel_error": 0.01,
        "time_to_rel_error_5pct": 0.5,
        "time_to_rel_error_1pct": 1.5,
        "torque_rmse_validation": 0.2,
        "batch_ls_rel_error": 0.001,
        "update_cost_us": 80.0,
        "rejected_samples": 0.0,
        "excitation": 0.001,
        "estimator_final_rel_error": 0.01,
        "batch_ls_settled_rel_error": 0.001,
        "floor_ratio": 10.0,
        "num_parameters": 43.0,
        "settings": "",
        "cpu_time_s": 1.0,
        "wall_time_s": 1.0,
        "diverged": False,
        "error": "",
    }
    for cell in cells[:N_BIG]:
        row = {**cell.labels, **metrics, "cell": cell.key}
        values = [row[c] for c in COLUMNS]  # KeyError: a column the rows lack
        writer.writerow([repr(v) if type(v) is float else v for v in values])
    complete = buffer.getvalue().encode()
    return complete, complete + complete.splitlines(keepends=True)[-1][:-30]


@pytest.mark.parametrize(
    "sig, code, mark, delay",
    [
        (signal.SIGTERM, 143, ".lock", 0.0),  # while it reads results.csv
        (signal.SIGTERM, 143, ".partial", 0.0),  # while it rewrites results.csv
        (signal.SIGINT, 130, ".partial", 0.0),
        (signal.SIGHUP, 129, ".partial", 1.0),  # while the cluster starts
    ],
)
def test_3_a_signal_during_resume_keeps_every_finished_row(
    tmp_path, big_results, sig, code, mark, delay
):
    complete, torn = big_results
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.csv").write_bytes(torn)
    # A campaign folder of drakeft, as a killed campaign leaves it.
    manifest = {"written_by": "drakeft", "command": "benchmark", "complete": False}
    (out / MANIFEST).write_text(json.dumps({**manifest, "files": ["results.csv"]}))
    bench = grid(tmp_path, BIG)
    proc = start_drakeft("benchmark", bench, "--out", out, "--resume", "--workers", 1)
    try:
        _wait_for_write(proc, out, mark, len(torn))
        time.sleep(delay)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    after = (out / "results.csv").read_bytes()
    assert after.startswith(complete), (len(after), len(complete))
    assert proc.returncode == code, err
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    said = "interrupted" if sig == signal.SIGINT else signal.Signals(sig).name
    assert said in last and "continue with --resume" in last, last
    counted = re.search(r"the (\d+) finished cells of this grid are in", last)
    if counted:  # the message is true
        assert int(counted.group(1)) == after.count(b"\n") - 1, last
    else:
        assert "keeps every row it held" in last, last
    assert not [n for n in os.listdir(out) if ".partial" in n]


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGHUP, 129)])
def test_28_sigterm_and_sighup_stop_a_campaign_with_one_line(tmp_path, sig, code):
    bench = grid(tmp_path, GRID.replace("duration: 0.05", "duration: 2.0"))
    out = tmp_path / "out"
    proc = start_drakeft("benchmark", bench, "--out", out, "--workers", 1)
    try:
        deadline = time.monotonic() + 120
        path = out / "results.csv"
        # Until the first cell is in results.csv (the second one runs).
        while not (path.exists() and path.read_bytes().count(b"\n") >= 2):
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr
            time.sleep(0.01)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == code, err
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert signal.Signals(sig).name in last and "continue with --resume" in last, last
    finished = int(re.search(r"the (\d+) finished cells", last).group(1))
    assert finished >= 1
    assert path.read_bytes().endswith(b"\n")  # only complete lines
    assert len(csv_rows(path)) == finished
    # The interrupted campaign's folder is drakeft's: --resume finishes it.
    proc = drakeft("benchmark", bench, "--out", out, "--resume", "--workers", 1)
    assert proc.returncode == 0, proc.stderr
    assert f"{2 - finished} cells run, {finished} skipped" in proc.stderr
    assert len(csv_rows(path)) == 2
