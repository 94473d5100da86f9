"""drakeft.online imports and runs with pydrake absent (issue 19, item 2).

Each test runs a child Python whose sys.meta_path refuses 'pydrake' and 'drake',
as on a robot's control computer without Drake.
"""

import json
import subprocess
import sys
import textwrap

import numpy as np

from drakeft.dynamics import InertialRegressor
from drakeft.models import make_baxter_plant
from drakeft.online import FiniteTimeEstimator

#: Prepended to every child script: refuse pydrake and drake, like an absent install.
BLOCK_DRAKE = textwrap.dedent(
    """
    import importlib.abc
    import sys

    class _NoDrake(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in ("pydrake", "drake"):
                raise ImportError(f"No module named {name!r} (blocked by the test)")
            return None

    sys.meta_path.insert(0, _NoDrake())
    """
)

#: Appended to every child script: no Drake module got in, and the block held.
CHECK_NO_DRAKE = textwrap.dedent(
    """
    loaded = sorted(m for m in sys.modules if m.split(".")[0] in ("pydrake", "drake"))
    assert not loaded, f"Drake modules loaded: {loaded}"
    try:
        import pydrake  # noqa: F401
    except ImportError:
        pass
    else:
        raise AssertionError("the pydrake block did not hold")
    """
)


def run_without_drake(body: str, *args: str) -> subprocess.CompletedProcess:
    """Runs BLOCK_DRAKE + body + CHECK_NO_DRAKE in a child Python."""
    script = BLOCK_DRAKE + textwrap.dedent(body) + CHECK_NO_DRAKE
    return subprocess.run(
        [sys.executable, "-c", script, *args],
        capture_output=True,
        text=True,
        timeout=300,
    )


def ft_estimates(num_steps: int = 50) -> tuple[np.ndarray, np.ndarray]:
    """The samples the child uses (seed 19), and the estimate after each."""
    rng = np.random.default_rng(19)
    phi = rng.standard_normal(4)
    dut = FiniteTimeEstimator(4, 3, forgetting=2.0, initial_information=1.0)
    state = dut.initial_state()
    out = []
    for _ in range(num_steps):
        S = rng.standard_normal((3, 4))
        dut.step(state, 1e-3, S, S @ phi)
        out.append(dut.estimate(state).copy())
    return phi, np.array(out)


FT_CHILD = """
import importlib
import json
import pkgutil

import numpy as np

import drakeft.online

names = sorted(
    m.name for m in pkgutil.walk_packages(drakeft.online.__path__, "drakeft.online.")
)
for name in names:
    importlib.import_module(name)

from drakeft.online import FiniteTimeEstimator

rng = np.random.default_rng(19)
phi = rng.standard_normal(4)
dut = FiniteTimeEstimator(4, 3, forgetting=2.0, initial_information=1.0)
state = dut.initial_state()
out = []
for _ in range(50):
    S = rng.standard_normal((3, 4))
    dut.step(state, 1e-3, S, S @ phi)
    out.append(dut.estimate(state).tolist())
print(json.dumps({"modules": names, "estimates": out}))
"""


def test_online_imports_and_ft_estimator_steps_without_pydrake():
    result = run_without_drake(FT_CHILD)
    assert result.returncode == 0, result.stderr
    assert "Traceback" not in result.stderr
    report = json.loads(result.stdout)
    for name in (
        "drakeft.online.controllers",
        "drakeft.online.dynamic_estimators",
        "drakeft.online.estimators",
        "drakeft.online.estimators.base",
        "drakeft.online.estimators.composite",
        "drakeft.online.estimators.concurrent",
        "drakeft.online.estimators.drem",
        "drakeft.online.estimators.finite_time",
        "drakeft.online.estimators.gradient",
        "drakeft.online.estimators.rls",
        "drakeft.online.natural",
        "drakeft.online.registry",
    ):
        assert name in report["modules"]
    phi, expected = ft_estimates()
    got = np.array(report["estimates"])
    # the same numbers as with Drake loaded, and the estimate moved towards phi
    np.testing.assert_array_equal(got, expected)
    assert np.linalg.norm(got[-1] - phi) < np.linalg.norm(phi)


def test_slotine_li_kernel_runs_without_pydrake_and_matches(tmp_path):
    plant = make_baxter_plant()
    regressor = InertialRegressor(plant)
    C, W, YW = regressor.kernel_arguments()
    n = regressor.num_joints
    rng = np.random.default_rng(2)
    q, v, v_r, vdot_r = rng.standard_normal((4, n))
    expected = regressor.slotine_li(q, v, v_r, vdot_r)
    data = tmp_path / "chain.npz"
    np.savez(data, C=C, W=W, YW=YW, q=q, v=v, v_r=v_r, vdot_r=vdot_r)
    result = run_without_drake(
        """
        import numpy as np

        from drakeft.kernels.slotine_li import slotine_li_kernel

        d = np.load(sys.argv[1])
        C, W, YW = d["C"], d["W"].copy(), d["YW"].copy()
        n = C.shape[0] - 1
        S = np.zeros((n, 10 * n))
        code = slotine_li_kernel(d["q"], d["v"], d["v_r"], d["vdot_r"], C, S, W, YW)
        assert code == 0, code
        np.save(sys.argv[2], S)
        """,
        str(data),
        str(tmp_path / "S.npy"),
    )
    assert result.returncode == 0, result.stderr
    np.testing.assert_array_equal(np.load(tmp_path / "S.npy"), expected)


def test_online_controller_rejects_a_non_regressor_without_pydrake():
    result = run_without_drake(
        """
        from drakeft.online import AdaptiveFiniteTimeController
        from drakeft.online.controllers import JointTermFeedforward

        gains = dict(K1=[1.0] * 7, K2=[0.0] * 7, lambda_=1.0, adaptation_gain=1.0)
        try:
            AdaptiveFiniteTimeController(object(), None, **gains)
        except ValueError as e:
            assert "regressor must be an InertialRegressor, got object" in str(e), e
        else:
            raise AssertionError("no ValueError")
        try:
            JointTermFeedforward(object(), None, lambda_=1.0)
        except ValueError as e:
            assert "model must be a DynamicRegressor, got object" in str(e), e
        else:
            raise AssertionError("no ValueError")
        """
    )
    assert result.returncode == 0, result.stderr


#: Every law class drakeft.online exports, with small constructor arguments.
LAWS_CHILD = """
import json

import numpy as np

import drakeft.online as online

laws = {
    "FiniteTimeEstimator": online.FiniteTimeEstimator(4, 3),
    "GradientEstimator": online.GradientEstimator(4, 3, gain=5.0),
    "RlsEstimator": online.RlsEstimator(4, 3),
    "CompositeEstimator": online.CompositeEstimator(4, 3),
    "DremEstimator": online.DremEstimator(4, 3),
    "ConcurrentLearningEstimator": online.ConcurrentLearningEstimator(
        4, 3, stack_size=3, record_interval=0.0
    ),
}
out = {}
for name, dut in laws.items():
    rng = np.random.default_rng(19)
    phi = rng.standard_normal(4)
    state = dut.initial_state()
    for _ in range(40):
        S = rng.standard_normal((3, 4))
        dut.step(state, 1e-2, S, S @ phi)
    out[name] = dut.estimate(state).tolist()
natural = online.NaturalAdaptiveLaw(2, 1.0)
P = np.stack([np.eye(4)] * 2)
natural.update(P, np.ones((2, 20)), np.ones(2), 1e-3)
out["NaturalAdaptiveLaw"] = P.ravel().tolist()
print(json.dumps(out))
"""


def test_every_online_law_is_exported_and_steps_without_pydrake():
    result = run_without_drake(LAWS_CHILD)
    assert result.returncode == 0, result.stderr
    got = json.loads(result.stdout)
    import drakeft.online as online

    assert set(got) <= set(online.__all__)
    # the same numbers as with Drake loaded (one implementation)
    expected = {}
    exec(LAWS_CHILD.replace("print(json.dumps(out))", ""), expected)
    for name, values in expected["out"].items():
        np.testing.assert_array_equal(got[name], values, err_msg=name)
