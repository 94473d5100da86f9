"""load_robot: the RobotModel of a robot spec, cached per config.

Layer: models.
"""

from __future__ import annotations

from pathlib import Path

from drakeft.robots.config_io import config_key, robot_config
from drakeft.robots.model import RobotModel

__all__ = ["load_robot"]


_CACHE: dict[tuple, RobotModel] = {}


def load_robot(spec, base_dir: str | Path | None = None) -> RobotModel:
    """The RobotModel of ``spec`` (see :func:`robot_config`), cached per config.

    Examples: ``load_robot("panda")``, ``load_robot("my_arm.yaml")``,
    ``load_robot({"urdf": "arm.urdf", "lock": {"finger": 0.0}})``.
    """
    config = robot_config(spec, base_dir)
    # an edited URDF is a new model
    key = (*config_key(config), Path(config.urdf).stat().st_mtime_ns)
    model = _CACHE.get(key)
    if model is None:
        model = RobotModel(config)
        _CACHE[key] = model
    return model
