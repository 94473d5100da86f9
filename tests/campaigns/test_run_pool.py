"""RunPool (issue 14): both figure groups' runs in one pool of processes."""

import numpy as np
import pytest

from drakeft.configs import load_paper_config
from drakeft.experiments.dynamic import run_dynamic_experiment
from drakeft.experiments.kinematic import run_kinematic_experiment
from drakeft.experiments.paper import RunPool, dynamic_run_configs


def test_pool_runs_equal_the_runs_in_this_process(capsys):
    dyn = dynamic_run_configs(load_paper_config("dynamic", duration=0.2), ["ft", "pid"])
    kin = {"ft": load_paper_config("kinematic", duration=0.2)}
    with RunPool(2, progress=True) as pool:
        d = pool.submit(dyn, "dynamic")
        k = pool.submit(kin, "kinematic")
        dynamic, kinematic = pool.gather(d), pool.gather(k)
    assert list(dynamic) == ["ft", "pid"]
    for name, config in dyn.items():
        here = run_dynamic_experiment(config)
        np.testing.assert_array_equal(dynamic[name].q, here.q)
        np.testing.assert_array_equal(dynamic[name].tau, here.tau)
    here = run_kinematic_experiment(kin["ft"])
    np.testing.assert_array_equal(
        kinematic["ft"]["logs"]["theta_hat"], here["logs"]["theta_hat"]
    )
    line = capsys.readouterr().err
    assert "reproduce: 3 / 3 runs done, 2 processes" in line


def test_a_failed_run_raises_and_stops_the_pool():
    bad = load_paper_config("dynamic", duration=0.2)
    bad.controller.K2 = [1.0]  # the wrong length: the worker raises
    with pytest.raises(ValueError, match="K2"):
        with RunPool(1, progress=False) as pool:
            pool.gather(pool.submit({"ft": bad}, "dynamic"))


def test_jobs_must_be_a_positive_integer():
    with pytest.raises(ValueError, match="jobs must be an integer >= 1"):
        RunPool(0)
