"""One block per role (issue 19, item 5) and the one linear-algebra module
(item 1), for the estimators and the identification: helper "est"'s tests.

- EstimatorSystem with ``time_step=None`` (measured steps) runs the estimator at
  a Simulator's stamps with h the time since the previous update, as the log
  replay needs; LogEstimatorSystem is that block.
- The named specialisations and numpy helpers of drakeft.kernels.linalg against
  numpy's closed forms.
"""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drakeft.identification.online import LogEstimatorSystem
from drakeft.kernels import linalg
from drakeft.online.estimators import FiniteTimeEstimator, RlsEstimator
from drakeft.systems.estimators import EstimatorSystem


def _replay(dut, S, y, times):
    """Advances a diagram of dut alone through ``times``, the inputs of sample
    k fixed before the per-step update at times[k]."""
    builder = DiagramBuilder()
    builder.AddSystem(dut)
    simulator = Simulator(builder.Build())
    context = dut.GetMyContextFromRoot(simulator.get_mutable_context())
    for k in range(len(times) - 1):
        dut.get_input_port_regressor().FixValue(context, S[k].reshape(-1))
        dut.get_input_port_torque().FixValue(context, y[k])
        simulator.AdvanceTo(times[k + 1])
    return context


@pytest.mark.parametrize("make", [
    lambda p, n: FiniteTimeEstimator(p, n, forgetting=0.7, initial_information=1e-3),
    lambda p, n: RlsEstimator(p, n, forgetting=0.3),
])  # fmt: skip
def test_measured_steps_are_the_estimator_at_the_stamps(make):
    rng = np.random.default_rng(7)
    n, p = 2, 3
    times = np.concatenate([[0.0], np.cumsum(rng.uniform(1e-3, 9e-3, 12))])
    S = rng.standard_normal((times.size, n, p))
    y = rng.standard_normal((times.size, n))
    S[4] = np.nan  # rejected by the estimator, counted
    dut = EstimatorSystem(make(p, n), time_step=None)
    assert dut.time_step is None
    assert not dut.HasAnyDirectFeedthrough()
    context = _replay(dut, S, y, times)
    # the oracle: the same estimator stepped by hand; the first update only
    # records its time, update k (k >= 1) is sample k with h = t_k - t_{k-1}
    oracle = make(p, n)
    state = oracle.initial_state()
    updates = 0
    for k in range(1, times.size - 1):
        updates += bool(oracle.step(state, times[k] - times[k - 1], S[k], y[k]))
    np.testing.assert_array_equal(
        dut.get_output_port_estimated_parameters().Eval(context),
        oracle.estimate(state),
    )
    np.testing.assert_array_equal(dut.estimator_state(context), state)
    status = dut.get_output_port_status().Eval(context)
    np.testing.assert_array_equal(status, [oracle.rejected(state), updates])
    assert status[0] >= 1


def test_log_estimator_system_is_the_measured_estimator_system():
    dut = LogEstimatorSystem(FiniteTimeEstimator(3, 2))
    assert isinstance(dut, EstimatorSystem)
    assert dut.time_step is None
    with pytest.raises(ValueError, match="time_step"):
        EstimatorSystem(FiniteTimeEstimator(3, 2), 0.0)


def _spd(rng, n):
    A = rng.standard_normal((n, n))
    return A @ A.T + n * np.eye(n)


def test_cholesky4_and_its_inverse_match_numpy():
    rng = np.random.default_rng(3)
    A = _spd(rng, 4)
    L = np.zeros((4, 4))
    assert linalg.cholesky4(A, L)
    np.testing.assert_allclose(L, np.linalg.cholesky(A), rtol=1e-12)
    out, tmp = np.zeros((4, 4)), np.zeros((4, 4))
    linalg.inverse_from_cholesky4(L, out, tmp)
    np.testing.assert_allclose(out, np.linalg.inv(A), rtol=1e-10)
    assert not linalg.cholesky4(-A, L)  # not positive definite
    A[1, 1] = np.nan
    assert not linalg.cholesky4(A, L)  # not finite


def test_cholesky_solve_inplace_matches_numpy():
    rng = np.random.default_rng(4)
    G = _spd(rng, 5)
    R = rng.standard_normal((5, 3))
    expected = np.linalg.solve(G, R)
    linalg.cholesky_solve_inplace(G.copy(), R)
    np.testing.assert_allclose(R, expected, rtol=1e-10)


def test_jacobi_scaled_solves_match_numpy():
    rng = np.random.default_rng(5)
    G = np.stack([_spd(rng, 4) * 10.0 ** rng.uniform(-3, 3) for _ in range(3)])
    b = rng.standard_normal((3, 4))
    w = rng.uniform(0.5, 2.0, 3)
    A, r = linalg.weighted_normal_equations(G, b, w)
    np.testing.assert_allclose(A, sum(wj * Gj for wj, Gj in zip(w, G, strict=True)))
    np.testing.assert_allclose(r, w @ b)
    x = np.linalg.solve(A, r)
    np.testing.assert_allclose(linalg.jacobi_scaled_cholesky_solve(A, r), x, rtol=1e-9)
    np.testing.assert_allclose(
        linalg.jacobi_scaled_ridge_solve(A, r, 0.0), x, rtol=1e-9
    )
    # the ridge is on the Jacobi-scaled system: (A + ridge D^2) x = r
    d2 = np.diag(A)
    np.testing.assert_allclose(
        linalg.jacobi_scaled_ridge_solve(A, r, 0.1),
        np.linalg.solve(A + 0.1 * np.diag(d2), r),
        rtol=1e-9,
    )


def test_column_scale_is_a_public_cached_attribute():
    from drakeft.identification import IdentificationModel

    model = IdentificationModel("panda")
    scale = model.column_scale
    assert scale is model.column_scale  # computed once
    assert scale.shape == (model.base.num_base,) and np.all(scale > 0)


def test_old_module_names_re_export_the_package():
    """drakeft.online.dynamic_estimators (the old module) and the package
    drakeft.online.estimators give the same classes, one per law module."""
    import importlib

    from drakeft.online import dynamic_estimators as old
    from drakeft.online import estimators as new

    for name in new.__all__:
        assert getattr(new, name).__name__ == name
    for name in old.__all__:
        cls = getattr(old, name)
        assert cls is getattr(new, name)
        module = importlib.import_module(cls.__module__)
        assert module.__name__.startswith("drakeft.online.estimators.")
