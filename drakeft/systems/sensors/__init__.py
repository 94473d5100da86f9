"""Sensor models: what a real arm measures instead of the plant's exact signals.

- EndEffectorPositionSensor (+ add_position_noise): the kinematic experiment's
  measured end-effector position, with the paper's 1-dBW noise.
- EncoderQuantizer: joint encoders of finite resolution.
- VelocityEstimator: joint velocity from differences of (quantized) positions,
  through a first-order low-pass filter.
- DelayedVelocityEstimator (+ derivative_stencil): a lag-free velocity for
  identification, from a symmetric window of positions, with the position and
  the torque delayed to the window's centre.
- GaussianNoiseSource (+ add_torque_noise): seeded white noise plus a bias, e.g.
  on the measured joint torque.
- SampleDelay: a sampler whose output is the sample of a fixed plus a random
  (jitter) number of periods ago.
- SensorsConfig and add_sensors: the ``sensors:`` block of the experiment YAML,
  wired between the plant and the estimators.

Every random block takes its own integer seed: its samples are a counter-based
hash (SplitMix64) of (seed, sample index, channel), so they do not depend on the
diagram's random context, on construction order, or on which other random blocks
exist. Drake's RandomSource draws from the diagram context instead (seeded with
``diagram.SetRandomContext``); the paper's position noise keeps using it, so the
reproduction's numbers are unchanged.

One module per block: position (EndEffectorPositionSensor, add_position_noise),
encoder, velocity, delayed_velocity, noise (GaussianNoiseSource,
add_torque_noise, add_additive_noise), delay (SampleDelay), config
(SensorsConfig), wiring (add_sensors); the kernels are in drakeft.kernels.sensors.
This package re-exports every public name.

Layer: systems. Imports nothing from drakeft above pydrake (and the kernels).
"""

from drakeft.systems.sensors.config import VELOCITY_SOURCES, SensorsConfig
from drakeft.systems.sensors.delay import SampleDelay
from drakeft.systems.sensors.delayed_velocity import (
    STENCILS,
    DelayedVelocityEstimator,
    derivative_stencil,
)
from drakeft.systems.sensors.encoder import EncoderQuantizer
from drakeft.systems.sensors.noise import (
    GaussianNoiseSource,
    add_additive_noise,
    add_torque_noise,
    seeded_normal,
    seeded_uniform,
)
from drakeft.systems.sensors.position import (
    NOISE_POWER_1DBW_VARIANCE,
    EndEffectorPositionSensor,
    add_position_noise,
)
from drakeft.systems.sensors.velocity import VelocityEstimator
from drakeft.systems.sensors.wiring import MeasuredSignals, add_sensors

__all__ = [
    "DelayedVelocityEstimator",
    "EncoderQuantizer",
    "EndEffectorPositionSensor",
    "GaussianNoiseSource",
    "MeasuredSignals",
    "NOISE_POWER_1DBW_VARIANCE",
    "STENCILS",
    "SampleDelay",
    "SensorsConfig",
    "VELOCITY_SOURCES",
    "VelocityEstimator",
    "add_additive_noise",
    "add_position_noise",
    "add_sensors",
    "add_torque_noise",
    "derivative_stencil",
    "seeded_normal",
    "seeded_uniform",
]
