"""SensorsConfig: the ``sensors:`` block of an experiment YAML.

Layer: systems.
"""

import math
from dataclasses import dataclass

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

from drakeft.systems.sensors.checks import (
    check_seed,
    check_steps,
    check_time_step,
    check_vector,
)
from drakeft.systems.sensors.delayed_velocity import STENCILS

__all__ = ["DEFAULT_VELOCITY_WINDOW", "VELOCITY_SOURCES", "SensorsConfig"]

#: Values of SensorsConfig.velocity.
VELOCITY_SOURCES = (True, "difference") + STENCILS
#: The window (s) of an unset ``velocity_window`` where no rule chooses one
#: (issue 11's value: the payload experiment, the benchmark campaigns, the
#: driver). The dynamic experiment chooses it from the declared signals
#: (drakeft.experiments.dynamic.auto, issue 20).
DEFAULT_VELOCITY_WINDOW = 0.005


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
    #: None (unset): the dynamic experiment chooses it from the encoder
    #: resolution, the period and the reference's motion
    #: (drakeft.experiments.dynamic.auto); elsewhere DEFAULT_VELOCITY_WINDOW.
    velocity_window: float | None = None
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

    def window(self, time_step: float | None = None) -> float:
        """The window (s): ``velocity_window``, or DEFAULT_VELOCITY_WINDOW
        when it is unset (None) and no rule has chosen it; with the sample
        period ``time_step``, an unset window is the even number of periods
        nearest DEFAULT_VELOCITY_WINDOW (at least two: 5 ms at 0.5 ms, 4 ms at
        1 ms), so that a default is never refused for its own period."""
        w = self.velocity_window
        if w is not None:
            return w
        if time_step is None:
            return DEFAULT_VELOCITY_WINDOW
        h = check_time_step(time_step)
        return 2.0 * max(1, round(DEFAULT_VELOCITY_WINDOW / (2.0 * h))) * h

    def half_window(self, time_step: float) -> int:
        """m = window() / (2 time_step), the stencil's half-window in
        samples; ValueError unless the window is 2m >= 2 periods."""
        h = check_time_step(time_step)
        w = self.window(h)
        m = round(w / (2.0 * h))
        if m < 1 or abs(w - 2.0 * m * h) > 1e-9 * h:
            raise ValueError(
                f"sensors.velocity_window = {w:g} s must be an even number >= 2 "
                f"of time steps ({h:g} s)"
            )
        return int(m)

    def validate(
        self,
        plant: MultibodyPlant | None = None,
        time_step: float | None = None,
        model_instance: ModelInstanceIndex | None = None,
    ) -> None:
        """Raises ValueError with a one-line message naming the bad field.

        With a plant: sizes are checked against its positions and velocities
        (those of ``model_instance`` if given, else the whole plant's), and an
        encoder resolution coarser than a joint's range is an error.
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
        if window is not None and (
            isinstance(window, bool)
            or not (
                isinstance(window, int | float) and math.isfinite(window) and window > 0
            )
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
                w = self.window(time_step)
                raise ValueError(
                    f"sensors.velocity_degree = {degree} needs more than the "
                    f"{2 * m + 1} samples of velocity_window = {w:g} s; "
                    f"at most {2 * m}"
                )
        tau = self.velocity_time_constant
        if not (math.isfinite(tau) and tau >= 0):
            raise ValueError(
                f"sensors.velocity_time_constant must be finite and >= 0, got {tau}"
            )
        check_steps("sensors.delay_steps", self.delay_steps)
        check_steps("sensors.jitter_steps", self.jitter_steps)
        check_seed(self.seed)
        nq = nv = None
        if plant is not None and model_instance is None:
            nq, nv = plant.num_positions(), plant.num_velocities()
        elif plant is not None:
            nq = plant.num_positions(model_instance)
            nv = plant.num_velocities(model_instance)
        for name, size in (
            ("encoder_resolution", nq),
            ("torque_noise_sigma", nv),
            ("torque_bias", nv),
        ):
            value = np.asarray(getattr(self, name), dtype=float)
            n = value.size if size is None else size
            check_vector(f"sensors.{name}", value, n, nonnegative=name != "torque_bias")
        if plant is not None:
            res = check_vector(
                "sensors.encoder_resolution", self.encoder_resolution, nq
            )
            span = plant.GetPositionUpperLimits() - plant.GetPositionLowerLimits()
            index = np.arange(plant.num_positions())
            if model_instance is not None:
                span = plant.GetPositionsFromArray(model_instance, span)
                index = plant.GetPositionsFromArray(model_instance, index)
            bad = np.flatnonzero(np.isfinite(span) & (res > span))
            if bad.size:
                i = int(bad[0])
                name = _position_name(plant, int(index[i]))
                raise ValueError(
                    f"sensors.encoder_resolution[{i}] = {res[i]:g} is coarser than "
                    f"the range of position {i} ('{name}', {span[i]:g})"
                )


def _position_name(plant: MultibodyPlant, i: int) -> str:
    for index in plant.GetJointIndices():
        joint = plant.get_joint(index)
        if joint.num_positions() and joint.position_start() <= i < (
            joint.position_start() + joint.num_positions()
        ):
            return joint.name()
    return f"q[{i}]"
