"""The argument checks of the controllers' constructors (one set for every law).

Gains and time constants are checked once, at construction, with ``ValueError``
naming the argument and its offending value. The drakeft.dynamics classes are
recognised without importing drakeft.dynamics (which imports pydrake): while it
is not imported, no object is an instance of them.

Layer: online. Imports numpy and math only.
"""

from __future__ import annotations

import math
import sys

import numpy as np

__all__ = [
    "check_initial_parameters",
    "check_model_and_base",
    "check_regressor_and_base",
    "check_scalar",
    "check_vector",
    "is_dynamics_instance",
]


def check_vector(name: str, value, n: int, positive: bool, allow_zero: bool = False):
    """``value`` as a contiguous (n,) float64 array (a scalar is repeated n
    times); ValueError unless real, finite and, if ``positive``, > 0 (>= 0 with
    ``allow_zero``)."""
    if np.iscomplexobj(value):
        raise ValueError(f"{name} must be real, got a complex array")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numbers, got {str(value)[:80]}") from None
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name} must have {n} entries, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    if positive:
        ok = arr >= 0 if allow_zero else arr > 0
        if not np.all(ok):
            bound = ">= 0" if allow_zero else "> 0"
            raise ValueError(f"{name} must be {bound}, got {arr.tolist()}")
    return np.ascontiguousarray(arr)


def check_scalar(name: str, value, allow_zero: bool = False) -> float:
    """``value`` as a float; ValueError unless real, finite and > 0 (>= 0 with
    ``allow_zero``)."""
    if isinstance(value, complex) or np.iscomplexobj(value):
        raise ValueError(f"{name} must be real, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be finite and {bound}, got {value!r}")
    return v


def is_dynamics_instance(obj, class_name: str) -> bool:
    """isinstance(obj, drakeft.dynamics.<class_name>) without importing pydrake.

    drakeft.dynamics defines the class, so while it is not imported no object is
    an instance of it (and, in a process without Drake, it never is)."""
    dynamics = sys.modules.get("drakeft.dynamics")
    return dynamics is not None and isinstance(obj, getattr(dynamics, class_name))


def check_regressor_and_base(regressor, base_parameters) -> None:
    """drakeft.dynamics.check_regressor_and_base, without importing pydrake."""
    if not is_dynamics_instance(regressor, "InertialRegressor"):
        raise ValueError(
            f"regressor must be an InertialRegressor, got {type(regressor).__name__}"
        )
    sys.modules["drakeft.dynamics"].check_regressor_and_base(regressor, base_parameters)


def check_model_and_base(model, base_parameters) -> np.ndarray:
    """The estimate's columns of a drakeft.dynamics.DynamicRegressor ``model``
    (all of them for ``base_parameters`` None, else its column_indices);
    ValueError unless ``model`` is one and ``base_parameters`` reduces its
    parameters."""
    if not is_dynamics_instance(model, "DynamicRegressor"):
        raise ValueError(
            f"model must be a DynamicRegressor, got {type(model).__name__}"
        )
    p = int(model.num_parameters)
    if base_parameters is None:
        return np.arange(p, dtype=np.intp)
    if base_parameters.num_standard != p:
        raise ValueError(
            f"base_parameters reduce {base_parameters.num_standard} "
            f"parameters, the model has {p}"
        )
    return np.asarray(base_parameters.column_indices, dtype=np.intp)


def check_initial_parameters(value, p: int) -> np.ndarray:
    """Phi_hat(0) as a (p,) float64 array: zeros for None; ValueError unless
    real and p finite numbers."""
    if value is None:
        return np.zeros(p)
    if np.iscomplexobj(value):
        raise ValueError("initial_parameters must be real, got complex")
    phi0 = np.asarray(value, dtype=float)
    if phi0.shape != (p,) or not np.all(np.isfinite(phi0)):
        raise ValueError(
            f"initial_parameters must be {p} finite numbers, got shape {phi0.shape}"
        )
    return phi0
