"""The drakeft command: reproduce --quick, run, model, config errors, Meshcat HTML."""

import dataclasses
import io
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from drakeft import cli
from drakeft.configs import (
    EXPERIMENTS,
    PAPER_CONFIGS,
    ConfigError,
    load_config,
    load_paper_config,
)
from drakeft.io import read_manifest, write_manifest
from drakeft.progress import ProgressMonitor
from drakeft.visualization import count_arm_pixels, find_chromium, screenshot_html

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def quick_results(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce") / "results"
    assert cli.main(["reproduce", "--quick", "--out", str(out)]) == 0
    return out


def test_reproduce_quick_writes_every_file(quick_results):
    out = quick_results
    for name in ("report.md", "summary.json"):
        assert (out / name).is_file()
    kin, dyn = out / "kinematic", out / "dynamic"
    for folder in (kin, dyn):
        for name in ("metrics.json", "config.yaml", "logs.npz"):
            assert (folder / name).is_file(), folder / name
    for n in range(4, 14):
        assert list(kin.glob(f"fig{n:02d}_*.png")), n
    for n in range(16, 26):
        assert list(dyn.glob(f"fig{n:02d}_*.png")), n
    assert (dyn / "table3.csv").is_file() and (dyn / "table3.md").is_file()
    with np.load(kin / "logs.npz") as logs:
        assert logs["ft/theta_hat"].shape[1] == 6
    with np.load(dyn / "logs.npz") as logs:
        assert logs["ft/phi_hat"].shape[1] == 43
    # No partial folder is left beside the results.
    assert not [p for p in out.parent.iterdir() if ".partial-" in p.name]


def test_report_holds_the_numbers_of_this_run(quick_results):
    out = quick_results
    report = (out / "report.md").read_text()
    kin = json.loads((out / "kinematic" / "metrics.json").read_text())
    dyn = json.loads((out / "dynamic" / "metrics.json").read_text())
    summary = json.loads((out / "summary.json").read_text())
    assert summary["quick"] is True
    assert f"Total wall time: {summary['wall_time_s']:.1f} s" in report
    for name, run in kin["runs"].items():
        row = f"| {name} | " + " | ".join(f"{e:.2e}" for e in run["final_abs_error"])
        assert row in report, row
        assert f"{run['wall_time_s']:.1f} |" in report
    ft = dyn["controllers"]["ft"]
    assert f"FT {ft['tracking_rmse_overall']:.2e} rad" in report
    assert f"{dyn['num_base']} base parameters" in report
    assert f"at {dyn['realtime_factor']:.2f}x real time" in report
    for k, r in dyn["controllers"].items():
        assert f"| {k} | {r['tracking_rmse_overall']:.2e} |" in report
    # The robot's own control rates beside the 2-kHz reproduction (issue 14):
    # stable and unclipped (the explicit law at 1 kHz clips ~7000 times per
    # second and leaves the reference by radians; the 30-s figures are
    # tests/experiments/test_rate_study.py's).
    for k in ("ft_1khz", "ft_500hz"):
        r = dyn["controllers"][k]
        assert r["saturation_clips"] == 0 and r.get("diverged") is None, k
        assert r["tracking_rmse_overall"] < 0.1, k
    assert "ft_1khz and ft_500hz are the FT run at the control rates" in report
    # Every embedded figure exists.
    for link in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report):
        assert (out / link).is_file(), link


def test_paper_yaml_equals_dataclass_defaults():
    for name, schema in EXPERIMENTS.items():
        assert PAPER_CONFIGS[name].is_file()
        loaded = load_paper_config(name)
        # The paper's files set the fields that are unset by default (issue
        # 20: unset is not the paper's value); they resolve to the same.
        default = schema()
        if name == "kinematic":
            default = dataclasses.replace(default, estimator="ft")
        else:
            default = dataclasses.replace(
                default,
                estimator=dataclasses.replace(
                    default.estimator, forgetting=2.0, initial_information=1.0
                ),
            )
        assert loaded == default, name


def test_config_round_trip(tmp_path):
    from pydrake.common.yaml import yaml_dump_typed

    for name, schema in EXPERIMENTS.items():
        path = tmp_path / f"{name}.yaml"
        path.write_text(yaml_dump_typed(schema()))
        got_name, loaded = load_config(path)
        assert got_name == name
        assert loaded == schema()
        # A partial file keeps the defaults for the fields it leaves out.
        path.write_text(f"experiment: {name}\nduration: 1.5\n")
        assert load_config(path)[1] == dataclasses.replace(schema(), duration=1.5)


BAD = {
    "unknown key": ("estimator: ft\nbogus: 1\n", "bogus: unknown key"),
    "wrong type": (
        "estimator: ft\ngain: fast\n",
        "gain: expected a number, got 'fast'",
    ),
    "negative gain": (
        "estimator: ft\ngain: -0.5\n",
        "gain: expected a finite number > 0, got -0.5",
    ),
    "nested wrong type": (
        "estimator: ft\ntrajectory:\n  amplitude: [0.1, x]\n",
        "trajectory.amplitude[1]: expected a number",
    ),
    "negative dynamic gain": (
        "controller: ft\nadaptation_gain: -20\n",
        "adaptation_gain",
    ),
    "unknown experiment": ("experiment: other\n", "experiment: expected one of"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_config_one_line_no_traceback(tmp_path, case):
    text, expected = BAD[case]
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_config(path)
    message = str(info.value)
    assert message.startswith(str(path)), message
    assert expected in message, message
    # The command prints that one line and exits non-zero, with no traceback.
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "drakeft.cli",
            "run",
            str(path),
            "--out",
            str(tmp_path / "o"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert expected in lines[0]
    assert not (tmp_path / "o").exists()


def test_missing_config_file(tmp_path, capsys):
    assert cli.main(["run", str(tmp_path / "nope.yaml")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"drakeft: bad config: {tmp_path / 'nope.yaml'}: no such config file"


def test_run_one_experiment(tmp_path):
    path = tmp_path / "gradient.yaml"
    path.write_text("estimator: gradient\nnoise_sigma: 0.01\n")
    out = tmp_path / "out"
    assert cli.main(["run", str(path), "--out", str(out), "--duration", "0.5"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["experiment"] == "kinematic"
    assert metrics["diagnostics"]["run"]["estimator"] == "gradient"
    assert metrics["diagnostics"]["run"]["noise_sigma"] == 0.01
    assert metrics["runs"]["run"]["sim_time_s"] == pytest.approx(0.5)
    assert "estimator: gradient" in (out / "config.yaml").read_text()


def test_interrupted_run_leaves_nothing(tmp_path, monkeypatch):
    import drakeft.experiments.kinematic as kinematic

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(kinematic, "run_kinematic_experiment", interrupted)
    path = tmp_path / "k.yaml"
    path.write_text("experiment: kinematic\n")
    out = tmp_path / "out"
    out.mkdir()
    (out / "old.txt").write_text("previous results")
    write_manifest(out)  # an earlier drakeft run's folder: it may be replaced
    assert cli.main(["run", str(path), "--out", str(out)]) == 130
    assert sorted(p.name for p in tmp_path.iterdir()) == ["k.yaml", "out"]
    assert (out / "old.txt").read_text() == "previous results"
    assert read_manifest(out)["files"] == ["old.txt"]


def test_model_summary(capsys):
    assert cli.main(["model"]) == 0
    text = capsys.readouterr().out
    assert "left_w2" in text and "d3   0.364420 m   paper   0.36435 m" in text
    assert "total moving mass 19.71082 kg" in text
    assert "70 standard -> 43 base" in text


def test_progress_line_shows_time_rate_and_eta():
    stream = io.StringIO()
    dut = ProgressMonitor("run", 10.0, stream=stream, force=True, interval=0.0)
    dut._start_wall = 0.0
    text = dut.line(4.0, 2.0)
    assert text == "run:   4.00 / 10.00 s sim,  2.00x realtime, ETA   3.0 s"
    assert dut.line(0.0, 0.0) == "run:   0.00 / 10.00 s sim, starting"
    quiet = ProgressMonitor("run", 10.0, stream=io.StringIO())
    assert not quiet.enabled  # StringIO is not a terminal


@pytest.mark.skipif(
    find_chromium() is None, reason="Debian's chromium is not installed"
)
def test_meshcat_html_replay_renders_in_headless_chromium(tmp_path):
    html = tmp_path / "replay.html"
    path = tmp_path / "k.yaml"
    path.write_text("experiment: kinematic\n")
    assert (
        cli.main(
            [
                "run",
                str(path),
                "--out",
                str(tmp_path / "o"),
                "--duration",
                "0.3",
                "--html",
                str(html),
            ]
        )
        == 0
    )
    assert html.stat().st_size > 100_000
    assert "<script" in html.read_text()[:5000].lower()
    png = screenshot_html(html, tmp_path / "shot.png")
    # The red links of the arm are drawn: WebGL rendered the recorded scene.
    assert count_arm_pixels(png) > 200


def _fake_browser(tmp_path, body):
    """A stand-in for chromium: a script that takes --screenshot=PATH."""
    exe = tmp_path / "fake-chromium"
    exe.write_text(
        "#!/usr/bin/env python3\n"
        "import sys, time\n"
        "flag = '--screenshot='\n"
        "shot = [a[len(flag) :] for a in sys.argv if a.startswith(flag)][0]\n" + body
    )
    exe.chmod(0o755)
    return str(exe)


def _png_bytes():
    import zlib

    def chunk(kind, data):
        crc = zlib.crc32(kind + data) & 0xFFFFFFFF
        return len(data).to_bytes(4, "big") + kind + data + crc.to_bytes(4, "big")

    header = (1).to_bytes(4, "big") * 2 + bytes([8, 2, 0, 0, 0])
    pixels = zlib.compress(b"\x00\xff\x00\x00")
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", pixels)
        + chunk(b"IEND", b"")
    )


def test_screenshot_taken_from_a_browser_that_never_exits(tmp_path, monkeypatch):
    # CI once saw headless Chromium hang after its screenshot: a whole PNG is
    # the result, the browser is ended, and the caller waits seconds, not 90.
    import time

    from drakeft import visualization

    png = _png_bytes()
    body = f"open(shot, 'wb').write({png!r})\ntime.sleep(600)\n"
    monkeypatch.setattr(
        visualization, "find_chromium", lambda: _fake_browser(tmp_path, body)
    )
    (tmp_path / "page.html").write_text("<html></html>")
    start = time.monotonic()
    out = visualization.screenshot_html(
        tmp_path / "page.html", tmp_path / "shot.png", timeout=60
    )
    assert time.monotonic() - start < 20
    assert out.read_bytes() == png


def test_screenshot_retries_then_names_the_failure(tmp_path, monkeypatch):
    from drakeft import visualization

    # Half a PNG, then a hang: never taken as a screenshot.
    body = (
        "open(shot, 'wb').write(b'\\x89PNG\\r\\n\\x1a\\n')\n"
        "sys.stderr.write('gl broke\\n')\n"
        "time.sleep(600)\n"
    )
    monkeypatch.setattr(
        visualization, "find_chromium", lambda: _fake_browser(tmp_path, body)
    )
    (tmp_path / "page.html").write_text("<html></html>")
    with pytest.raises(RuntimeError, match="2 attempts.*gl broke"):
        visualization.screenshot_html(
            tmp_path / "page.html", tmp_path / "shot.png", timeout=2
        )
    assert not (tmp_path / "shot.png").exists()
