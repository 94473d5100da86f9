"""Tests of the plant-side joint terms: CoulombFriction and set_joint_terms."""

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import MultibodyForces

from drakeft.models import add_baxter
from drakeft.systems.friction import CoulombFriction, set_joint_terms


def _names(plant):
    return [
        plant.get_joint_actuator(a).joint().name()
        for a in plant.GetJointActuatorIndices()
    ]


def test_coulomb_friction_closed_form():
    fc = np.array([0.5, 0.2, 0.0])
    fo = np.array([0.1, -0.1, 0.3])
    dut = CoulombFriction(fc, 0.05, offset=fo, num_positions=4, num_velocities=4,
                          velocity_indices=[0, 2, 3])  # fmt: skip
    assert dut.HasDirectFeedthrough(0, 0) and dut.HasDirectFeedthrough(1, 0)
    context = dut.CreateDefaultContext()
    rng = np.random.default_rng(0)
    for _ in range(20):
        tau, x = rng.standard_normal(3), rng.standard_normal(8) * 0.1
        dut.get_input_port_actuation().FixValue(context, tau)
        dut.get_input_port_estimated_state().FixValue(context, x)
        v = x[4:][[0, 2, 3]]
        expected = tau - fc * np.tanh(v / 0.05) - fo
        np.testing.assert_allclose(
            dut.get_output_port_actuation().Eval(context), expected, rtol=1e-15
        )
        np.testing.assert_allclose(dut.friction(v), tau - expected, rtol=1e-14)
    with pytest.raises(ValueError, match="coulomb must be"):
        CoulombFriction([-1.0], 0.05)
    with pytest.raises(ValueError, match="coulomb_velocity"):
        CoulombFriction([1.0], 0.0)
    with pytest.raises(ValueError, match="velocity_indices"):
        CoulombFriction([1.0, 1.0], 0.1, velocity_indices=[0, 5])
    with pytest.raises(ValueError, match="offset"):
        CoulombFriction([1.0], 0.1, offset=[1.0, 2.0])


def test_set_joint_terms_reflected_inertia_and_damping():
    """Drake adds rotor_inertia * gear_ratio^2 to the mass-matrix diagonal and
    applies -d v through the force elements."""
    bare = MultibodyPlant(0.0)
    add_baxter(bare)
    bare.Finalize()
    plant = MultibodyPlant(0.0)
    add_baxter(plant)
    d = np.linspace(0.1, 2.0, 7)
    ia = np.linspace(0.5, 0.01, 7)
    ratio = np.linspace(5.0, 100.0, 7)
    set_joint_terms(plant, _names(plant), viscous=d, armature=ia, gear_ratio=ratio)
    plant.Finalize()
    for a in plant.GetJointActuatorIndices():
        act = plant.get_joint_actuator(a)
        i = int(a)
        assert act.default_gear_ratio() == ratio[i]
        np.testing.assert_allclose(act.default_rotor_inertia(), ia[i] / ratio[i] ** 2)
    rng = np.random.default_rng(2)
    c, cb = plant.CreateDefaultContext(), bare.CreateDefaultContext()
    for _ in range(5):
        q, v = rng.uniform(-1, 1, 7), rng.standard_normal(7)
        for p, ctx in ((plant, c), (bare, cb)):
            p.SetPositions(ctx, q)
            p.SetVelocities(ctx, v)
        np.testing.assert_allclose(
            plant.CalcMassMatrix(c) - bare.CalcMassMatrix(cb), np.diag(ia), atol=1e-12
        )
        f, fb = MultibodyForces(plant), MultibodyForces(bare)
        plant.CalcForceElementsContribution(c, f)
        bare.CalcForceElementsContribution(cb, fb)
        np.testing.assert_allclose(
            f.generalized_forces() - fb.generalized_forces(), -d * v, atol=1e-12
        )


def test_set_joint_terms_bad_input():
    plant = MultibodyPlant(0.0)
    add_baxter(plant)
    names = _names(plant)
    with pytest.raises(ValueError, match="no joint named"):
        set_joint_terms(plant, ["nope"], viscous=[1.0])
    with pytest.raises(ValueError, match="viscous must be 7"):
        set_joint_terms(plant, names, viscous=[1.0, 2.0])
    with pytest.raises(ValueError, match="armature must be"):
        set_joint_terms(plant, names, armature=-1.0)
    with pytest.raises(ValueError, match="gear_ratio must be > 0"):
        set_joint_terms(plant, names, armature=1.0, gear_ratio=0.0)
    plant.Finalize()
    with pytest.raises(ValueError, match="unfinalized"):
        set_joint_terms(plant, names, viscous=1.0)
