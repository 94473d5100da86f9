"""Each control law of drakeft.online.controllers is the one its LeafSystem
runs: the plain class and the block give bitwise the same torque and update
for the same inputs (issue 19, item 2)."""

from __future__ import annotations

import numpy as np
import pytest

from drakeft import online
from drakeft.systems import controllers as blocks

K1 = np.array([320.0, 185.0, 40.0, 42.0, 5.0, 10.0, 0.38])
K2 = np.array([26.0, 19.0, 3.0, 5.0, 0.4, 0.75, 0.03])
H = 5e-4
LAMBDA = 5.0


@pytest.fixture(scope="module")
def model(baxter_model):
    m = baxter_model
    return m.regressor, m.base, m.phi_r


def _inputs(rng, n=7):
    q_d = rng.uniform(-1.0, 1.0, n)
    v_d = rng.uniform(-1.0, 1.0, n)
    qdd_d = rng.uniform(-2.0, 2.0, n)
    q = q_d + 1e-2 * rng.standard_normal(n)
    v = v_d + 1e-2 * rng.standard_normal(n)
    return q, v, q_d, v_d, qdd_d


def _block_update(dut, x, xd, qdd_d, estimator=None, extra=None, ports=()):
    context = dut.CreateDefaultContext()
    dut.get_input_port_estimated_state().FixValue(context, x)
    dut.get_input_port_desired_state().FixValue(context, xd)
    dut.get_input_port_desired_acceleration().FixValue(context, qdd_d)
    if dut.get_input_port_estimator().size():
        dut.get_input_port_estimator().FixValue(context, estimator)
    for port, value in ports:
        port.FixValue(context, value)
    if extra is not None:
        context.SetDiscreteState(2, extra)
    values = dut.EvalUniquePeriodicDiscreteUpdate(context)
    return [values.get_vector(i).CopyToVector() for i in range(values.num_groups())]


@pytest.mark.parametrize("robust", ["none", "boundary_layer", "sign"])
def test_slotine_li_block_runs_the_plain_law(model, robust):
    regressor, base, phi_r = model
    rng = np.random.default_rng(0)
    kw = dict(
        K1=K1, K2=K2, adaptation_gain=20.0, lambda_=LAMBDA, time_step=H,
        robust=robust, initial_parameters=0.5 * phi_r,
    )  # fmt: skip
    law = online.SlotineLiController(regressor, base, **kw)
    dut = blocks.SlotineLiController(regressor, base, **kw)
    assert isinstance(dut.law, online.SlotineLiController)
    for _ in range(5):
        q, v, q_d, v_d, qdd_d = _inputs(rng)
        tau, phi = _block_update(
            dut, np.r_[q, v], np.r_[q_d, v_d], qdd_d, np.zeros(base.num_base)
        )
        tau_law, phi_law = law.step(q, v, q_d, v_d, qdd_d, 0.5 * phi_r)
        np.testing.assert_array_equal(tau, tau_law)
        np.testing.assert_array_equal(phi, phi_law)
        assert not np.array_equal(phi, 0.5 * phi_r)


def test_na2015_block_runs_the_plain_law(model):
    regressor, base, phi_r = model
    rng = np.random.default_rng(1)
    p = base.num_base
    kw = dict(
        K1=K1, adaptation_gain=20.0, error_gain=3.0, lambda_=LAMBDA, time_step=H,
        initial_parameters=0.5 * phi_r,
    )  # fmt: skip
    law = online.Na2015Controller(regressor, base, **kw)
    dut = blocks.Na2015Controller(regressor, base, **kw)
    assert law.information_size == dut.get_input_port_estimator().size()
    U = rng.standard_normal((p, p))
    U = U @ U.T
    info = np.concatenate([U.ravel(), U @ phi_r])
    q, v, q_d, v_d, qdd_d = _inputs(rng)
    tau, phi = _block_update(dut, np.r_[q, v], np.r_[q_d, v_d], qdd_d, info)
    tau_law, phi_law = law.step(q, v, q_d, v_d, qdd_d, 0.5 * phi_r, info)
    np.testing.assert_array_equal(tau, tau_law)
    np.testing.assert_array_equal(phi, phi_law)


def test_pid_block_runs_the_plain_law():
    rng = np.random.default_rng(2)
    kp, ki, kd = 5 * K1, 7 * K1, K1
    law = online.PidBaseline(kp=kp, ki=ki, kd=kd, time_step=H)
    dut = blocks.PidBaseline(kp=kp, ki=ki, kd=kd, time_step=H)
    q, v, q_d, v_d, qdd_d = _inputs(rng)
    integral0 = rng.standard_normal(7)
    tau, _, integral = _block_update(
        dut, np.r_[q, v], np.r_[q_d, v_d], qdd_d, extra=integral0
    )
    tau_law, integral_law = law.step(q, v, q_d, v_d, integral0)
    np.testing.assert_array_equal(tau, tau_law)
    np.testing.assert_array_equal(integral, integral_law)
    np.testing.assert_allclose(
        tau_law, -kp * (q - q_d) - ki * integral0 - kd * (v - v_d), rtol=1e-12
    )


def test_composite_block_runs_the_plain_law(model):
    regressor, base, phi_r = model
    rng = np.random.default_rng(3)
    n, p = 7, base.num_base
    kw = dict(K1=K1, lambda_=LAMBDA, time_step=H, initial_parameters=0.5 * phi_r)
    law = online.CompositeAdaptiveController(regressor, base, **kw)
    dut = blocks.CompositeAdaptiveController(regressor, base, **kw)
    assert dut.control_law.estimator is dut.law
    q, v, q_d, v_d, qdd_d = _inputs(rng)
    S = rng.standard_normal((n, p))
    y = S @ phi_r
    tau, phi, state = _block_update(
        dut, np.r_[q, v], np.r_[q_d, v_d], qdd_d, np.zeros(p),
        ports=((dut.get_input_port_regressor(), S.ravel()),
               (dut.get_input_port_torque(), y)),
    )  # fmt: skip
    phi_law, state_law, tau_law = 0.5 * phi_r, law.initial_state(), np.empty(n)
    law.step(np.r_[q, v], np.r_[q_d, v_d], qdd_d, S, y, phi_law, state_law, tau_law)
    np.testing.assert_array_equal(tau, tau_law)
    np.testing.assert_array_equal(phi, phi_law)
    np.testing.assert_array_equal(state, state_law)
    assert not np.array_equal(phi_law, 0.5 * phi_r)


def test_ft_block_runs_the_plain_law(model):
    regressor, base, phi_r = model
    rng = np.random.default_rng(4)
    kw = dict(K1=K1, K2=K2, adaptation_gain=20.0, lambda_=LAMBDA, time_step=H)
    law = online.AdaptiveFiniteTimeController(regressor, base, **kw)
    dut = blocks.AdaptiveFiniteTimeController(regressor, base, **kw)
    q, v, q_d, v_d, qdd_d = _inputs(rng)
    qb = phi_r + 1e-3 * rng.standard_normal(phi_r.shape)
    tau, phi = _block_update(dut, np.r_[q, v], np.r_[q_d, v_d], qdd_d, qb)
    phi_law, tau_law = np.zeros(base.num_base), np.empty(7)
    law.step(np.r_[q, v], np.r_[q_d, v_d], qdd_d, qb, phi_law, tau_law)
    np.testing.assert_array_equal(tau, tau_law)
    np.testing.assert_array_equal(phi, phi_law)
