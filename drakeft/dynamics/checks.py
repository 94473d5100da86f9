"""check_regressor_and_base: the argument check of the blocks that take a
regressor and its base parameters.

Layer: numerics.
"""

from __future__ import annotations

from drakeft.dynamics.base import BaseParameters
from drakeft.dynamics.inertial import InertialRegressor

__all__ = ["check_regressor_and_base"]


def check_regressor_and_base(regressor, base_parameters, allow_no_base=True) -> None:
    """ValueError unless ``regressor`` is an InertialRegressor and
    ``base_parameters`` a BaseParameters of its standard parameters (or None,
    meaning all of them, when ``allow_no_base``)."""
    if not isinstance(regressor, InertialRegressor):
        raise ValueError(
            f"regressor must be an InertialRegressor, got {type(regressor).__name__}"
        )
    if base_parameters is None:
        if not allow_no_base:
            raise ValueError("base_parameters must be a BaseParameters, got None")
        return
    if not isinstance(base_parameters, BaseParameters):
        raise ValueError(
            "base_parameters must be a BaseParameters or None, got "
            f"{type(base_parameters).__name__}"
        )
    if base_parameters.num_standard != regressor.num_parameters:
        raise ValueError(
            f"base_parameters reduce {base_parameters.num_standard} standard "
            f"parameters, the regressor has {regressor.num_parameters}"
        )
