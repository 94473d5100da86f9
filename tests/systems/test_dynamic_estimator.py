"""Tests of DynamicFiniteTimeEstimator (eqs. 13, 17-23) without a Simulator."""

import numpy as np
import pytest
from pydrake.multibody.tree import MultibodyForces

from drakeft.excitation import FourierExcitation
from drakeft.experiments.dynamic import repo_root
from drakeft.systems.dynamic_estimator import (
    DynamicFiniteTimeEstimator,
    information_step,
)

H = 1e-3


@pytest.fixture(scope="module")
def model(baxter_model):
    m = baxter_model
    return m.plant, m.regressor, m.base, m.phi_r


def inverse_dynamics(plant, context, q, v, vdot):
    """tau = M vdot + C v + g from the plant (CalcInverseDynamics + gravity)."""
    plant.SetPositions(context, q)
    plant.SetVelocities(context, v)
    forces = MultibodyForces(plant)
    plant.CalcForceElementsContribution(context, forces)
    return plant.CalcInverseDynamics(context, vdot, forces)


def run(dut, samples):
    """Feeds (x, vdot, tau) samples through successive discrete updates."""
    context = dut.CreateDefaultContext()
    for x, vdot, tau in samples:
        dut.get_input_port_estimated_state().FixValue(context, x)
        dut.get_input_port_generalized_acceleration().FixValue(context, vdot)
        dut.get_input_port_actuation().FixValue(context, tau)
        context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(context))
        context.SetTime(context.get_time() + H)
    return context


def test_exact_data_converges_to_the_base_parameters(model):
    plant, regressor, base, phi_r = model
    path = repo_root() / "diagrams" / "dynamic_excitation.yaml"
    excitation = FourierExcitation.load(path)
    context = plant.CreateDefaultContext()
    samples = []
    for t in np.arange(0.0, 9.0, H):
        q, v, a = excitation.evaluate(t)
        samples.append(
            (np.concatenate([q, v]), a, inverse_dynamics(plant, context, q, v, a))
        )
    dut = DynamicFiniteTimeEstimator(
        regressor, base, forgetting=2.0, initial_information=1.0, time_step=H
    )
    assert not dut.HasAnyDirectFeedthrough()
    ctx = run(dut, samples)
    qb = dut.get_output_port_estimated_parameters().Eval(ctx)
    assert np.linalg.norm(qb - phi_r) / np.linalg.norm(phi_r) < 1e-6
    U = dut.get_output_port_information_matrix().Eval(ctx).reshape(phi_r.size, -1)
    B = dut.get_output_port_information_vector().Eval(ctx)
    # the discretization keeps B_c = U_c Phi_r with exact data
    assert np.linalg.norm(U @ phi_r - B) <= 1e-9 * np.linalg.norm(B)
    lam_min = dut.get_output_port_excitation().Eval(ctx)[0]
    np.testing.assert_allclose(lam_min, np.linalg.eigvalsh(U)[0], rtol=1e-9)
    assert lam_min > 0
    held, decay = dut.get_output_port_status().Eval(ctx)
    assert held == 0
    np.testing.assert_allclose(decay, np.exp(-2.0 * H * len(samples)), rtol=1e-9)


def test_information_step_matches_the_closed_form():
    rng = np.random.default_rng(0)
    p = 12
    U = rng.standard_normal((p, p))
    U = U @ U.T
    B = rng.standard_normal(p)
    S = rng.standard_normal((3, p))
    tau = rng.standard_normal(3)
    U1, B1, x, rcond = information_step(U, B, S, tau, 0.9, 1e-3, 0.5)
    np.testing.assert_allclose(U1, 0.9 * U + 1e-3 * S.T @ S, rtol=1e-14)
    np.testing.assert_allclose(B1, 0.9 * B + 1e-3 * S.T @ tau, rtol=1e-14)
    np.testing.assert_allclose(x, np.linalg.solve(U1 + 0.5 * np.eye(p), B1), rtol=1e-10)
    assert 0 < rcond <= 1
    _, _, x, rcond = information_step(-np.eye(p), B, S * 0, tau, 1.0, 1e-3, 0.5)
    assert rcond == -1 and np.isnan(x).all()


def test_singular_information_holds_and_never_goes_non_finite(model):
    plant, regressor, base, phi_r = model
    context = plant.CreateDefaultContext()
    q, v, a = np.full(7, 0.2), np.full(7, 0.1), np.full(7, 0.3)
    tau = inverse_dynamics(plant, context, q, v, a)
    x = np.concatenate([q, v])
    # One configuration only: U_c has rank <= 7 of 43. With fast forgetting the
    # regularization e^{-delta t} eta vanishes and the solve must be refused.
    dut = DynamicFiniteTimeEstimator(regressor, base, forgetting=50.0, time_step=H)
    ctx = run(dut, [(x, a, tau)] * 1500)
    qb = dut.get_output_port_estimated_parameters().Eval(ctx)
    held, decay = dut.get_output_port_status().Eval(ctx)
    assert np.isfinite(qb).all()
    assert held > 0
    assert decay < 1e-30
    # Non-finite inputs are skipped and counted, the state stays finite.
    before = held
    ctx2 = run(dut, [(x * np.nan, a, tau)] * 3)
    held2, _ = dut.get_output_port_status().Eval(ctx2)
    assert held2 >= 3
    assert np.isfinite(dut.get_output_port_estimated_parameters().Eval(ctx2)).all()
    assert before > 0


def test_bad_arguments_raise(model):
    plant, regressor, base, _ = model
    for kwargs, text in (
        (dict(forgetting=0.0), "forgetting"),
        (dict(initial_information=-1.0), "initial_information"),
        (dict(time_step=float("nan")), "time_step"),
    ):
        with pytest.raises(ValueError, match=text):
            DynamicFiniteTimeEstimator(regressor, base, **kwargs)
