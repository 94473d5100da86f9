"""add_sensors: the sensor models of a SensorsConfig, wired between the plant
and the estimators.

Layer: systems.
"""

from dataclasses import dataclass, field

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import DiagramBuilder, OutputPort
from pydrake.systems.primitives import Demultiplexer, Multiplexer

from drakeft.systems.sensors.checks import check_time_step, check_vector
from drakeft.systems.sensors.config import SensorsConfig
from drakeft.systems.sensors.delay import SampleDelay
from drakeft.systems.sensors.delayed_velocity import (
    STENCILS,
    DelayedVelocityEstimator,
    derivative_stencil,
)
from drakeft.systems.sensors.encoder import EncoderQuantizer
from drakeft.systems.sensors.noise import add_torque_noise
from drakeft.systems.sensors.velocity import VelocityEstimator

__all__ = ["MeasuredSignals", "add_sensors", "measured_state_port"]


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


def measured_state_port(
    plant: MultibodyPlant, model_instance: ModelInstanceIndex | None = None
) -> OutputPort:
    """The state port add_sensors measures: ``model_instance``'s, or (None) the
    whole plant's, which is an arm's only when one model instance has state.

    Raises ValueError for None on a plant holding several models with state
    (e.g. two arms): the sensors must be told which one they measure.
    """
    if model_instance is not None:
        return plant.get_state_output_port(model_instance)
    moving = [
        plant.GetModelInstanceName(i)
        for i in map(ModelInstanceIndex, range(plant.num_model_instances()))
        if plant.num_positions(i) + plant.num_velocities(i) > 0
    ]
    if len(moving) > 1:
        raise ValueError(
            f"the plant holds {len(moving)} model instances with state "
            f"({', '.join(moving)}): pass model_instance, the one the sensors "
            "measure"
        )
    return plant.get_state_output_port()


def add_sensors(
    builder: DiagramBuilder,
    plant: MultibodyPlant,
    config: SensorsConfig,
    time_step: float,
    torque_port: OutputPort | None = None,
    prefix: str = "sensors",
    measure_state: bool = True,
    model_instance: ModelInstanceIndex | None = None,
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
        plant: the finalized MultibodyPlant.
        config: the sensors block; validated against the plant here.
        time_step: the sample period of the sensors (s), the control period.
        torque_port: the applied joint torque (nv), e.g. the actuation after
            saturation; optional.
        prefix: name prefix of the added systems.
        measure_state: build ``state`` for a lag-free-velocity config too.
        model_instance: the arm whose state is measured
            (``plant.get_state_output_port(model_instance)``; q, v and the
            torque are that instance's). None: the whole plant's state, which
            needs a plant with one model instance that has state (one arm).

    Returns:
        MeasuredSignals with the ports to use instead of the plant's.
    """
    plant_state = measured_state_port(plant, model_instance)
    config.validate(plant, time_step, model_instance)
    h = check_time_step(time_step)
    if model_instance is None:
        nq, nv = plant.num_positions(), plant.num_velocities()
    else:
        nq = plant.num_positions(model_instance)
        nv = plant.num_velocities(model_instance)
    systems: dict = {}

    def add(name, system):
        systems[name] = builder.AddNamedSystem(f"{prefix}_{name}", system)
        return systems[name]

    state = plant_state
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
    resolution = check_vector("encoder_resolution", config.encoder_resolution, nq)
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
        state = plant_state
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
        sigma = check_vector("torque_noise_sigma", config.torque_noise_sigma, nv)
        bias = check_vector("torque_bias", config.torque_bias, nv, nonnegative=False)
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
