r"""The shared plumbing of the online estimators of the dynamic (inertial)
parameters: gradient, RLS, DREM, composite and concurrent learning (one module
each in this package; their kernels are drakeft.kernels.estimators).

Layer: online (no pydrake). Each class implements the handbook's estimator
protocol, so the generic LeafSystem wrapper ``drakeft.systems.estimators.
EstimatorSystem`` runs any of them, and the benchmark swaps them by name
(``drakeft.online.registry.ESTIMATORS``).

Measurement model (all of them): y = S Phi (+ noise), S (N x P), y (N,). For the
paper's acceleration form S = S_r(q, qdot, qddot) in base coordinates (eq. 13-16)
and y = tau (N m); for the filtered form S = S_f, y = tau_f. Phi_hat is in the
units of the regressor's parameters (kg, kg m, kg m^2 and their base combinations).

Protocol (handbook, "Online estimators")::

    num_parameters, num_outputs, state_size
    initial_state() -> (state_size,)
    step(state, h, S, y) -> bool          # in place; False = sample rejected
    estimate(state) -> (P,) view;  excitation(state) -> float;  rejected(state) -> int
    update(h, S, y) -> (P,)               # on an internal state

State layout, common to the five classes: ``state[:P]`` is Phi_hat,
``state[P]`` the number of rejected samples, ``state[P + 1]`` a law-specific
scalar (documented per class), then the law's own memory.

A sample is rejected (the estimate and every memory are left unchanged, the
count goes up) when h is not finite and > 0, when S or y has a non-finite entry,
or when the law's small linear system is not numerically positive definite.
A shape mismatch of S or y is a programming error: ValueError.

Every update is one numba kernel working in preallocated workspaces (no
allocation per step, except the concurrent-learning stack selection, which runs
at most once per ``record_interval``).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["OnlineEstimator", "check_positive"]


def check_positive(name: str, value, *, allow_zero: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating):
        raise ValueError(f"{name} must be a number, got {value!r}")
    value = float(value)
    ok = value >= 0.0 if allow_zero else value > 0.0
    if not (math.isfinite(value) and ok):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be finite and {bound}, got {value!r}")
    return value


class OnlineEstimator:
    """The base of the online estimators: shared protocol plumbing (sizes,
    checks, the internal state of ``update``)."""

    _extra: int = 0  # state entries after [Phi_hat; rejected; scalar]

    def __init__(self, num_parameters: int, num_outputs: int, initial_estimate=None):
        for name, value in (
            ("num_parameters", num_parameters),
            ("num_outputs", num_outputs),
        ):
            if isinstance(value, bool) or not isinstance(value, int | np.integer):
                raise ValueError(f"{name} must be an int, got {value!r}")
            if value < 1:
                raise ValueError(f"{name} must be >= 1, got {value}")
        self.num_parameters = int(num_parameters)
        self.num_outputs = int(num_outputs)
        p = self.num_parameters
        if initial_estimate is None:
            theta0 = np.zeros(p)
        else:
            theta0 = np.asarray(initial_estimate, dtype=float)
            if theta0.shape != (p,) or not np.all(np.isfinite(theta0)):
                raise ValueError(
                    f"initial_estimate must be finite with shape ({p},), got "
                    f"shape {theta0.shape}"
                )
        self._theta0 = theta0.copy()
        self._internal: np.ndarray | None = None

    @property
    def state_size(self) -> int:
        return self.num_parameters + 2 + self._extra

    def initial_state(self) -> np.ndarray:
        x = np.zeros(self.state_size)
        x[: self.num_parameters] = self._theta0
        self._init_memory(x)
        return x

    def _init_memory(self, x: np.ndarray) -> None:
        pass

    def _inputs(self, state, S, y):
        """Returns (state, S, y) as the kernels need them, or raises ValueError.
        Fast path when they already are C-contiguous float64 of the right shape."""
        n, p = self.num_outputs, self.num_parameters
        if not (
            type(S) is np.ndarray and S.dtype == np.float64 and S.flags.c_contiguous
        ):
            S = np.ascontiguousarray(S, dtype=float)
        if not (
            type(y) is np.ndarray and y.dtype == np.float64 and y.flags.c_contiguous
        ):
            y = np.ascontiguousarray(y, dtype=float)
        if S.shape != (n, p):
            raise ValueError(f"S must have shape ({n}, {p}), got {S.shape}")
        if y.shape != (n,):
            raise ValueError(f"y must have shape ({n},), got {y.shape}")
        if (
            type(state) is not np.ndarray
            or state.dtype != np.float64
            or state.shape != (self.state_size,)
            or not state.flags.c_contiguous
        ):
            raise ValueError(
                f"state must be a C-contiguous float64 array of shape "
                f"({self.state_size},)"
            )
        return state, S, y

    def estimate(self, state) -> np.ndarray:
        """Phi_hat (P,), a view into ``state``."""
        return state[: self.num_parameters]

    def rejected(self, state) -> int:
        """Number of rejected samples so far."""
        return int(state[self.num_parameters])

    def update(self, h: float, S, y) -> np.ndarray:
        """step() on an internal state (created on first use); returns a copy of
        Phi_hat. For hardware callbacks that keep no state of their own."""
        if self._internal is None:
            self._internal = self.initial_state()
        self.step(self._internal, h, S, y)
        return self.estimate(self._internal).copy()

    def reset(self) -> None:
        """Forgets the internal state of ``update``."""
        self._internal = None
