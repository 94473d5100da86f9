"""Every control law of drakeft.online.controllers imports and runs with
pydrake absent (issue 19, item 2): the child Python refuses pydrake."""

from __future__ import annotations

import json

import numpy as np
from test_online_drake_free import run_without_drake

LAWS = (
    "AdaptiveFiniteTimeController",
    "SlotineLiController",
    "Na2015Controller",
    "PidBaseline",
    "CompositeAdaptiveController",
    "JointTermFeedforward",
    "RegressorLaw",
)


def test_every_law_imports_and_pid_runs_without_drake():
    body = f"""
    import json
    import numpy as np
    import drakeft.online as online
    import drakeft.online.controllers as controllers
    for name in {LAWS!r}:
        assert getattr(controllers, name).__module__.startswith(
            "drakeft.online.controllers."
        ), name
    for name in {LAWS[:-1]!r}:  # all but RegressorLaw, the shared base
        assert getattr(online, name) is getattr(controllers, name), name
    dut = online.PidBaseline(kp=[2.0, 3.0], ki=[0.5, 0], kd=[1.0, 1.0], time_step=0.01)
    tau, integral = dut.step(
        np.array([0.1, -0.2]), np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2)
    )
    print(json.dumps([tau.tolist(), integral.tolist()]))
    """
    done = run_without_drake(body)
    assert done.returncode == 0, done.stderr
    tau, integral = json.loads(done.stdout.strip().splitlines()[-1])
    e_q = np.array([0.1, -0.2])
    np.testing.assert_array_equal(tau, -np.array([2.0, 3.0]) * e_q)
    np.testing.assert_array_equal(integral, 0.01 * e_q)
