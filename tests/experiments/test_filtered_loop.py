"""Closed loop, acceleration-free (issue 11): Baxter + AdaptiveFiniteTimeController
(paper gains, 2 kHz) + FilteredRegressor + EstimatorSystem(FiniteTimeEstimator),
with and without friction and armature in the plant and the model.

The diagram is benchmarks/bench_filtered_loop.py's make_filtered_diagram (the
benchmark times the same diagram). Short mode: 8 s (the 30-s figures are in the
benchmark's output and the report).
"""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from drakeft.experiments.dynamic import load_dynamic_config

_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_filtered_loop.py"
_spec = importlib.util.spec_from_file_location("bench_filtered_loop", _PATH)
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)


@pytest.mark.parametrize("friction", [False, True], ids=["ideal", "friction"])
def test_acceleration_free_loop_identifies_the_base_parameters(friction):
    config = load_dynamic_config(duration=8.0)
    diagram, parts = bench.make_filtered_diagram(config, friction=friction)
    # nothing reads the plant's acceleration
    plant = parts["plant"]
    acceleration = plant.get_generalized_acceleration_output_port()
    for source_system, port_index in diagram.connection_map().values():
        assert not (
            source_system is plant and port_index == acceleration.get_index()
        ), "a block reads generalized_acceleration"
    m = bench.run_filtered(config, friction=friction)
    assert m["num_base"] == (62 if friction else 43)
    # measured: 1.5e-6 (ideal) and 4.7e-6 (friction + armature) at 8 s
    assert m["rel_error"] < 1e-4, m["rel_error"]
    assert m["outside"] == 0
    assert m["rejected"] == 0
    if not friction:
        assert m["controller_rel_error"] < 1e-4
        assert m["tracking_rmse"] < 1e-4
    # the estimate was far off early on: the run had to identify it
    early = m["estimate"][np.searchsorted(m["t"], 1.0)]
    assert np.linalg.norm(early - m["phi_r"]) > 1e-2 * np.linalg.norm(m["phi_r"])
