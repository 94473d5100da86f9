"""Periodic band-limited excitation trajectories (Swevers et al., the paper's [15]).

Each joint follows a finite Fourier series with base frequency omega_f (rad/s)
and L harmonics:

    q_i(t)     = q_i0 + sum_l  a_il/(omega_f l) sin(omega_f l t)
                              - b_il/(omega_f l) cos(omega_f l t),
    qdot_i(t)  = sum_l a_il cos(omega_f l t) + b_il sin(omega_f l t),
    qddot_i(t) = sum_l omega_f l (-a_il sin(omega_f l t) + b_il cos(omega_f l t)).

The coefficients are constrained so that the arm starts at rest at a given
pose q(0) = q_start (the ready pose; 0 for the paper's experiment, Section V-B),
qdot(0) = qddot(0) = 0:

    sum_l a_il = 0,   sum_l l b_il = 0,   q_i0 = q_start,i + sum_l b_il/(omega_f l).

With these constraints q(t) - q_start is linear in (a, b), so a per-joint scale
keeps the trajectory inside position and velocity limits
(drakeft.excitation.search).

Layer: numerics. Imports nothing from drakeft's systems. (No ``from __future__
import annotations`` here: pydrake's YAML loader reads the dataclass field types.)
"""

import dataclasses
import math
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

from drakeft.kernels.excitation import fourier_evaluate

__all__ = [
    "FourierExcitationConfig",
    "FourierExcitation",
    "check_initial_position",
    "constrain_coefficients",
]


@dataclasses.dataclass
class FourierExcitationConfig:
    """The coefficients of a Fourier excitation trajectory, as stored in YAML.

    Attributes:
        period: trajectory period T_f = 2 pi / omega_f (s).
        a: cosine coefficients of qdot, one row per joint, L per row (rad/s).
        b: sine coefficients of qdot, one row per joint, L per row (rad/s).
        offset: q_i0 (rad), one per joint. It is implied by b and
            initial_position; `FourierExcitation.from_config` checks that it
            matches.
        cond_stacked_base_regressor: cond(S_r stacked over one period) reported by
            the search that produced the coefficients (informative only).
        note: free text: how the coefficients were produced.
        initial_position: q(0) (rad), one per joint; [] = zeros (the paper's).
        robot: the robot the trajectory was designed for ("" = not recorded).
        time_step: the control period the design checked (s); 0 = not recorded.
        closed_loop_spectral_radius: of the sampled FT loop with the default
            gains (drakeft.stability.default_gains) along the trajectory; 0 =
            not computed.
        max_damping_step_ratio: max over the trajectory of h lambda_max(M^-1 K)
            for those gains' loop damping K (< 2 for the explicit loop); 0 =
            not computed.
    """

    period: float = 10.0
    a: list[list[float]] = dataclasses.field(default_factory=list)
    b: list[list[float]] = dataclasses.field(default_factory=list)
    offset: list[float] = dataclasses.field(default_factory=list)
    cond_stacked_base_regressor: float = float("nan")
    note: str = ""
    initial_position: list[float] = dataclasses.field(default_factory=list)
    robot: str = ""
    time_step: float = 0.0
    closed_loop_spectral_radius: float = 0.0
    max_damping_step_ratio: float = 0.0


def constrain_coefficients(a, b, base_frequency: float, initial_position=None):
    """Projects free coefficients onto q(0) = q_start, qdot(0) = qddot(0) = 0.

    The first harmonic absorbs the constraints: a_i1 = -sum_{l>1} a_il and
    b_i1 = -sum_{l>1} l b_il. Returns (a, b, offset); q_start (rad) defaults
    to 0.
    """
    a = np.array(a, dtype=float, copy=True)
    b = np.array(b, dtype=float, copy=True)
    if a.ndim != 2 or a.shape != b.shape or a.shape[1] < 2:
        raise ValueError(
            f"a and b must be (N, L) with L >= 2, got {a.shape}, {b.shape}"
        )
    harmonics = np.arange(1, a.shape[1] + 1)
    a[:, 0] = -a[:, 1:].sum(axis=1)
    b[:, 0] = -(harmonics[1:] * b[:, 1:]).sum(axis=1)
    offset = (b / (base_frequency * harmonics)).sum(axis=1)
    if initial_position is not None:
        offset = offset + check_initial_position(initial_position, a.shape[0])
    return a, b, offset


def check_initial_position(initial_position, n: int) -> np.ndarray:
    q0 = np.asarray(initial_position, dtype=float)
    if q0.shape != (n,) or not np.all(np.isfinite(q0)):
        raise ValueError(f"initial_position must be {n} finite values, got {q0}")
    return q0


class FourierExcitation:
    """A periodic Fourier-series joint trajectory (see the module docstring).

    Args:
        a, b: (N, L) coefficients of qdot (rad/s).
        offset: (N,) q_i0 (rad).
        period: T_f (s), > 0.
    """

    def __init__(self, a, b, offset, period: float):
        a = np.asarray(a, dtype=float)
        b = np.asarray(b, dtype=float)
        offset = np.asarray(offset, dtype=float)
        if not (math.isfinite(period) and period > 0):
            raise ValueError(f"period must be finite and > 0, got {period}")
        if a.ndim != 2 or a.shape != b.shape or offset.shape != (a.shape[0],):
            raise ValueError(
                f"expected a, b (N, L) and offset (N,), got {a.shape}, {b.shape}, "
                f"{offset.shape}"
            )
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
            raise ValueError("Fourier coefficients must be finite")
        self.a = np.ascontiguousarray(a)
        self.b = np.ascontiguousarray(b)
        self.offset = np.ascontiguousarray(offset)
        self.period = float(period)
        self.base_frequency = 2.0 * math.pi / self.period
        self.harmonics = np.arange(1, a.shape[1] + 1, dtype=float)
        self._w = self.base_frequency * self.harmonics

    @property
    def num_joints(self) -> int:
        return self.a.shape[0]

    @classmethod
    def from_config(cls, config: FourierExcitationConfig) -> "FourierExcitation":
        dut = cls(config.a, config.b, config.offset, config.period)
        n = dut.num_joints
        q0 = (
            check_initial_position(config.initial_position, n)
            if config.initial_position
            else None
        )
        implied = (dut.b / (dut.base_frequency * dut.harmonics)).sum(axis=1)
        if q0 is not None:
            implied = implied + q0
        if not np.allclose(implied, dut.offset, rtol=0, atol=1e-9):
            start = "0" if q0 is None else f"initial_position {q0}"
            raise ValueError(
                f"offset {dut.offset} does not match q(0) = {start} (implied {implied})"
            )
        return dut

    @classmethod
    def load(cls, path: str | Path) -> "FourierExcitation":
        """Loads coefficients from a YAML file holding a FourierExcitationConfig."""
        config = yaml_load_typed(schema=FourierExcitationConfig, filename=str(path))
        return cls.from_config(config)

    def to_config(self, **kwargs) -> FourierExcitationConfig:
        return FourierExcitationConfig(
            period=self.period,
            a=self.a.tolist(),
            b=self.b.tolist(),
            offset=self.offset.tolist(),
            **kwargs,
        )

    def save(self, path: str | Path, **kwargs) -> None:
        """Writes the coefficients and ``kwargs`` (FourierExcitationConfig fields)
        as YAML; fields left at their defaults are not written."""
        text = yaml_dump_typed(
            self.to_config(**kwargs), defaults=FourierExcitationConfig()
        )
        Path(path).write_text(text)

    def evaluate(self, t: float):
        """Returns (q_d, qdot_d, qddot_d) at time t (s): rad, rad/s, rad/s^2."""
        out = np.empty((3, self.a.shape[0]))
        fourier_evaluate(self.a, self.b, self.offset, self._w, float(t), out)
        return out[0], out[1], out[2]

    def evaluate_batch(self, times):
        """Vectorized `evaluate`: returns three (K, N) arrays."""
        times = np.asarray(times, dtype=float)
        w = self.base_frequency * self.harmonics
        s = np.sin(np.outer(times, w))  # (K, L)
        c = np.cos(np.outer(times, w))
        q = self.offset + (s / w) @ self.a.T - (c / w) @ self.b.T
        qd = c @ self.a.T + s @ self.b.T
        qdd = (c * w) @ self.b.T - (s * w) @ self.a.T
        return q, qd, qdd
