"""Noise added to a measured signal.

- seeded_normal, seeded_uniform: the counter-based streams (SplitMix64 of
  (seed, sample index, channel), drakeft.kernels.sensors) every seeded random
  block draws from.
- GaussianNoiseSource (+ add_torque_noise): seeded white noise plus a bias.
- add_additive_noise: x + scale w with w from Drake's RandomSource (seeded by
  the diagram's random context), the one helper of the position noise and the
  benchmark cell's torque noise.

Layer: systems.
"""

import math

import numpy as np
from pydrake.common import RandomDistribution
from pydrake.systems.framework import (
    DiagramBuilder,
    EventStatus,
    LeafSystem,
    OutputPort,
)
from pydrake.systems.primitives import Adder, Gain, RandomSource

from drakeft.kernels.sensors import normal_vector, uniform
from drakeft.systems.sensors.checks import check_seed, check_time_step, check_vector

__all__ = [
    "GaussianNoiseSource",
    "add_additive_noise",
    "add_torque_noise",
    "seeded_normal",
    "seeded_uniform",
]


def seeded_normal(seed: int, index: int, size: int) -> np.ndarray:
    """Standard normal sample number ``index`` (size,) of the stream ``seed``
    (what GaussianNoiseSource draws at its update number ``index``)."""
    out = np.empty(size)
    normal_vector(check_seed(seed), int(index), int(size), out)
    return out


def seeded_uniform(seed: int, index: int, channel: int = 0) -> float:
    """U[0, 1) number ``index`` of channel ``channel`` of the stream ``seed``."""
    return uniform(check_seed(seed), int(index), int(channel), 2)


class GaussianNoiseSource(LeafSystem):
    r"""Seeded white Gaussian noise plus a constant bias, held between samples.

        n_k = b + sigma .* w_k,   w_k ~ N(0, I) independent,  on [t_k, t_k+1),

    with w_k = seeded_normal(seed, k, size): a counter-based stream, so the
    samples depend on (seed, k) only. The sample index is discrete state.

    .. pydrake_system::

        name: GaussianNoiseSource
        output_ports:
        - noise

    Args:
        sigma: standard deviation (size,) or a number (units of the signal), >= 0.
        bias: b, (size,) or a number.
        time_step: sample period (s), > 0.
        seed: integer in [0, 2^63).
        size: the number of channels when sigma and bias are numbers.
    """

    def __init__(
        self, sigma, bias=0.0, time_step: float = 1e-3, seed: int = 0, size=None
    ):
        super().__init__()
        if size is None:
            size = max(np.size(sigma), np.size(bias))
        self._sigma = check_vector("sigma", sigma, int(size))
        self._bias = check_vector("bias", bias, int(size), nonnegative=False)
        self._seed = check_seed(seed)
        self._h = check_time_step(time_step)
        n = self._sigma.size
        self._size = n
        self._w = np.empty(n)
        # Groups: 0 the current noise value, 1 the sample index k.
        self._g_value = self.DeclareDiscreteState(n)
        self._g_index = self.DeclareDiscreteState(1)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        # Offset 0 (not h): k h + 0 coincides exactly with the other blocks'
        # periodic events; an offset h gives h + k h, which differs in rounding.
        self.DeclarePeriodicDiscreteUpdateEvent(self._h, 0.0, self._update)
        self._noise = self.DeclareStateOutputPort("noise", self._g_value)

    @property
    def seed(self) -> int:
        return self._seed

    def get_output_port_noise(self):
        return self._noise

    def sample(self, k: int) -> np.ndarray:
        """n_k, the value held on [t_k, t_k+1)."""
        return self._bias + self._sigma * seeded_normal(self._seed, k, self._size)

    def _set(self, discrete_state, k):
        discrete_state.get_mutable_vector(self._g_value).SetFromVector(self.sample(k))
        discrete_state.get_mutable_vector(self._g_index).SetAtIndex(0, float(k))

    def _initialize(self, context, discrete_state):
        # Sample 0 before the first update (at t = 0), which draws sample 0 again.
        self._set(discrete_state, 0)
        discrete_state.get_mutable_vector(self._g_index).SetAtIndex(0, -1.0)
        return EventStatus.Succeeded()

    def _update(self, context, discrete_state):
        k = int(context.get_discrete_state(self._g_index).GetAtIndex(0)) + 1
        self._set(discrete_state, k)
        return EventStatus.Succeeded()


def add_torque_noise(
    builder: DiagramBuilder,
    torque_port: OutputPort,
    sigma,
    bias=0.0,
    time_step: float = 1e-3,
    seed: int = 0,
    name: str = "torque_noise",
) -> OutputPort:
    """tau_m = tau + b + sigma w (GaussianNoiseSource into an Adder); returns
    the measured-torque port (N m)."""
    size = torque_port.size()
    noise = builder.AddNamedSystem(
        f"{name}_source", GaussianNoiseSource(sigma, bias, time_step, seed, size)
    )
    adder = builder.AddNamedSystem(f"{name}_adder", Adder(2, size))
    builder.Connect(torque_port, adder.get_input_port(0))
    builder.Connect(noise.get_output_port_noise(), adder.get_input_port(1))
    return adder.get_output_port()


def add_additive_noise(
    builder: DiagramBuilder,
    port: OutputPort,
    sigma: float,
    sample_period: float,
    variance: float = 1.0,
    name: str = "noise",
) -> tuple[OutputPort, OutputPort]:
    """Adds d(t) = sigma sqrt(variance) w(t) to a signal x: returns x + d.

    w is standard white Gaussian noise drawn by a Drake RandomSource every
    ``sample_period`` seconds and held in between (so d has the given
    variance times sigma^2). Its seed is the diagram context's random state:
    call ``diagram.SetRandomContext(context, RandomGenerator(seed))`` to fix
    it; the RandomSource, the Gain and the Adder are added in that order
    (``{name}_source``, ``{name}_scale``, ``{name}_adder``), which fixes the
    sample the diagram's random state gives this source.

    Args:
        builder: the DiagramBuilder.
        port: the OutputPort of the clean signal x.
        sigma: noise intensity (units of x per unit w), > 0.
        sample_period: seconds between noise samples, > 0.
        variance: variance of w, > 0 (1: sigma is the standard deviation).
        name: prefix of the three systems' names.

    Returns:
        (noisy_output_port, disturbance_output_port): x + d and d.
    """
    size = port.size()
    for label, value in (
        ("sigma", sigma),
        ("sample_period", sample_period),
        ("variance", variance),
    ):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{label} must be finite and > 0, got {value}")
    noise = builder.AddNamedSystem(
        f"{name}_source",
        RandomSource(RandomDistribution.kGaussian, size, sample_period),
    )
    scale = builder.AddNamedSystem(
        f"{name}_scale", Gain(sigma * math.sqrt(variance), size)
    )
    adder = builder.AddNamedSystem(f"{name}_adder", Adder(2, size))
    builder.Connect(noise.get_output_port(0), scale.get_input_port())
    builder.Connect(port, adder.get_input_port(0))
    builder.Connect(scale.get_output_port(), adder.get_input_port(1))
    return adder.get_output_port(), scale.get_output_port()
