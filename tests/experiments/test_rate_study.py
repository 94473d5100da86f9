"""Smoke test of benchmarks/rate_study.py (issue 14's rate study) on short runs,
so the script keeps working with the experiment's API."""

import importlib.util
import json

import pytest

from drakeft.experiments.dynamic import repo_root


@pytest.fixture(scope="module")
def dut():
    path = repo_root() / "benchmarks" / "rate_study.py"
    spec = importlib.util.spec_from_file_location("rate_study", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_radius_part(dut):
    out = dut.part_radius(rates=(1e-3,), scales=(1.0,), num=10)
    row = out["1000Hz"]
    # issue 14: the explicit law's sampled loop at 1 kHz has radius ~10.8; the
    # sample-rate-aware one sits at 1 (unobservable directions: exactly 1).
    assert row["explicit"] > 2.0
    assert row["sample_rate_aware_exact_inertia"] == pytest.approx(1.0, abs=1e-9)
    assert row["sample_rate_aware_floor_only"] == pytest.approx(1.0, abs=1e-9)
    assert set(out["500Hz_explicit_by_K1_scale"]) == {1.0}


def test_runs_and_transient(dut, tmp_path):
    # The 500 Hz run with the nominal prior goes through the config field
    # (nominal_inertia: urdf) and never needs the floor-alone fallback.
    prior = dut.run(2e-3, 0.3, "sample_rate_aware", prior=True)
    assert prior["prior"] and prior["floor_fallbacks"] == 0
    assert prior["tracking_rmse"] is not None
    plain = dut.run(1e-3, 0.3, "sample_rate_aware")
    assert plain["floor_fallbacks"] > 0  # Q B_c(0) = 0 carries no inertia
    assert plain["rate_hz"] == 1000.0 and "final_rel_error" in plain

    out = dut.part_transient(h=2e-3, duration=0.01, prior=True)
    assert out["floor_fallbacks"] == 0 and len(out["rows"]) >= 2
    for row in out["rows"]:
        assert not row["floor_alone"] and row["frozen_radius"] > 0

    path = tmp_path / "radius.json"
    assert dut.main(["--parts", "runs", "--duration", "0.2", "--json", str(path)]) == 0
    runs = json.loads(path.read_text())["runs"]
    assert set(runs) == {
        "explicit_2kHz",
        "sample_rate_aware_1kHz",
        "sample_rate_aware_500Hz",
        "sample_rate_aware_500Hz_prior",
    }
    with pytest.raises(SystemExit, match="unknown parts"):
        dut.main(["--parts", "bogus"])
