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

Layer: systems. Imports nothing from drakeft above pydrake.
"""

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from pydrake.common import RandomDistribution
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import (
    BasicVector,
    DiagramBuilder,
    EventStatus,
    LeafSystem,
    OutputPort,
)
from pydrake.systems.primitives import (
    Adder,
    Demultiplexer,
    Gain,
    Multiplexer,
    RandomSource,
)

__all__ = [
    "DelayedVelocityEstimator",
    "EncoderQuantizer",
    "EndEffectorPositionSensor",
    "GaussianNoiseSource",
    "MeasuredSignals",
    "NOISE_POWER_1DBW_VARIANCE",
    "SampleDelay",
    "SensorsConfig",
    "VelocityEstimator",
    "add_position_noise",
    "add_sensors",
    "add_torque_noise",
    "derivative_stencil",
    "seeded_normal",
    "seeded_uniform",
]

#: Variance of white Gaussian noise of power 1 dBW: 10^(1/10) (W = unit^2).
NOISE_POWER_1DBW_VARIANCE = 10.0**0.1


class EndEffectorPositionSensor(LeafSystem):
    r"""Measures the position p_0E of an end-effector frame E in a frame 0.

    Forward kinematics of the simulated MultibodyPlant (the truth, not the DH
    model under estimation):

        x = p_0E(q),  from X_0E = X_W0^-1 X_WE.

    The output depends on the ``state`` input only (direct feedthrough).

    .. pydrake_system::

        name: EndEffectorPositionSensor
        input_ports:
        - state
        output_ports:
        - position

    Args:
        plant: a finalized MultibodyPlant (the model to measure; a private context
            of it is used for the kinematics).
        frame_0: name of the measurement frame 0 (e.g. ``"dh_frame_0"``).
        frame_E: name of the end-effector frame E (e.g. ``"left_hand"``).
    """

    def __init__(self, plant: MultibodyPlant, frame_0: str, frame_E: str):
        super().__init__()
        if not plant.is_finalized():
            raise ValueError("EndEffectorPositionSensor needs a finalized plant")
        for name in (frame_0, frame_E):
            if not plant.HasFrameNamed(name):
                raise ValueError(f"the plant has no frame named '{name}'")
        self._plant = plant
        self._plant_context = plant.CreateDefaultContext()
        self._frame_0 = plant.GetFrameByName(frame_0)
        self._frame_E = plant.GetFrameByName(frame_E)
        nx = plant.num_multibody_states()
        self._nq = plant.num_positions()
        self._state = self.DeclareVectorInputPort("state", nx)
        self._position = self.DeclareVectorOutputPort(
            "position", BasicVector(3), self._calc_position
        )

    def get_input_port_state(self):
        return self._state

    def get_output_port_position(self):
        return self._position

    def _calc_position(self, context, output):
        q = self._state.Eval(context)[: self._nq]
        self._plant.SetPositions(self._plant_context, q)
        X_0E = self._plant.CalcRelativeTransform(
            self._plant_context, self._frame_0, self._frame_E
        )
        output.SetFromVector(X_0E.translation())


def add_position_noise(
    builder: DiagramBuilder,
    position_port,
    sigma: float,
    sample_period: float,
    variance: float = NOISE_POWER_1DBW_VARIANCE,
):
    """Adds d(t) = sigma w(t) to a position signal (Section V-A, Figs. 8-13).

    w is white Gaussian noise of the given variance (1 dBW by default), drawn by
    a Drake RandomSource every ``sample_period`` seconds and held in between.
    Its seed is the diagram context's random state: call
    ``diagram.SetRandomContext(context, RandomGenerator(seed))`` to fix it.

    Args:
        builder: the DiagramBuilder.
        position_port: the OutputPort of the clean position (m).
        sigma: noise intensity sigma (dimensionless scale on w; m per unit w), > 0.
        sample_period: seconds between noise samples, > 0.
        variance: variance of w (1 dBW -> 10^0.1).

    Returns:
        (noisy_output_port, disturbance_output_port): x + d and d (m).
    """
    size = position_port.size()
    for name, value in (
        ("sigma", sigma),
        ("sample_period", sample_period),
        ("variance", variance),
    ):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be finite and > 0, got {value}")
    noise = builder.AddNamedSystem(
        "position_noise_source",
        RandomSource(RandomDistribution.kGaussian, size, sample_period),
    )
    scale = builder.AddNamedSystem(
        "position_noise_scale", Gain(sigma * math.sqrt(variance), size)
    )
    adder = builder.AddNamedSystem("position_noise_adder", Adder(2, size))
    builder.Connect(noise.get_output_port(0), scale.get_input_port())
    builder.Connect(position_port, adder.get_input_port(0))
    builder.Connect(scale.get_output_port(), adder.get_input_port(1))
    return adder.get_output_port(), scale.get_output_port()


# ------------------------------------------------------------------ randomness
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_TWO_POW_M53 = 1.0 / 9007199254740992.0


@njit(cache=True)
def _splitmix64(x):
    z = x + _GOLDEN
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    return z ^ (z >> np.uint64(31))


@njit(cache=True)
def _uniform(seed, index, channel, stream):
    """U[0, 1) number #(index, channel, stream) of the stream keyed by seed."""
    key = _splitmix64(np.uint64(seed))
    key = _splitmix64(key ^ np.uint64(stream))
    key = _splitmix64(key ^ np.uint64(channel))
    z = _splitmix64(key + np.uint64(index) * _GOLDEN)
    return float(z >> np.uint64(11)) * _TWO_POW_M53


@njit(cache=True)
def _normal_vector(seed, index, size, out):
    """Standard normal sample #index (size,) by Box-Muller on two streams."""
    for i in range(size):
        u1 = 1.0 - _uniform(seed, index, i, 0)  # (0, 1]
        u2 = _uniform(seed, index, i, 1)
        out[i] = math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


def _seed(seed) -> int:
    if isinstance(seed, bool) or int(seed) != seed or not 0 <= int(seed) < 2**63:
        raise ValueError(f"seed must be an integer in [0, 2^63), got {seed!r}")
    return int(seed)


def seeded_normal(seed: int, index: int, size: int) -> np.ndarray:
    """Standard normal sample number ``index`` (size,) of the stream ``seed``
    (what GaussianNoiseSource draws at its update number ``index``)."""
    out = np.empty(size)
    _normal_vector(_seed(seed), int(index), int(size), out)
    return out


def seeded_uniform(seed: int, index: int, channel: int = 0) -> float:
    """U[0, 1) number ``index`` of channel ``channel`` of the stream ``seed``."""
    return _uniform(_seed(seed), int(index), int(channel), 2)


def _vector(name: str, value, size: int, nonnegative: bool = True) -> np.ndarray:
    """A scalar broadcast to (size,) or a (size,) list; finite (and >= 0)."""
    v = np.asarray(value, dtype=float)
    if v.ndim == 0:
        v = np.full(size, float(v))
    if v.shape != (size,):
        raise ValueError(
            f"{name} must be a number or have {size} entries, got {v.shape[0]}"
        )
    if not np.all(np.isfinite(v)) or (nonnegative and np.any(v < 0)):
        bound = "finite and >= 0" if nonnegative else "finite"
        raise ValueError(f"{name} must be {bound}, got {v.tolist()}")
    return v


def _num_joints(value) -> int:
    """N, a positive integer (ValueError otherwise)."""
    if isinstance(value, bool) or int(value) != value or value < 1:
        raise ValueError(f"num_joints must be a positive integer, got {value!r}")
    return int(value)


def _time_step(value) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"time_step must be finite and > 0, got {value}")
    return value


def _steps(name: str, value) -> int:
    if isinstance(value, bool) or int(value) != value or value < 0:
        raise ValueError(f"{name} must be an integer >= 0, got {value!r}")
    return int(value)


# --------------------------------------------------------------------- encoders
class EncoderQuantizer(LeafSystem):
    r"""Joint encoders of finite resolution: rounds each position to a count.

        q_m,i = delta_i floor(q_i / delta_i + 1/2)     (delta_i > 0),
        q_m,i = q_i                                    (delta_i = 0: ideal),

    a mid-tread quantizer: |q_m - q| <= delta/2, and q = 0 reads 0. Stateless,
    direct feedthrough (it models the reading, not the sampling; put a
    SampleDelay before it for that).

    .. pydrake_system::

        name: EncoderQuantizer
        input_ports:
        - position
        output_ports:
        - quantized_position

    Args:
        resolution: delta (N,) in rad (revolute) or m (prismatic) per count,
            >= 0; e.g. 2 pi / 2^17 for a 17-bit encoder.
    """

    def __init__(self, resolution):
        super().__init__()
        res = np.asarray(resolution, dtype=float)
        if res.ndim != 1 or res.size < 1:
            raise ValueError(f"resolution must be a non-empty vector, got {res.shape}")
        res = _vector("resolution", res, res.size)
        self._resolution = res
        self._active = res > 0
        self._inverse = np.where(
            self._active, 1.0 / np.where(self._active, res, 1.0), 0.0
        )
        n = res.size
        self._position = self.DeclareVectorInputPort("position", n)
        self._quantized = self.DeclareVectorOutputPort(
            "quantized_position", BasicVector(n), self._calc
        )

    @property
    def resolution(self) -> np.ndarray:
        return self._resolution.copy()

    def get_input_port_position(self):
        return self._position

    def get_output_port_quantized_position(self):
        return self._quantized

    def quantize(self, q) -> np.ndarray:
        """The closed form above, for a vector q."""
        q = np.asarray(q, dtype=float)
        counts = np.floor(q * self._inverse + 0.5)
        return np.where(self._active, counts * self._resolution, q)

    def _calc(self, context, output):
        output.SetFromVector(self.quantize(self._position.Eval(context)))


# -------------------------------------------------------------------- velocity
class VelocityEstimator(LeafSystem):
    r"""Joint velocity from position differences through a first-order filter.

    At every sample t_k = k h (h = ``time_step``):

        d_k = (q_k - q_k-1) / h,
        v_k = a v_k-1 + (1 - a) d_k,     a = exp(-h / tau),

    the exact discretization of tau vdot + v = d for d held over each period,
    so v_k = sum_{j=1..k} a^{k-j} (1 - a) d_j. tau = 0 gives a = 0: the plain
    backward difference. An initialization event sets q_-1 = q_0 and v_0 = 0
    (the arm is taken to start at rest). The estimate is discrete state
    (DeclareStateOutputPort): no direct feedthrough, so it can close a loop. A
    non-finite position is rejected: the state is held and counted.

    The filter delays the estimate by about tau + h/2 (the difference alone by
    h/2); quantized positions give d_k in steps of delta / h.

    .. pydrake_system::

        name: VelocityEstimator
        input_ports:
        - position
        output_ports:
        - estimated_velocity
        - rejected_count

    Args:
        num_joints: N.
        time_step: h (s), > 0.
        time_constant: tau (s), >= 0.
    """

    def __init__(self, num_joints: int, time_step: float, time_constant: float = 0.0):
        super().__init__()
        n = _num_joints(num_joints)
        self._n = n
        self._h = _time_step(time_step)
        tau = float(time_constant)
        if not (math.isfinite(tau) and tau >= 0):
            raise ValueError(f"time_constant must be finite and >= 0, got {tau}")
        self._tau = tau
        self._a = math.exp(-self._h / tau) if tau > 0 else 0.0
        self._position = self.DeclareVectorInputPort("position", n)
        self._g_v = self.DeclareDiscreteState(n)
        self._g_q = self.DeclareDiscreteState(n)
        self._g_count = self.DeclareDiscreteState(1)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(self._h, 0.0, self._update)
        self._velocity = self.DeclareStateOutputPort("estimated_velocity", self._g_v)
        self._rejected = self.DeclareStateOutputPort("rejected_count", self._g_count)

    @property
    def time_step(self) -> float:
        return self._h

    @property
    def time_constant(self) -> float:
        return self._tau

    def get_input_port_position(self):
        return self._position

    def get_output_port_estimated_velocity(self):
        return self._velocity

    def get_output_port_rejected_count(self):
        return self._rejected

    def _initialize(self, context, discrete_state):
        q = self._position.Eval(context)
        ok = bool(np.all(np.isfinite(q)))
        discrete_state.get_mutable_vector(self._g_q).SetFromVector(
            q if ok else np.zeros(self._n)
        )
        discrete_state.get_mutable_vector(self._g_v).SetFromVector(np.zeros(self._n))
        discrete_state.get_mutable_vector(self._g_count).SetAtIndex(
            0, 0.0 if ok else 1.0
        )
        return EventStatus.Succeeded()

    def _update(self, context, discrete_state):
        q = self._position.Eval(context)
        if not np.all(np.isfinite(q)):
            count = context.get_discrete_state(self._g_count).GetAtIndex(0)
            discrete_state.get_mutable_vector(self._g_count).SetAtIndex(0, count + 1.0)
            return EventStatus.Succeeded()
        q_last = context.get_discrete_state(self._g_q).value()
        v = context.get_discrete_state(self._g_v).value()
        d = (q - q_last) / self._h
        discrete_state.get_mutable_vector(self._g_v).SetFromVector(
            self._a * v + (1.0 - self._a) * d
        )
        discrete_state.get_mutable_vector(self._g_q).SetFromVector(q)
        return EventStatus.Succeeded()


#: Velocity schemes of DelayedVelocityEstimator (derivative_stencil).
STENCILS = ("central", "savitzky_golay")


def derivative_stencil(scheme: str, half_window: int, degree: int = 1) -> np.ndarray:
    r"""Weights w_-m..w_m (2m + 1) of a symmetric derivative stencil,
    qdot(t_k) ~ sum_j w_j q_k+j / h, for m = ``half_window`` >= 1 samples.

    - "central": w_-m = -1/(2m), w_m = 1/(2m) (else 0): the central
      difference (q_k+m - q_k-m)/(2 m h) over d = m h, exactly the mean of
      qdot over [t_k - d, t_k + d]. Truncation d^2/6 qdddot + O(d^4); white
      position noise of standard deviation s gives s / (sqrt(2) d).
    - "savitzky_golay": the slope at t_k of the least-squares polynomial of
      ``degree`` through the 2m + 1 samples (Savitzky and Golay 1964; degree
      2r has the slope of degree 2r - 1 on a symmetric window). Degree 1 (or 2):
      w_j = 3 j / (m (m + 1) (2m + 1)), truncation
      (3m^2 + 3m - 1)/(5 m^2) d^2/6 qdddot + O(d^4) (about d^2/10 qdddot), noise
      s sqrt(3 / (m (m + 1) (2m + 1))) / h: sqrt((m + 1)(2m + 1)/(6m)) times
      smaller than the central difference's over the same window. Degree 3
      (or 4): exact for cubics, truncation O(d^4), more noise.

    Every stencil is antisymmetric (w_-j = -w_j): sum w_j = 0 and
    sum j w_j = 1, so it is exact for a line and has no lag at t_k.
    """
    if scheme not in STENCILS:
        raise ValueError(f"scheme must be one of {STENCILS}, got {scheme!r}")
    m = _steps("half_window", half_window)
    if m < 1:
        raise ValueError(f"half_window must be >= 1 sample, got {half_window}")
    if scheme == "central":
        w = np.zeros(2 * m + 1)
        w[0], w[-1] = -0.5 / m, 0.5 / m
        return w
    degree = _steps("degree", degree)
    if not 1 <= degree <= 2 * m:
        raise ValueError(
            f"degree must be in 1..{2 * m} (2 half_window) for a window of "
            f"{2 * m + 1} samples, got {degree}"
        )
    j = np.arange(-m, m + 1, dtype=float) / m  # scaled: well conditioned
    A = np.vander(j, degree + 1, increasing=True)
    w = np.linalg.lstsq(A, np.eye(2 * m + 1), rcond=None)[0][1] / m
    w = 0.5 * (w - w[::-1])  # exactly antisymmetric
    return w


class DelayedVelocityEstimator(LeafSystem):
    r"""A lag-free velocity estimate for identification, at a delay of d + h.

    Identification does not need the present: it may run d = m h late
    (h = ``time_step``) and estimate the velocity at t - d from positions on
    both sides of it, with no filter lag. At every sample t_j = j h the block
    reads the position q_j and the torque u_j held over [t_j-1, t_j) (what an
    ``actuation`` port holds when a discrete update runs at t_j), and sets

        q_out = q_j-m,
        v_out = sum_{i=-m..m} w_i q_j-m+i / h     (derivative_stencil),
        u_out = u_j-m  (the torque held over [t_j-m-1, t_j-m)),

    the ring buffers of the last 2m + 1 positions and m + 1 torques being
    discrete state. The outputs depend on the state only, so a discrete block
    updating at t_j+1 reads (q, qdot) at t_k = t_j-m and the torque held over
    [t_k-1, t_k): exactly the (state at t_k, torque over the previous period)
    pairing of FilteredRegressor, for the sample k = j - m, read (m + 1) h
    late. The estimate's error at t_k is the stencil's truncation (O(d^2) for
    "central" and Savitzky-Golay degree 1, O(d^4) for degree 3) plus its gain
    on the position noise (quantization: s = delta / sqrt(12)); it has no lag.

    Start: the arm is taken to be at rest before the first sample: the first
    periodic update (at t = 0) fills both buffers with its reading (q_0, u_0);
    the initialization event does the same with the values its inputs have
    then (which, behind another discrete block such as a SampleDelay, are
    that block's defaults) so that the outputs are defined before t = 0.

    A non-finite position or torque is counted (``rejected_count``) and
    stored as NaN: every output whose window holds it is NaN (2m + 1 state
    samples, 1 torque sample), so the block downstream skips (and counts)
    exactly the samples it spoils instead of
    reading a held or shifted value.

    .. pydrake_system::

        name: DelayedVelocityEstimator
        input_ports:
        - position
        - torque
        output_ports:
        - estimated_state
        - torque
        - rejected_count

    Args:
        num_joints: N.
        time_step: h (s), > 0: the sampling (control) period.
        weights: w (2m + 1,), m >= 1, antisymmetric with sum j w_j = 1 (see
            derivative_stencil).
    """

    def __init__(self, num_joints: int, time_step: float, weights):
        super().__init__()
        n = _num_joints(num_joints)
        w = np.asarray(weights, dtype=float)
        if w.ndim != 1 or w.size < 3 or w.size % 2 == 0:
            raise ValueError(
                f"weights must have 2m + 1 >= 3 entries, got shape {w.shape}"
            )
        m = (w.size - 1) // 2
        j = np.arange(-m, m + 1)
        if (
            not np.all(np.isfinite(w))
            or np.abs(w + w[::-1]).max() > 1e-12 * np.abs(w).max()
            or abs(j @ w - 1.0) > 1e-9
        ):
            raise ValueError(
                "weights must be a finite antisymmetric derivative stencil "
                f"(w_-j = -w_j, sum j w_j = 1), got {w.tolist()}"
            )
        self._n, self._m = n, m
        self._h = _time_step(time_step)
        self._w = w.copy()
        self._wh = w / self._h
        self._position = self.DeclareVectorInputPort("position", n)
        self._torque_in = self.DeclareVectorInputPort("torque", n)
        # One group: [q_out; v_out (2N), u_out (N), rejected count (1),
        # history filled (1), positions (2m + 1 rows of N, oldest first),
        # torques (m + 1 rows)].
        self._o_filled = 3 * n + 1
        size = 3 * n + 2 + (2 * m + 1) * n + (m + 1) * n
        self._index = self.DeclareDiscreteState(size)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(self._h, 0.0, self._update)
        xd = {self.xd_ticket()}
        self._state = self.DeclareVectorOutputPort(
            "estimated_state",
            BasicVector(2 * n),
            lambda c, out: out.SetFromVector(self._x(c)[: 2 * n]),
            prerequisites_of_calc=xd,
        )
        self._torque = self.DeclareVectorOutputPort(
            "torque",
            BasicVector(n),
            lambda c, out: out.SetFromVector(self._x(c)[2 * n : 3 * n]),
            prerequisites_of_calc=xd,
        )
        self._rejected = self.DeclareVectorOutputPort(
            "rejected_count",
            BasicVector(1),
            lambda c, out: out.SetAtIndex(0, self._x(c)[3 * n]),
            prerequisites_of_calc=xd,
        )

    @property
    def time_step(self) -> float:
        return self._h

    @property
    def half_window(self) -> int:
        """m (samples): the stencil spans [t - m h, t + m h]."""
        return self._m

    @property
    def delay(self) -> float:
        """(m + 1) h (s): how late a block updating at t_j+1 reads sample t_j-m."""
        return (self._m + 1) * self._h

    @property
    def weights(self) -> np.ndarray:
        return self._w.copy()

    def get_input_port_position(self):
        return self._position

    def get_input_port_torque(self):
        return self._torque_in

    def get_output_port_estimated_state(self):
        return self._state

    def get_output_port_torque(self):
        return self._torque

    def get_output_port_rejected_count(self):
        return self._rejected

    def _x(self, context):
        return context.get_discrete_state(self._index).get_value()

    def _initialize(self, context, discrete_state):
        x = discrete_state.get_mutable_value(self._index)
        _delayed_velocity_step(
            x,
            np.asarray(self._position.Eval(context), dtype=float),
            np.asarray(self._torque_in.Eval(context), dtype=float),
            self._wh,
            self._n,
            self._m,
            True,
        )
        return EventStatus.Succeeded()

    def _update(self, context, discrete_state):
        x = discrete_state.get_mutable_value(self._index)
        _delayed_velocity_step(
            x,
            np.asarray(self._position.Eval(context), dtype=float),
            np.asarray(self._torque_in.Eval(context), dtype=float),
            self._wh,
            self._n,
            self._m,
            x[self._o_filled] == 0.0,
        )
        x[self._o_filled] = 1.0
        return EventStatus.Succeeded()


@njit(cache=True)
def _delayed_velocity_step(x, q, u, wh, n, m, first):
    """DelayedVelocityEstimator's update, in place on its state x (see the
    class for the layout); ``first``: fill the history with (q, u) instead."""
    o_count = 3 * n
    o_q = o_count + 2
    o_t = o_q + (2 * m + 1) * n
    bad = 0.0
    q_ok = True
    u_ok = True
    for i in range(n):
        if not np.isfinite(q[i]):
            q_ok = False
        if not np.isfinite(u[i]):
            u_ok = False
    if not (q_ok and u_ok):
        bad = 1.0
    if first:
        x[o_count] += bad
        for r in range(2 * m + 1):
            for i in range(n):
                x[o_q + r * n + i] = q[i] if q_ok else np.nan
        for r in range(m + 1):
            for i in range(n):
                x[o_t + r * n + i] = u[i] if u_ok else np.nan
    else:
        x[o_count] += bad
        for k in range(2 * m * n):  # shift the history one row up (oldest out)
            x[o_q + k] = x[o_q + n + k]
        for k in range(m * n):
            x[o_t + k] = x[o_t + n + k]
        for i in range(n):
            x[o_q + 2 * m * n + i] = q[i] if q_ok else np.nan
            x[o_t + m * n + i] = u[i] if u_ok else np.nan
    for i in range(n):
        x[i] = x[o_q + m * n + i]  # q_j-m
        v = 0.0
        for r in range(2 * m + 1):
            v += wh[r] * x[o_q + r * n + i]
        x[n + i] = v
        x[2 * n + i] = x[o_t + i]  # u_j-m


# ----------------------------------------------------------------------- noise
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
        self._sigma = _vector("sigma", sigma, int(size))
        self._bias = _vector("bias", bias, int(size), nonnegative=False)
        self._seed = _seed(seed)
        self._h = _time_step(time_step)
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


# ------------------------------------------------------------- delay / jitter
class SampleDelay(LeafSystem):
    r"""Samples a signal every h and outputs the sample of d_k periods ago.

        y_k = u_{k - d_k},   d_k = d + j_k,   j_k uniform in {0, ..., J},

    on [t_k, t_k+1), with j_k = floor((J + 1) seeded_uniform(seed, k)) (the
    jitter) and u_i = u_0 for i < 0. J = 0 is a fixed delay of d periods (and
    d = 0 a zero-order-hold sampler). A ring buffer of d + J + 1 samples is
    discrete state; the output depends on the state only. With jitter an older
    sample may follow a newer one (as when a bus delivers out of order).
    Discrete blocks downstream see the sample one period later (Drake updates
    all discrete states at t_k from the values before t_k).

    .. pydrake_system::

        name: SampleDelay
        input_ports:
        - u
        output_ports:
        - y

    Args:
        size: vector size.
        time_step: h (s), > 0.
        delay_steps: d >= 0.
        jitter_steps: J >= 0.
        seed: of the jitter.
    """

    def __init__(
        self,
        size: int,
        time_step: float,
        delay_steps: int = 0,
        jitter_steps: int = 0,
        seed: int = 0,
    ):
        super().__init__()
        n = _steps("size", size)
        if n < 1:
            raise ValueError(f"size must be >= 1, got {size}")
        self._n = n
        self._h = _time_step(time_step)
        self._d = _steps("delay_steps", delay_steps)
        self._j = _steps("jitter_steps", jitter_steps)
        self._seed = _seed(seed)
        self._m = self._d + self._j + 1
        self._u = self.DeclareVectorInputPort("u", n)
        # Groups: 0 the output, 1 the ring buffer (m x n), 2 the sample index k.
        self._g_y = self.DeclareDiscreteState(n)
        self._g_buffer = self.DeclareDiscreteState(self._m * n)
        self._g_index = self.DeclareDiscreteState(1)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(self._h, 0.0, self._update)
        self._y = self.DeclareStateOutputPort("y", self._g_y)

    def get_input_port_u(self):
        return self._u

    def get_output_port_y(self):
        return self._y

    def delay(self, k: int) -> int:
        """d_k of sample k (periods)."""
        if self._j == 0:
            return self._d
        return self._d + int((self._j + 1) * seeded_uniform(self._seed, k))

    def _initialize(self, context, discrete_state):
        u = self._u.Eval(context)
        discrete_state.get_mutable_vector(self._g_buffer).SetFromVector(
            np.tile(u, self._m)
        )
        discrete_state.get_mutable_vector(self._g_y).SetFromVector(u)
        # The first update (at t = 0) is sample k = 0.
        discrete_state.get_mutable_vector(self._g_index).SetAtIndex(0, -1.0)
        return EventStatus.Succeeded()

    def _update(self, context, discrete_state):
        k = int(context.get_discrete_state(self._g_index).GetAtIndex(0)) + 1
        buffer = (
            context.get_discrete_state(self._g_buffer).value().reshape(self._m, self._n)
        )
        buffer = buffer.copy()
        buffer[k % self._m] = self._u.Eval(context)
        i = max(k - self.delay(k), 0)
        discrete_state.get_mutable_vector(self._g_buffer).SetFromVector(buffer.ravel())
        discrete_state.get_mutable_vector(self._g_y).SetFromVector(buffer[i % self._m])
        discrete_state.get_mutable_vector(self._g_index).SetAtIndex(0, float(k))
        return EventStatus.Succeeded()


# --------------------------------------------------------------- configuration
#: Values of SensorsConfig.velocity.
VELOCITY_SOURCES = (True, "difference") + STENCILS


@dataclass
class SensorsConfig:
    """The ``sensors:`` block of an experiment YAML. Defaults: ideal sensors.

    YAML numbers must be written as floats (``0.0``, not ``0``) where a field is
    ``float | list[float]``.
    """

    #: Encoder resolution (rad or m per count) per joint, or one number for all;
    #: 0 = ideal. E.g. 2 pi / 2^17 = 4.79e-5 for a 17-bit encoder.
    encoder_resolution: list[float] | float = 0.0
    #: Joint velocity the estimators and controllers read: true (the plant's),
    #: "difference" (differences of the measured positions, then a low-pass),
    #: or, for the estimator only, a lag-free estimate at a delay
    #: (DelayedVelocityEstimator): "central" (central difference over
    #: ``velocity_window``) or "savitzky_golay" (slope of the local
    #: least-squares polynomial of ``velocity_degree``); the estimator then
    #: reads q, qdot and the torque (velocity_window/2 + one period) late, and
    #: a controller that reads sensors (``controller_sensors``) reads the
    #: "difference" estimate, filtered by ``velocity_time_constant``.
    velocity: bool | str = True
    #: tau of the velocity low-pass (s), >= 0; 0 = the plain difference.
    velocity_time_constant: float = 0.0
    #: Span 2d of the central / Savitzky-Golay window (s): an even number
    #: 2m >= 2 of sample periods (2m + 1 samples); the estimate is d late.
    velocity_window: float = 0.005
    #: Degree of the Savitzky-Golay polynomial (1 .. 2m); 1 (or 2): O(d^2)
    #: truncation, least noise; 3 (or 4): O(d^4).
    velocity_degree: int = 1
    #: Standard deviation of the white torque noise (N m), per joint or one number.
    torque_noise_sigma: list[float] | float = 0.0
    #: Constant torque bias (N m), per joint or one number.
    torque_bias: list[float] | float = 0.0
    #: Fixed delay of the sampled state and torque (control periods), >= 0.
    delay_steps: int = 0
    #: Random extra delay, uniform in 0..jitter_steps periods, >= 0.
    jitter_steps: int = 0
    #: Seed of the torque noise (and, + 1, of the jitter).
    seed: int = 0

    def is_ideal(self) -> bool:
        """True when every model is off (the paper's ideal world)."""
        return (
            np.all(np.asarray(self.encoder_resolution, float) == 0)
            and self.velocity is True
            and np.all(np.asarray(self.torque_noise_sigma, float) == 0)
            and np.all(np.asarray(self.torque_bias, float) == 0)
            and self.delay_steps == 0
            and self.jitter_steps == 0
        )

    def half_window(self, time_step: float) -> int:
        """m = velocity_window / (2 time_step), the stencil's half-window in
        samples; ValueError unless the window is 2m >= 2 periods."""
        h = _time_step(time_step)
        m = round(self.velocity_window / (2.0 * h))
        if m < 1 or abs(self.velocity_window - 2.0 * m * h) > 1e-9 * h:
            raise ValueError(
                f"sensors.velocity_window = {self.velocity_window:g} s must be an "
                f"even number >= 2 of time steps ({h:g} s)"
            )
        return int(m)

    def validate(
        self, plant: MultibodyPlant | None = None, time_step: float | None = None
    ) -> None:
        """Raises ValueError with a one-line message naming the bad field.

        With a plant: sizes are checked against its positions and velocities,
        and an encoder resolution coarser than a joint's range is an error.
        With the sample period ``time_step`` (s): the velocity window must be an
        even number of periods (the stencil's half-window m, see
        :meth:`half_window`).
        """
        if self.velocity not in VELOCITY_SOURCES or self.velocity is False:
            raise ValueError(
                "sensors.velocity must be true, 'difference', 'central' or "
                f"'savitzky_golay', got {self.velocity!r}"
            )
        window = self.velocity_window
        if isinstance(window, bool) or not (
            isinstance(window, int | float) and math.isfinite(window) and window > 0
        ):
            raise ValueError(
                f"sensors.velocity_window must be finite and > 0 (s), got {window!r}"
            )
        degree = self.velocity_degree
        if isinstance(degree, bool) or not isinstance(degree, int) or degree < 1:
            raise ValueError(
                f"sensors.velocity_degree must be an integer >= 1, got {degree!r}"
            )
        if time_step is not None and self.velocity in STENCILS:
            m = self.half_window(time_step)
            if self.velocity == "savitzky_golay" and degree > 2 * m:
                raise ValueError(
                    f"sensors.velocity_degree = {degree} needs more than the "
                    f"{2 * m + 1} samples of velocity_window = {window:g} s; "
                    f"at most {2 * m}"
                )
        tau = self.velocity_time_constant
        if not (math.isfinite(tau) and tau >= 0):
            raise ValueError(
                f"sensors.velocity_time_constant must be finite and >= 0, got {tau}"
            )
        _steps("sensors.delay_steps", self.delay_steps)
        _steps("sensors.jitter_steps", self.jitter_steps)
        _seed(self.seed)
        nq = plant.num_positions() if plant is not None else None
        nv = plant.num_velocities() if plant is not None else None
        for name, size in (
            ("encoder_resolution", nq),
            ("torque_noise_sigma", nv),
            ("torque_bias", nv),
        ):
            value = np.asarray(getattr(self, name), dtype=float)
            n = value.size if size is None else size
            _vector(f"sensors.{name}", value, n, nonnegative=name != "torque_bias")
        if plant is not None:
            res = _vector("sensors.encoder_resolution", self.encoder_resolution, nq)
            span = plant.GetPositionUpperLimits() - plant.GetPositionLowerLimits()
            bad = np.flatnonzero(np.isfinite(span) & (res > span))
            if bad.size:
                i = int(bad[0])
                raise ValueError(
                    f"sensors.encoder_resolution[{i}] = {res[i]:g} is coarser than "
                    f"the range of position {i} ('{_position_name(plant, i)}', "
                    f"{span[i]:g})"
                )


def _position_name(plant: MultibodyPlant, i: int) -> str:
    for index in plant.GetJointIndices():
        joint = plant.get_joint(index)
        if joint.num_positions() and joint.position_start() <= i < (
            joint.position_start() + joint.num_positions()
        ):
            return joint.name()
    return f"q[{i}]"


@dataclass
class MeasuredSignals:
    """Output ports of add_sensors (use them where the plant's were used)."""

    #: Measured state [q_m; v_m] (size nq + nv), as the plant's state port (the
    #: controller's, with ``controller_sensors``); None when not built.
    state: OutputPort | None
    #: Measured positions q_m (nq).
    position: OutputPort
    #: Measured (or estimated) velocities v_m (nv); None when not built.
    velocity: OutputPort | None
    #: Measured torque (nv), or None if no torque port was given.
    torque: OutputPort | None = None
    #: The blocks added, by name.
    systems: dict = field(default_factory=dict)
    #: What the estimator reads: [q; qdot] (``state``, or for a "central" /
    #: "savitzky_golay" velocity the DelayedVelocityEstimator's delayed
    #: lag-free state) ...
    estimator_state: OutputPort | None = None
    #: ... and the torque paired with it (``torque``, or the same block's
    #: delayed torque).
    estimator_torque: OutputPort | None = None
    #: How late the estimator's signals are (s): 0, or (m + 1) h.
    estimator_delay: float = 0.0


def add_sensors(
    builder: DiagramBuilder,
    plant: MultibodyPlant,
    config: SensorsConfig,
    time_step: float,
    torque_port: OutputPort | None = None,
    prefix: str = "sensors",
    measure_state: bool = True,
) -> MeasuredSignals:
    """Wires the sensor models of ``config`` on the plant's state (and torque).

        plant state --[SampleDelay]--> q, v
        q --[EncoderQuantizer]--> q_m --[VelocityEstimator]--> v_m (difference)
        [q_m; v_m] --> state
        torque_port --[SampleDelay]--> + GaussianNoiseSource (bias, sigma) --> torque
        q_m, torque --[DelayedVelocityEstimator]--> estimator_state,
                                                    estimator_torque
                                                    (central, savitzky_golay)

    With ideal sensors ``state`` is the plant's own state port and
    ``torque`` is ``torque_port`` itself (only a Demultiplexer is added, for
    the position and velocity ports), so an ideal run is bitwise the same as
    one without add_sensors. For velocity "central" or "savitzky_golay" the
    estimator's signals come from a DelayedVelocityEstimator (needs
    ``torque_port``); ``state`` is then the "difference" estimate (low-pass
    ``velocity_time_constant``) for a controller that reads sensors, built
    only when ``measure_state`` (else ``state`` and ``velocity`` are None).

    Args:
        builder: the DiagramBuilder holding ``plant``.
        plant: the finalized MultibodyPlant (its full state is measured).
        config: the sensors block; validated against the plant here.
        time_step: the sample period of the sensors (s), the control period.
        torque_port: the applied joint torque (nv), e.g. the actuation after
            saturation; optional.
        prefix: name prefix of the added systems.
        measure_state: build ``state`` for a lag-free-velocity config too.

    Returns:
        MeasuredSignals with the ports to use instead of the plant's.
    """
    config.validate(plant, time_step)
    h = _time_step(time_step)
    nq, nv = plant.num_positions(), plant.num_velocities()
    systems: dict = {}

    def add(name, system):
        systems[name] = builder.AddNamedSystem(f"{prefix}_{name}", system)
        return systems[name]

    state = plant.get_state_output_port()
    delayed = config.delay_steps > 0 or config.jitter_steps > 0
    if delayed:
        sampler = add(
            "state_delay",
            SampleDelay(
                nq + nv, h, config.delay_steps, config.jitter_steps, config.seed + 1
            ),
        )
        builder.Connect(state, sampler.get_input_port_u())
        state = sampler.get_output_port_y()
    split = add("demux", Demultiplexer([nq, nv]))
    builder.Connect(state, split.get_input_port(0))
    position, velocity = split.get_output_port(0), split.get_output_port(1)
    resolution = _vector("encoder_resolution", config.encoder_resolution, nq)
    if np.any(resolution > 0):
        encoder = add("encoder", EncoderQuantizer(resolution))
        builder.Connect(position, encoder.get_input_port_position())
        position = encoder.get_output_port_quantized_position()
    lag_free = config.velocity in STENCILS
    if (config.velocity == "difference" or lag_free) and nq != nv:
        raise ValueError(
            f"sensors.velocity: {config.velocity} needs nq = nv, the plant has "
            f"{nq}, {nv}"
        )
    if lag_free and torque_port is None:
        raise ValueError(
            f"sensors.velocity: {config.velocity} pairs the delayed state with "
            "the torque: pass torque_port"
        )
    if config.velocity == "difference" or (lag_free and measure_state):
        estimator = add(
            "velocity", VelocityEstimator(nq, h, config.velocity_time_constant)
        )
        builder.Connect(position, estimator.get_input_port_position())
        velocity = estimator.get_output_port_estimated_velocity()
    elif lag_free:
        velocity = None
    if config.is_ideal():
        state = plant.get_state_output_port()
    elif velocity is None:
        state = None
    else:
        mux = add("mux", Multiplexer([nq, nv]))
        builder.Connect(position, mux.get_input_port(0))
        builder.Connect(velocity, mux.get_input_port(1))
        state = mux.get_output_port(0)
    torque = None
    if torque_port is not None:
        if torque_port.size() != nv:
            raise ValueError(
                f"torque_port has size {torque_port.size()}, the plant has {nv} "
                "velocities"
            )
        torque = torque_port
        if delayed:
            sampler = add(
                "torque_delay",
                SampleDelay(
                    nv, h, config.delay_steps, config.jitter_steps, config.seed + 1
                ),
            )
            builder.Connect(torque, sampler.get_input_port_u())
            torque = sampler.get_output_port_y()
        sigma = _vector("torque_noise_sigma", config.torque_noise_sigma, nv)
        bias = _vector("torque_bias", config.torque_bias, nv, nonnegative=False)
        if np.any(sigma > 0) or np.any(bias != 0):
            torque = add_torque_noise(
                builder, torque, sigma, bias, h, config.seed, f"{prefix}_torque_noise"
            )
    signals = MeasuredSignals(state, position, velocity, torque, systems)
    signals.estimator_state, signals.estimator_torque = state, torque
    if lag_free:
        m = config.half_window(h)
        weights = derivative_stencil(config.velocity, m, config.velocity_degree)
        block = add("delayed_velocity", DelayedVelocityEstimator(nq, h, weights))
        builder.Connect(position, block.get_input_port_position())
        builder.Connect(torque, block.get_input_port_torque())
        signals.estimator_state = block.get_output_port_estimated_state()
        signals.estimator_torque = block.get_output_port_torque()
        signals.estimator_delay = block.delay
    return signals
