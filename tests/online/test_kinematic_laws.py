"""drakeft.online.kinematic: the plain kinematic laws give exactly the numbers
of the LeafSystems of drakeft.systems.kinematic that wrap them, and of the
returning kernels of drakeft.kernels.kinematic; the module runs without Drake."""

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from drakeft.kernels import kinematic as kk
from drakeft.online.kinematic import (
    FiniteTimeKinematicLaw,
    GradientKinematicLaw,
    KinematicRLSLaw,
    KinematicSampleFilter,
)
from drakeft.systems.kinematic import (
    FiniteTimeKinematicEstimator,
    GradientKinematicEstimator,
    KinematicFilter,
    KinematicRLSEstimator,
    PositionKinematicEstimator,
)

ROOT = Path(__file__).resolve().parents[2]
H = 1e-3
NUM = 6
STEPS = 60


def _samples(rng, form, steps=STEPS):
    """(S, y) per step for ``form``, with a non-finite sample at step 7."""
    theta = rng.normal(size=NUM) * 0.2
    out = []
    for k in range(steps):
        W = rng.normal(size=(3, NUM))
        x0 = rng.normal(size=3)
        x = W @ theta + x0 + 1e-3 * rng.normal(size=3)
        if form == "position":
            S, y = np.column_stack([W, x0]).ravel(), x
        else:
            S, y = W.ravel(), W @ theta + 1e-3 * rng.normal(size=3)
        if k == 7:
            y = y.copy()
            y[1] = np.nan
        out.append((S, y))
    return out


def _run_block(dut, samples):
    """The block's discrete state after each step (EvalUniquePeriodicDiscreteUpdate)."""
    context = dut.CreateDefaultContext()
    rows = []
    for S, y in samples:
        dut.get_input_port_regressor().FixValue(context, S)
        dut.get_input_port_measurement().FixValue(context, y)
        context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(context))
        xd = context.get_discrete_state()
        rows.append([xd.get_vector(i).CopyToVector() for i in range(xd.num_groups())])
    information = dut.get_output_port_information().Eval(context)
    return rows, information


def _run_law(law, samples, rls=False):
    state = law.initial_state()
    count = 0.0
    rows = []
    for S, y in samples:
        args = [state["theta"], state["info"], S, y]
        args += [state["excitation"], state["residual"]]
        if rls:
            args.append(state["prior"])
        if not law.update(*args):
            count += 1.0
        row = [state["theta"], state["excitation"], state["residual"]]
        row += [np.array([count]), state["info"]]
        if rls:
            row.append(state["prior"])
        rows.append([v.copy() for v in row])
    return rows, law.information(state["theta"], state["info"])


CASES = [
    (
        "ft implicit",
        lambda: FiniteTimeKinematicEstimator(NUM, 0.5, 0.015, np.full(NUM, 0.1), H),
        lambda: FiniteTimeKinematicLaw(NUM, 0.5, 0.015, np.full(NUM, 0.1), H),
        "filtered",
    ),
    (
        "ft explicit",
        lambda: FiniteTimeKinematicEstimator(
            NUM, 0.5, 0.015, np.full(NUM, 0.1), H, "explicit"
        ),
        lambda: FiniteTimeKinematicLaw(
            NUM, 0.5, 0.015, np.full(NUM, 0.1), H, "explicit"
        ),
        "filtered",
    ),
    (
        "position",
        lambda: PositionKinematicEstimator(NUM, 0.5, 0.015, np.full(NUM, 0.1), H),
        lambda: FiniteTimeKinematicLaw(
            NUM, 0.5, 0.015, np.full(NUM, 0.1), H, form="position"
        ),
        "position",
    ),
    (
        "position explicit",
        lambda: FiniteTimeKinematicEstimator(
            NUM, 0.5, 0.015, np.full(NUM, 0.1), H, "explicit", form="position"
        ),
        lambda: FiniteTimeKinematicLaw(
            NUM, 0.5, 0.015, np.full(NUM, 0.1), H, "explicit", "position"
        ),
        "position",
    ),
    (
        "gradient",
        lambda: GradientKinematicEstimator(NUM, 300.0, 0.015, np.full(NUM, 0.1), H),
        lambda: GradientKinematicLaw(NUM, 300.0, 0.015, np.full(NUM, 0.1), H),
        "filtered",
    ),
    (
        "rls position",
        lambda: KinematicRLSEstimator(NUM, 5.0, np.full(NUM, 0.1), H, 1e3, 1e4),
        lambda: KinematicRLSLaw(NUM, 5.0, np.full(NUM, 0.1), H, 1e3, 1e4),
        "position",
    ),
    (
        "rls filtered",
        lambda: KinematicRLSEstimator(
            NUM, 5.0, np.full(NUM, 0.1), H, 1e3, form="filtered"
        ),
        lambda: KinematicRLSLaw(NUM, 5.0, np.full(NUM, 0.1), H, 1e3, form="filtered"),
        "filtered",
    ),
]


@pytest.mark.parametrize("name, block, law, form", CASES, ids=[c[0] for c in CASES])
def test_plain_law_equals_the_block_exactly(name, block, law, form):
    samples = _samples(np.random.default_rng(11), form)
    dut = block()
    assert dut.form == form
    got, info_block = _run_block(dut, samples)
    want, info_law = _run_law(law(), samples, rls=name.startswith("rls"))
    assert len(got) == len(want) == STEPS
    for k, (a, b) in enumerate(zip(got, want, strict=True)):
        assert len(a) == len(b)
        for u, v in zip(a, b, strict=True):
            assert np.array_equal(u, v), (name, k)
    assert np.array_equal(info_block, info_law)
    # The non-finite sample was held and counted, and the law moved.
    assert got[-1][3][0] == 1.0
    assert not np.array_equal(got[-1][0], np.full(NUM, 0.1))


def test_position_estimator_is_the_ft_block_in_position_form():
    dut = PositionKinematicEstimator(NUM, 0.5, 0.015, np.zeros(NUM), H)
    assert isinstance(dut, FiniteTimeKinematicEstimator)
    assert dut.form == "position" and dut.law.centered
    names = [dut.get_input_port(i).get_name() for i in range(dut.num_input_ports())]
    assert names == ["position_regressor", "measured_position"]
    with pytest.raises(ValueError, match="form must be one of"):
        FiniteTimeKinematicEstimator(NUM, 0.5, 0.015, np.zeros(NUM), H, form="x")
    with pytest.raises(ValueError, match="discretization must be"):
        FiniteTimeKinematicLaw(NUM, 0.5, 0.015, np.zeros(NUM), H, "midpoint")


def test_flipped_sign_reaches_the_law():
    dut = FiniteTimeKinematicEstimator(NUM, 0.5, 0.015, np.zeros(NUM), H)
    dut._sign = -1.0
    assert dut.law.sign == -1.0


def test_in_place_kernels_equal_the_returning_kernels():
    rng = np.random.default_rng(3)
    for law in (kk.LAW_FT_IMPLICIT, kk.LAW_FT_EXPLICIT, kk.LAW_GRADIENT):
        theta = rng.normal(size=NUM)
        info = np.zeros(NUM * NUM + NUM)
        for S, y in _samples(rng, "filtered", 20):
            ok, t2, i2, lam, res = kk.estimator_update(
                theta, info, S, y, 0.99, 1e-3, 5e-4, law, 1.0
            )
            lam_io, res_io = np.zeros(1), np.zeros(1)
            theta_io, info_io = theta.copy(), info.copy()
            assert ok == kk.estimator_update_into(
                theta_io, info_io, S, y, 0.99, 1e-3, 5e-4, law, 1.0, lam_io, res_io
            )
            if ok:
                assert np.array_equal(theta_io, t2) and np.array_equal(info_io, i2)
                assert lam_io[0] == lam and res_io[0] == res
                theta, info = t2, i2
            else:
                assert np.array_equal(theta_io, theta)
                assert np.array_equal(info_io, info)


def test_sample_filter_equals_the_block_exactly():
    rng = np.random.default_rng(4)
    dut = KinematicFilter(NUM, 0.01, H)
    context = dut.CreateDefaultContext()
    plain = KinematicSampleFilter(NUM, 0.01, H)
    first = (rng.normal(size=3 * (NUM + 1)), rng.normal(size=3))
    dut.get_input_port_position_regressor().FixValue(context, first[0])
    dut.get_input_port_measured_position().FixValue(context, first[1])
    # The initialization event, then steps, block and plain class side by side.
    dut.ExecuteInitializationEvents(context)
    _, internal, Rf, xf = plain.initialize(*first)
    assert np.array_equal(dut.get_output_port_filtered_regressor().Eval(context), Rf)
    count = 0.0
    for k in range(40):
        Wa, x = rng.normal(size=3 * (NUM + 1)), rng.normal(size=3)
        if k == 5:
            x[0] = np.inf
        dut.get_input_port_position_regressor().FixValue(context, Wa)
        dut.get_input_port_measured_position().FixValue(context, x)
        context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(context))
        if not plain.update(internal, Wa, x, Rf, xf):
            count += 1.0
        assert np.array_equal(
            dut.get_output_port_filtered_regressor().Eval(context), Rf
        )
        assert np.array_equal(dut.get_output_port_filtered_velocity().Eval(context), xf)
        assert dut.get_output_port_rejected_count().Eval(context)[0] == count
    assert count == 1.0


def test_online_kinematic_runs_without_drake():
    """The module (and drakeft.kernels) imports and steps with pydrake blocked;
    loaded by path, as drakeft.online's __init__ may still import Drake."""
    script = textwrap.dedent(
        f"""
        import importlib.abc, importlib.util, sys

        class _NoDrake(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in ("pydrake", "drake"):
                    raise ImportError(name)
                return None

        sys.meta_path.insert(0, _NoDrake())
        spec = importlib.util.spec_from_file_location(
            "online_kinematic", {str(ROOT / "drakeft/online/kinematic.py")!r}
        )
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        import numpy as np

        law = mod.FiniteTimeKinematicLaw(2, 0.5, 0.015, np.zeros(2))
        s = law.initial_state()
        S = np.arange(6.0)
        assert law.update(s["theta"], s["info"], S, np.ones(3), s["excitation"],
                          s["residual"])
        assert not any(m.split(".")[0] == "pydrake" for m in sys.modules)
        print("ok", s["theta"].tolist())
        """
    )
    out = subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("ok")


def test_filter_with_a_chain_equals_regressor_then_filter():
    """KinematicFilter(chain=...) reads the joint state and gives, bit for bit,
    the outputs of KinematicRegressor feeding a KinematicFilter."""
    from drakeft.kinematics import BAXTER_DH
    from drakeft.systems.kinematic import KinematicRegressor

    rng = np.random.default_rng(8)
    h = BAXTER_DH.num_parameters
    regressor = KinematicRegressor(BAXTER_DH)
    reg_context = regressor.CreateDefaultContext()
    plain = KinematicFilter(h, 0.01, H)
    fused = KinematicFilter(h, 0.01, H, chain=BAXTER_DH)
    names = [fused.get_input_port(i).get_name() for i in range(2)]
    assert names == ["estimated_state", "measured_position"]
    with pytest.raises(RuntimeError, match="no position_regressor"):
        fused.get_input_port_position_regressor()
    with pytest.raises(ValueError, match="unknowns"):
        KinematicFilter(h + 1, 0.01, H, chain=BAXTER_DH)
    contexts = [plain.CreateDefaultContext(), fused.CreateDefaultContext()]

    def fix(state, x):
        regressor.get_input_port_estimated_state().FixValue(reg_context, state)
        Wa = regressor.get_output_port_position_regressor().Eval(reg_context)
        plain.get_input_port_position_regressor().FixValue(contexts[0], Wa)
        fused.get_input_port_estimated_state().FixValue(contexts[1], state)
        for dut, context in zip((plain, fused), contexts, strict=True):
            dut.get_input_port_measured_position().FixValue(context, x)

    fix(rng.normal(size=2 * BAXTER_DH.num_joints), rng.normal(size=3))
    for dut, context in zip((plain, fused), contexts, strict=True):
        dut.ExecuteInitializationEvents(context)
    for _ in range(30):
        fix(rng.normal(size=2 * BAXTER_DH.num_joints), rng.normal(size=3))
        for dut, context in zip((plain, fused), contexts, strict=True):
            context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(context))
        a, b = (c.get_discrete_state() for c in contexts)
        for i in range(a.num_groups()):
            assert np.array_equal(
                a.get_vector(i).CopyToVector(), b.get_vector(i).CopyToVector()
            )
