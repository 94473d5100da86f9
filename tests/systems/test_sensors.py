"""Sensor-model blocks against closed forms, without simulating them, and
add_sensors wired on the Baxter plant."""

import math

import numpy as np
import pytest
from pydrake.common.yaml import yaml_load_typed
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from drakeft import models
from drakeft.systems.sensors import (
    EncoderQuantizer,
    GaussianNoiseSource,
    SampleDelay,
    SensorsConfig,
    VelocityEstimator,
    add_sensors,
    seeded_normal,
    seeded_uniform,
)

H = 1e-3


# -------------------------------------------------------------------- encoder
def test_quantizer_is_exact():
    res = np.array([2 * np.pi / 2**17, 1e-3, 0.0, 0.25])
    dut = EncoderQuantizer(res)
    context = dut.CreateDefaultContext()
    rng = np.random.default_rng(0)
    for _ in range(200):
        q = rng.uniform(-3, 3, 4)
        dut.get_input_port_position().FixValue(context, q)
        q_m = dut.get_output_port_quantized_position().Eval(context)
        # An integer count of each resolution, the nearest one to q.
        counts = q_m[[0, 1, 3]] / res[[0, 1, 3]]
        np.testing.assert_allclose(counts, np.round(counts), rtol=0, atol=1e-6)
        assert np.all(np.abs(q_m[[0, 1, 3]] - q[[0, 1, 3]]) <= res[[0, 1, 3]] / 2)
        assert q_m[2] == q[2]  # resolution 0: ideal
    # Mid-tread: 0 reads 0, and the half-count boundary rounds up.
    dut.get_input_port_position().FixValue(context, [0.0, 0.0, 0.0, 0.125])
    np.testing.assert_array_equal(
        dut.get_output_port_quantized_position().Eval(context), [0, 0, 0, 0.25]
    )
    dut.get_input_port_position().FixValue(context, [0.0, 0.0, 0.0, 0.1249])
    assert dut.get_output_port_quantized_position().Eval(context)[3] == 0.0
    with pytest.raises(ValueError, match="resolution must be finite and >= 0"):
        EncoderQuantizer([1e-3, -1e-3])


# ------------------------------------------------------------------- velocity
@pytest.mark.parametrize("tau", [0.0, 0.005])
def test_velocity_estimator_is_the_discrete_filter(tau):
    """v_k = sum_j a^(k-j) (1 - a) (q_j - q_j-1)/h, with q_-1 = q_0, v_0 = 0."""
    n = 3
    dut = VelocityEstimator(n, H, tau)
    assert not dut.HasAnyDirectFeedthrough()
    context = dut.CreateDefaultContext()
    rng = np.random.default_rng(1)
    Q = np.cumsum(rng.normal(size=(60, n)) * 1e-3, axis=0)
    dut.get_input_port_position().FixValue(context, Q[0])
    dut.ExecuteInitializationEvents(context)
    a = math.exp(-H / tau) if tau > 0 else 0.0
    for k in range(len(Q)):
        dut.get_input_port_position().FixValue(context, Q[k])
        context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(context))
        d = np.diff(np.vstack([Q[:1], Q[: k + 1]]), axis=0) / H  # d_0 .. d_k
        weights = (1 - a) * a ** np.arange(k, -1, -1)
        expected = weights @ d
        np.testing.assert_allclose(
            dut.get_output_port_estimated_velocity().Eval(context),
            expected,
            rtol=1e-12,
            atol=1e-12,
        )


def test_velocity_estimator_on_a_ramp_and_bad_input():
    """A ramp q = c t gives d = c exactly, and the filter's step response
    v_k = c (1 - a^k)."""
    tau, c = 0.01, np.array([0.3, -1.2])
    dut = VelocityEstimator(2, H, tau)
    context = dut.CreateDefaultContext()
    dut.get_input_port_position().FixValue(context, np.zeros(2))
    dut.ExecuteInitializationEvents(context)
    a = math.exp(-H / tau)
    for k in range(1, 50):
        dut.get_input_port_position().FixValue(context, c * k * H)
        context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(context))
        np.testing.assert_allclose(
            dut.get_output_port_estimated_velocity().Eval(context),
            c * (1 - a**k),
            rtol=1e-10,
        )
    v = dut.get_output_port_estimated_velocity().Eval(context).copy()
    dut.get_input_port_position().FixValue(context, [np.nan, 0.0])
    context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(context))
    np.testing.assert_array_equal(
        dut.get_output_port_estimated_velocity().Eval(context), v
    )
    assert dut.get_output_port_rejected_count().Eval(context)[0] == 1
    with pytest.raises(ValueError, match="time_constant must be finite and >= 0"):
        VelocityEstimator(2, H, -0.1)
    with pytest.raises(ValueError, match="num_joints"):
        VelocityEstimator(0, H)


# ---------------------------------------------------------------------- noise
def test_seeded_normal_statistics_and_reproducibility():
    K, n = 40000, 3
    W = np.array([seeded_normal(7, k, n) for k in range(K)])
    # Mean, variance, channel correlation and lag-1 autocorrelation within
    # ~4.5 standard errors of N(0, I) white noise.
    se = 1 / math.sqrt(K)
    assert np.abs(W.mean(axis=0)).max() < 4.5 * se
    assert np.abs(W.var(axis=0) - 1).max() < 4.5 * math.sqrt(2) * se
    C = np.corrcoef(W.T)
    assert np.abs(C - np.eye(n)).max() < 4.5 * se
    lag = [np.corrcoef(W[1:, i], W[:-1, i])[0, 1] for i in range(n)]
    assert np.abs(lag).max() < 4.5 * se
    # Gaussian tails: P(|w| > 2) = 0.0455.
    assert abs(np.mean(np.abs(W) > 2) - 0.0455) < 0.004
    np.testing.assert_array_equal(seeded_normal(7, 123, n), W[123])
    assert np.abs(seeded_normal(8, 123, n) - W[123]).min() > 0
    U = np.array([seeded_uniform(3, k) for k in range(K)])
    assert U.min() >= 0 and U.max() < 1
    assert abs(U.mean() - 0.5) < 4.5 * se / math.sqrt(12)


def test_gaussian_noise_source_in_a_simulation():
    sigma, bias = np.array([0.05, 0.2]), np.array([0.1, -0.3])
    builder = DiagramBuilder()
    dut = builder.AddSystem(GaussianNoiseSource(sigma, bias, H, seed=11))
    log = LogVectorOutput(dut.get_output_port_noise(), builder, H)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(5.0)
    data = log.FindLog(simulator.get_context()).data().T
    # The value held on [t_k, t_k+1) is sample k (seeded, counter-based); a
    # logger publishing at t_k (like any block updating at t_k) sees the value
    # before the update at t_k, sample k - 1 (sample 0 at t = 0).
    expected = np.array([dut.sample(max(k - 1, 0)) for k in range(data.shape[0])])
    np.testing.assert_allclose(data, expected, rtol=0, atol=1e-15)
    se = sigma / math.sqrt(data.shape[0])
    assert np.all(np.abs(data.mean(axis=0) - bias) < 4.5 * se)
    assert np.all(np.abs(data.std(axis=0) / sigma - 1) < 0.03)
    assert not dut.HasAnyDirectFeedthrough()
    with pytest.raises(ValueError, match="seed must be an integer"):
        GaussianNoiseSource(0.1, seed=-1)
    with pytest.raises(ValueError, match="sigma must be finite and >= 0"):
        GaussianNoiseSource([0.1, -0.1])


# ---------------------------------------------------------------------- delay
@pytest.mark.parametrize("delay, jitter", [(0, 0), (3, 0), (1, 2)])
def test_sample_delay_closed_form(delay, jitter):
    dut = SampleDelay(2, H, delay, jitter, seed=5)
    context = dut.CreateDefaultContext()
    U = np.arange(80.0)[:, None] * [1.0, -2.0]
    dut.get_input_port_u().FixValue(context, U[0])
    dut.ExecuteInitializationEvents(context)
    np.testing.assert_array_equal(dut.get_output_port_y().Eval(context), U[0])
    seen = set()
    for k in range(len(U)):
        dut.get_input_port_u().FixValue(context, U[k])
        context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(context))
        d = delay + (int((jitter + 1) * seeded_uniform(5, k)) if jitter else 0)
        seen.add(d)
        np.testing.assert_array_equal(
            dut.get_output_port_y().Eval(context), U[max(k - d, 0)]
        )
    assert seen == set(range(delay, delay + jitter + 1))
    assert not dut.HasAnyDirectFeedthrough()


# ------------------------------------------------------------- configuration
def test_sensors_config_yaml_and_validation():
    plant = models.make_baxter_plant()
    text = """
encoder_resolution: 4.79e-5
velocity: difference
velocity_time_constant: 0.005
torque_noise_sigma: [0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.05]
torque_bias: 0.01
seed: 3
"""
    dut = yaml_load_typed(schema=SensorsConfig, data=text)
    dut.validate(plant)
    assert dut.velocity == "difference" and not dut.is_ideal()
    assert yaml_load_typed(schema=SensorsConfig, data="velocity: true").is_ideal()
    assert SensorsConfig().is_ideal()
    bad = [
        (
            dict(encoder_resolution=[1e-3, 3.3, 1e-3, 1e-3, 1e-3, 1e-3, 1e-3]),
            r"^sensors.encoder_resolution\[1\] = 3.3 is coarser than "
            r"the range of position 1 \('left_s1', 3.194",
        ),
        (dict(encoder_resolution=[1e-3] * 6), "must be a number or have 7 entries"),
        (dict(encoder_resolution=-1e-3), "must be finite and >= 0"),
        (dict(velocity="kalman"), "sensors.velocity must be true, 'difference', "),
        (dict(velocity=False), "sensors.velocity must be true, 'difference', "),
        (dict(velocity_time_constant=-0.1), "velocity_time_constant"),
        (dict(torque_noise_sigma=[0.1, 0.1]), "torque_noise_sigma must be a number"),
        (dict(delay_steps=-1), "delay_steps must be an integer >= 0"),
        (dict(seed=-4), "seed must be an integer"),
    ]
    for fields, match in bad:
        with pytest.raises(ValueError, match=match):
            SensorsConfig(**fields).validate(plant)


def _baxter_with_sensors(config, duration=0.3):
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", MultibodyPlant(H))
    models.add_baxter(plant)
    plant.Finalize()
    torque = builder.AddSystem(ConstantVectorSource(np.linspace(-1, 1, 7)))
    builder.Connect(torque.get_output_port(), plant.get_actuation_input_port())
    dut = add_sensors(builder, plant, config, H, torque.get_output_port())
    logs = dict(
        truth=LogVectorOutput(plant.get_state_output_port(), builder, H),
        state=LogVectorOutput(dut.state, builder, H),
        torque=LogVectorOutput(dut.torque, builder, H),
    )
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(context), np.full(7, 0.2))
    simulator.AdvanceTo(duration)
    return dut, {k: v.FindLog(context).data().T for k, v in logs.items()}


def test_add_sensors_ideal_is_the_plant():
    dut, logs = _baxter_with_sensors(SensorsConfig())
    np.testing.assert_array_equal(logs["state"], logs["truth"])
    np.testing.assert_array_equal(
        logs["torque"], np.tile(np.linspace(-1, 1, 7), (len(logs["torque"]), 1))
    )
    assert set(dut.systems) == {"demux"}


def test_add_sensors_realistic():
    res = 2 * np.pi / 2**17
    config = SensorsConfig(
        encoder_resolution=res,
        velocity="difference",
        velocity_time_constant=0.0,
        torque_noise_sigma=0.05,
        torque_bias=0.1,
        seed=2,
    )
    dut, logs = _baxter_with_sensors(config)
    q_m, q = logs["state"][:, :7], logs["truth"][:, :7]
    assert np.all(np.abs(q_m - q) <= res / 2 + 1e-15)
    np.testing.assert_allclose(q_m / res, np.round(q_m / res), atol=1e-6)
    # Velocity: the difference of consecutive quantized samples. Measured with
    # drake 1.51: a discrete MultibodyPlant's state, as read by a discrete block
    # updating at t_k, is the one a logger shows at t_k + h, so the estimate
    # logged at t_k is the difference of the last two logged positions (a
    # LeafSystem source would show one more period of lag).
    v_m = logs["state"][:, 7:]
    np.testing.assert_allclose(v_m[1:], (q_m[1:] - q_m[:-1]) / H, rtol=0, atol=1e-9)
    assert np.abs(v_m[1:] - logs["truth"][1:, 7:]).max() < 3 * res / H
    noise = logs["torque"] - np.linspace(-1, 1, 7)
    assert abs(noise.mean() - 0.1) < 0.01
    assert abs(noise.std() - 0.05) < 0.005
    # Reproducible from the config's seed alone.
    _, again = _baxter_with_sensors(config)
    np.testing.assert_array_equal(again["torque"], logs["torque"])
