"""drakeft.kernels.chain: the Newton-Euler model from plain arrays, without Drake.

The ChainModel that InertialRegressor builds from a MultibodyPlant is the one
chain_model builds from the same arrays, and the kernel on it reproduces the
regressor; with pydrake blocked, drakeft.kernels.chain builds and runs it.
"""

import json
import subprocess
import sys
import textwrap

import numpy as np

from drakeft.dynamics import ChainModel, DynamicRegressor, InertialRegressor
from drakeft.kernels.chain import C_GRAVITY, chain_model, gravity_negated
from drakeft.kernels.slotine_li import (
    C_AXIS,
    C_PMB,
    C_PPF,
    C_RMB,
    C_RPF,
    C_TYPE,
    slotine_li_kernel,
)
from drakeft.models import make_baxter_plant


def _arrays(C):
    """The arrays chain_model takes, read back from a chain table C."""
    n = C.shape[0] - 1
    return dict(
        joint_types=C[:n, C_TYPE].astype(np.int64),
        axes=C[:n, C_AXIS : C_AXIS + 3].copy(),
        R_PF=C[:n, C_RPF : C_RPF + 9].reshape(n, 3, 3).copy(),
        p_PF=C[:n, C_PPF : C_PPF + 3].copy(),
        R_MB=C[:n, C_RMB : C_RMB + 9].reshape(n, 3, 3).copy(),
        p_MB=C[:n, C_PMB : C_PMB + 3].copy(),
        gravity=-C[n, C_GRAVITY : C_GRAVITY + 3],
    )


def test_chain_model_from_arrays_is_the_regressors_and_runs_its_kernel():
    plant = make_baxter_plant()
    regressor = InertialRegressor(plant)
    chain = regressor.chain
    assert isinstance(chain, ChainModel)
    assert regressor.kernel_arguments() is chain
    C, W, YW = regressor.kernel_arguments()  # still unpacks as the old tuple
    assert C is chain.C and W is chain.W and YW is chain.YW
    assert not chain.C.flags.writeable and chain.num_joints == 7
    dut = chain_model(**_arrays(chain.C))
    np.testing.assert_array_equal(dut.C, chain.C)  # bitwise
    assert dut.W.shape == chain.W.shape and dut.YW.shape == chain.YW.shape
    rng = np.random.default_rng(3)
    q, v, vr, ar = (rng.standard_normal(7) for _ in range(4))
    S = np.empty((7, 70))
    assert slotine_li_kernel(q, v, vr, ar, dut.C, S, dut.W, dut.YW) == 0
    np.testing.assert_array_equal(S, regressor.slotine_li(q, v, vr, ar))


def test_dynamic_regressor_uses_the_named_chain_and_data():
    regressor = InertialRegressor(make_baxter_plant())
    dut = DynamicRegressor(regressor)
    C, W, YW, jm = dut.acceleration_arguments()
    assert (C, W, YW) == tuple(regressor.chain)
    Cn, *data, jm2 = dut.kernel_arguments()
    assert tuple(data) == tuple(dut.data) and jm2 is jm
    np.testing.assert_array_equal(Cn, gravity_negated(C))
    np.testing.assert_array_equal(Cn[:-1], C[:-1])
    np.testing.assert_array_equal(Cn[-1], -C[-1])
    assert dut.data.Sc.shape == (7, 70) and dut.data.Sc.dtype == complex


def test_chain_model_builds_and_runs_with_pydrake_absent():
    regressor = InertialRegressor(make_baxter_plant())
    arrays = {k: np.asarray(v).tolist() for k, v in _arrays(regressor.chain.C).items()}
    q = np.linspace(-0.5, 0.5, 7)
    expected = regressor.regressor(q, q, q)
    script = textwrap.dedent(
        f"""
        import importlib.abc, json, sys

        class _NoDrake(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in ("pydrake", "drake"):
                    raise ImportError(name)
                return None

        sys.meta_path.insert(0, _NoDrake())
        import numpy as np
        from drakeft.kernels.chain import chain_model
        from drakeft.kernels.slotine_li import slotine_li_kernel

        a = json.loads({json.dumps(json.dumps(arrays))})
        m = chain_model(**{{k: np.asarray(v) for k, v in a.items()}})
        q = np.linspace(-0.5, 0.5, 7)
        S = np.empty((7, 70))
        assert slotine_li_kernel(q, q, q, q, m.C, S, m.W, m.YW) == 0
        assert not [k for k in sys.modules if k.split(".")[0] == "pydrake"]
        print(json.dumps(S.tolist()))
        """
    )
    child = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=600
    )
    assert child.returncode == 0, child.stderr
    np.testing.assert_array_equal(np.array(json.loads(child.stdout)), expected)
