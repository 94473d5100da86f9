"""Tests of AccelerationRegressor and FilteredRegressor without a Simulator."""

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import MultibodyForces

from drakeft.dynamics import (
    BaseParameters,
    DynamicRegressor,
    InertialRegressor,
    JointModel,
    MomentumFilter,
)
from drakeft.models import add_baxter
from drakeft.systems.friction import set_joint_terms
from drakeft.systems.regressors import AccelerationRegressor, FilteredRegressor

TERMS = JointModel(viscous=True, coulomb=True, armature=True, coulomb_velocity=0.05)
FC = np.linspace(0.5, 0.05, 7)


@pytest.fixture(scope="module")
def model():
    plant = MultibodyPlant(0.0)
    add_baxter(plant)
    names = [
        plant.get_joint_actuator(a).joint().name()
        for a in plant.GetJointActuatorIndices()
    ]
    set_joint_terms(
        plant, names, viscous=np.linspace(1, 0.1, 7), armature=np.full(7, 0.01)
    )
    plant.Finalize()
    inertial = InertialRegressor(plant)
    dyn = DynamicRegressor(inertial, TERMS)
    base = BaseParameters.from_regressor(dyn)
    phi = dyn.parameters(plant.CreateDefaultContext(), coulomb=FC)
    return plant, inertial, dyn, base, base.project(phi)


def test_acceleration_regressor_matches_the_plant(model):
    plant, inertial, dyn, base, phi_r = model
    dut = AccelerationRegressor(inertial, base, TERMS)
    assert dut.num_parameters == base.num_base == 62
    context = dut.CreateDefaultContext()
    plant_context = plant.CreateDefaultContext()
    Q, V, A = dyn.sample_states(20, seed=3)
    for q, v, a in zip(Q, V, A, strict=True):
        tau_in = np.random.default_rng(0).standard_normal(7)
        dut.get_input_port_estimated_state().FixValue(context, np.concatenate([q, v]))
        dut.get_input_port_generalized_acceleration().FixValue(context, a)
        dut.get_input_port_actuation().FixValue(context, tau_in)
        S = dut.get_output_port_regressor().Eval(context).reshape(7, -1)
        plant.SetPositions(plant_context, q)
        plant.SetVelocities(plant_context, v)
        forces = MultibodyForces(plant)
        plant.CalcForceElementsContribution(plant_context, forces)
        tau = plant.CalcInverseDynamics(plant_context, a, forces) + FC * np.tanh(
            v / 0.05
        )
        np.testing.assert_allclose(S @ phi_r, tau, rtol=1e-10, atol=1e-10)
        np.testing.assert_array_equal(
            dut.get_output_port_torque().Eval(context), tau_in
        )
    # non-finite state: NaN regressor (the estimator holds and counts it)
    dut.get_input_port_estimated_state().FixValue(context, np.full(14, np.nan))
    assert np.all(np.isnan(dut.get_output_port_regressor().Eval(context)))


def test_acceleration_regressor_without_terms_is_the_inertial_base(model):
    plant, inertial, _, _, _ = model
    base = BaseParameters.from_regressor(inertial)
    dut = AccelerationRegressor(inertial, base)
    context = dut.CreateDefaultContext()
    q, v, a = (np.linspace(-1, 1, 7) * s for s in (0.5, 1.0, 2.0))
    dut.get_input_port_estimated_state().FixValue(context, np.concatenate([q, v]))
    dut.get_input_port_generalized_acceleration().FixValue(context, a)
    dut.get_input_port_actuation().FixValue(context, np.zeros(7))
    np.testing.assert_array_equal(
        dut.get_output_port_regressor().Eval(context),
        base.reduce(inertial.regressor(q, v, a)).ravel(),
    )


def test_filtered_regressor_is_the_momentum_filter_on_its_state(model):
    _, _, dyn, base, phi_r = model
    h, tc = 5e-4, 0.01
    dut = FilteredRegressor(dyn, base, time_constant=tc, time_step=h)
    assert not dut.HasAnyDirectFeedthrough()
    ref = MomentumFilter(dyn, base, time_constant=tc, time_step=h)
    state = ref.initial_state()
    context = dut.CreateDefaultContext()
    rng = np.random.default_rng(1)
    q = rng.uniform(-0.5, 0.5, 7)
    for _ in range(20):
        v = rng.standard_normal(7)
        q = q + h * v
        tau = rng.standard_normal(7)
        dut.get_input_port_estimated_state().FixValue(context, np.concatenate([q, v]))
        dut.get_input_port_actuation().FixValue(context, tau)
        context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(context))
        ref.step(state, q, v, tau)
        np.testing.assert_array_equal(
            dut.get_output_port_regressor().Eval(context), ref.regressor(state).ravel()
        )
        np.testing.assert_array_equal(
            dut.get_output_port_torque().Eval(context), ref.torque(state)
        )
    assert np.abs(ref.regressor(state)).max() > 0
    dut.get_input_port_actuation().FixValue(context, np.full(7, np.nan))
    context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(context))
    assert dut.get_output_port_rejected_count().Eval(context)[0] == 1


def test_bad_arguments(model):
    _, inertial, dyn, base, _ = model
    with pytest.raises(ValueError, match="time_constant must be >= 2 time_steps"):
        FilteredRegressor(dyn, base, time_constant=1e-3, time_step=1e-3)
    with pytest.raises(ValueError, match="standard parameters"):
        AccelerationRegressor(inertial, base)  # base of the 91-parameter model
    with pytest.raises(ValueError, match="only with an InertialRegressor"):
        AccelerationRegressor(dyn, base, TERMS)
    with pytest.raises(ValueError, match="InertialRegressor or DynamicRegressor"):
        FilteredRegressor("x", time_constant=1.0, time_step=1e-3)
