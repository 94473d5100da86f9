"""Tests of drakeft.systems.estimators.EstimatorSystem without a Simulator, and
of the generic path (AccelerationRegressor -> EstimatorSystem) against the fused
paper block DynamicFiniteTimeEstimator."""

import numpy as np
import pytest
from pydrake.multibody.tree import MultibodyForces

from drakeft.dynamics import BaseParameters, InertialRegressor
from drakeft.excitation import FourierExcitation
from drakeft.experiments.dynamic import repo_root
from drakeft.models import make_baxter_plant
from drakeft.online.estimators import FiniteTimeEstimator
from drakeft.systems.dynamic_estimator import DynamicFiniteTimeEstimator
from drakeft.systems.estimators import EstimatorSystem
from drakeft.systems.regressors import AccelerationRegressor

H = 1e-3


def test_wrapper_runs_the_estimator_on_its_discrete_state():
    rng = np.random.default_rng(0)
    n, p = 3, 4
    phi = rng.standard_normal(p)
    estimator = FiniteTimeEstimator(p, n, forgetting=1.0, initial_information=0.1)
    dut = EstimatorSystem(estimator, H)
    assert not dut.HasAnyDirectFeedthrough()
    names = [dut.get_output_port(i).get_name() for i in range(dut.num_output_ports())]
    assert names == [
        "estimated_parameters",
        "excitation",
        "status",
        "information_matrix",
        "information_vector",
    ]
    context = dut.CreateDefaultContext()
    state = estimator.initial_state()
    for _ in range(30):
        S = rng.standard_normal((n, p))
        y = S @ phi
        dut.get_input_port_regressor().FixValue(context, S.ravel())
        dut.get_input_port_torque().FixValue(context, y)
        context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(context))
        estimator.step(state, H, S, y)
    np.testing.assert_array_equal(
        dut.get_output_port_estimated_parameters().Eval(context),
        estimator.estimate(state),
    )
    np.testing.assert_array_equal(dut.estimator_state(context), state)
    assert dut.get_output_port_excitation().Eval(context)[0] == pytest.approx(
        estimator.excitation(state)
    )
    np.testing.assert_array_equal(
        dut.get_output_port_information_matrix().Eval(context),
        estimator.information_matrix(state).ravel(),
    )
    assert dut.get_output_port_status().Eval(context)[0] == 0
    # a bad sample is held and counted in status[0]
    before = dut.get_output_port_estimated_parameters().Eval(context).copy()
    dut.get_input_port_torque().FixValue(context, np.full(n, np.nan))
    context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(context))
    np.testing.assert_array_equal(
        dut.get_output_port_estimated_parameters().Eval(context), before
    )
    assert dut.get_output_port_status().Eval(context)[0] == 1


class _Minimal:
    """The protocol's required members only (no status, no information)."""

    num_parameters, num_outputs, state_size = 1, 1, 2

    def initial_state(self):
        return np.zeros(2)

    def step(self, state, h, S, y):
        state[0] += h * S[0, 0] * (y[0] - S[0, 0] * state[0])
        return True

    def estimate(self, state):
        return state[:1]

    def excitation(self, state):
        return 0.0

    def rejected(self, state):
        return int(state[1])


def test_wrapper_adapts_to_the_estimator_and_rejects_non_estimators():
    dut = EstimatorSystem(_Minimal(), 0.1)
    assert dut.num_output_ports() == 3
    context = dut.CreateDefaultContext()
    assert dut.get_output_port_status().Eval(context).tolist() == [0.0]
    with pytest.raises(ValueError, match="no information_matrix"):
        dut.get_output_port_information_matrix()
    with pytest.raises(ValueError, match="lacks"):
        EstimatorSystem(object(), 0.1)
    with pytest.raises(ValueError, match="time_step"):
        EstimatorSystem(_Minimal(), -1.0)


def test_generic_path_is_bitwise_the_fused_block():
    """AccelerationRegressor + EstimatorSystem(FiniteTimeEstimator) gives the
    same bits as DynamicFiniteTimeEstimator on 2 s of exact data."""
    plant = make_baxter_plant()
    regressor = InertialRegressor(plant)
    base = BaseParameters.from_regressor(regressor)
    excitation = FourierExcitation.load(
        repo_root() / "diagrams" / "dynamic_excitation.yaml"
    )
    context = plant.CreateDefaultContext()
    ref = DynamicFiniteTimeEstimator(regressor, base, time_step=H)
    reg = AccelerationRegressor(regressor, base)
    dut = EstimatorSystem(FiniteTimeEstimator(base.num_base, 7), H)
    rc, gc, dc = (s.CreateDefaultContext() for s in (ref, reg, dut))
    for t in np.arange(0.0, 2.0, H):
        q, v, a = excitation.evaluate(t)
        plant.SetPositions(context, q)
        plant.SetVelocities(context, v)
        forces = MultibodyForces(plant)
        plant.CalcForceElementsContribution(context, forces)
        tau = plant.CalcInverseDynamics(context, a, forces)
        x = np.concatenate([q, v])
        for system, ctx in ((ref, rc), (reg, gc)):
            system.get_input_port_estimated_state().FixValue(ctx, x)
            system.get_input_port_generalized_acceleration().FixValue(ctx, a)
            system.get_input_port_actuation().FixValue(ctx, tau)
        dut.get_input_port_regressor().FixValue(
            dc, reg.get_output_port_regressor().Eval(gc)
        )
        dut.get_input_port_torque().FixValue(dc, reg.get_output_port_torque().Eval(gc))
        rc.SetDiscreteState(ref.EvalUniquePeriodicDiscreteUpdate(rc))
        dc.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(dc))
    for port in ("estimated_parameters", "information_matrix", "information_vector"):
        np.testing.assert_array_equal(
            dut.GetOutputPort(port).Eval(dc), ref.GetOutputPort(port).Eval(rc)
        )
    np.testing.assert_array_equal(
        dut.get_output_port_status().Eval(dc), ref.get_output_port_status().Eval(rc)
    )
