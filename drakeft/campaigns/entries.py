"""The sensor entries and robots of a benchmark grid: parsing, the checks
against each robot, and the settings each estimator runs with
(drakeft.campaigns.settings). Every error is a one-line BenchmarkConfigError
naming the grid entry.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from drakeft.campaigns.errors import BenchmarkConfigError

__all__ = [
    "ENTRY_KEYS",
    "ESTIMATOR_KEYS",
    "REGRESSORS",
    "SensorSettings",
    "check_entry",
    "choose",
    "fail",
    "joint_values",
    "number",
    "robots_of",
    "sensor_entry",
]

#: Regressors of a sensor entry: the plant's acceleration, or the momentum form.
REGRESSORS = ("acceleration", "filtered")
#: Keys of a sensor entry besides the SensorsConfig fields.
ENTRY_KEYS = ("friction", "armature", "regressor")
#: Keys of an estimator entry besides the estimator's gains.
ESTIMATOR_KEYS = ("filter_time_constant",)


@dataclass
class SensorSettings:
    """A sensor entry of the grid: what the estimator measures, and the plant.

    Attributes:
        torque_noise_sigma: std (N m) of white Gaussian torque noise (one
            number). With no other field set, the noise of the first benchmark
            (a Drake RandomSource drawn once per estimator period, seeded by
            the cell's seed; the torque and the acceleration are otherwise
            exact), so that grid's results do not change.
        sensors: the other fields of the dynamic experiment's ``sensors:``
            block (drakeft.systems.sensors.SensorsConfig), as given; with any
            of them the whole SensorsConfig (its torque noise included) is
            the dynamic experiment's sensor blocks (add_sensors), its seed the
            cell's seed.
        friction: the dynamic experiment's ``friction:`` (viscous, coulomb:
            a number for every joint or one per joint; coulomb_velocity), as
            given; in the plant and in the estimator's model.
        armature: a number for every joint or one per joint (kg m^2), or [].
        regressor: "acceleration" (the plant's acceleration) or "filtered"
            (the acceleration-free momentum form).
    """

    torque_noise_sigma: float = 0.0
    sensors: dict = field(default_factory=dict)
    friction: dict = field(default_factory=dict)
    armature: list | float = field(default_factory=list)
    regressor: str = "acceleration"

    @property
    def legacy(self) -> bool:
        """True for a torque-noise-only entry (the first benchmark's cells)."""
        return (
            not self.sensors
            and not self.friction
            and not self.armature
            and self.regressor == "acceleration"
        )

    def record(self) -> dict:
        """The fields that determine the cell (those left at their defaults are
        left out, so a torque-noise-only entry keeps its first hash)."""
        out = {"torque_noise_sigma": self.torque_noise_sigma}
        if self.sensors:
            out["sensors"] = self.sensors
        if self.friction:
            out["friction"] = self.friction
        if self.armature:
            out["armature"] = self.armature
        if self.regressor != "acceleration":
            out["regressor"] = self.regressor
        return out


def fail(msg: str):
    raise BenchmarkConfigError(msg)


def number(where: str, value, *, positive: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        fail(f"{where} must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value) or (value <= 0 if positive else value < 0):
        fail(f"{where} must be finite and {'> 0' if positive else '>= 0'}, got {value}")
    return value


def joint_values(where: str, value) -> float | list[float]:
    """A number >= 0 for every joint, or a list of numbers >= 0."""
    if isinstance(value, list):
        if not value:
            fail(f"{where} must be a number or a non-empty list of numbers")
        return [number(f"{where}[{i}]", x, positive=False) for i, x in enumerate(value)]
    return number(where, value, positive=False)


def sensor_entry(label: str, spec) -> SensorSettings:
    """A SensorSettings from the grid's ``sensors.LABEL`` mapping (checked
    field by field; sizes against each robot in :func:`check_entry`)."""
    from drakeft.systems.sensors import SensorsConfig

    where = f"sensors.{label}"
    spec = {} if spec is None else spec
    if not isinstance(spec, dict):
        fail(f"{where} must be a mapping")
    sensor_fields = [
        f.name for f in dataclasses.fields(SensorsConfig) if f.name != "seed"
    ]
    known = sensor_fields + list(ENTRY_KEYS)
    for k in spec:
        if k == "seed":
            fail(f"{where}: seed is the cell's (the grid's seeds), not a sensor field")
        if k not in known:
            fail(f"{where}: unknown field {k!r} (fields: {', '.join(known)})")
    sensors = {}
    for k, v in spec.items():
        if k in ENTRY_KEYS or k == "torque_noise_sigma":
            continue
        if k == "velocity":
            if not (v is True or isinstance(v, str)):
                fail(f"{where}.velocity must be true or a name, got {v!r}")
            sensors[k] = v
        elif k in ("velocity_degree", "delay_steps", "jitter_steps"):
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                fail(f"{where}.{k} must be an integer >= 0, got {v!r}")
            sensors[k] = v
        elif k in ("encoder_resolution", "torque_bias"):
            sensors[k] = joint_values(f"{where}.{k}", v)
        else:
            sensors[k] = number(f"{where}.{k}", v, positive=False)
    sigma = number(
        f"{where}.torque_noise_sigma",
        spec.get("torque_noise_sigma", 0.0),
        positive=False,
    )
    try:
        SensorsConfig(**sensors, torque_noise_sigma=sigma).validate()
    except ValueError as e:
        fail(f"{where}: {e}")
    friction = spec.get("friction", {}) or {}
    if not isinstance(friction, dict):
        fail(f"{where}.friction must be a mapping (viscous, coulomb, coulomb_velocity)")
    for k in friction:
        if k not in ("viscous", "coulomb", "coulomb_velocity"):
            fail(
                f"{where}.friction: unknown field {k!r} "
                "(fields: viscous, coulomb, coulomb_velocity)"
            )
    friction = {
        k: (
            number(f"{where}.friction.{k}", v)
            if k == "coulomb_velocity"
            else joint_values(f"{where}.friction.{k}", v)
        )
        for k, v in friction.items()
    }
    armature = spec.get("armature", [])
    armature = joint_values(f"{where}.armature", armature) if armature != [] else []
    regressor = spec.get("regressor", "acceleration")
    if regressor not in REGRESSORS:
        fail(
            f"{where}.regressor must be one of {', '.join(REGRESSORS)}, "
            f"got {regressor!r}"
        )
    return SensorSettings(
        torque_noise_sigma=sigma,
        sensors=sensors,
        friction=friction,
        armature=armature,
        regressor=regressor,
    )


def check_entry(label: str, settings: SensorSettings, robot: str, model, step) -> None:
    """Sizes of ``sensors.LABEL`` against the robot's joints, and the sensor
    blocks' own check against its plant and the sensor period."""
    from drakeft.systems.sensors import SensorsConfig

    n = int(model.num_joints)
    where = f"sensors.{label}"
    lists = {f"friction.{k}": v for k, v in settings.friction.items()}
    lists["armature"] = settings.armature
    lists.update(settings.sensors)
    for k, v in lists.items():
        if isinstance(v, list) and v and len(v) != n:
            fail(
                f"{where}.{k} has {len(v)} values, robot {robot} has {n} joints "
                f"(give one number for every joint, or {n})"
            )
    cfg = SensorsConfig(
        **settings.sensors, torque_noise_sigma=settings.torque_noise_sigma
    )
    try:
        cfg.validate(model.plant, step)
    except ValueError as e:
        fail(f"{where} (robot {robot}): {e}")


def robots_of(data, base_dir) -> tuple[list[str], dict]:
    from drakeft.robots import ROBOTS, robot_config

    robots = data["robots"]
    if not isinstance(robots, list) or not robots:
        fail("robots must be a non-empty list of names or robot YAML files")
    specs = {}
    for r in robots:
        if not isinstance(r, str) or not r:
            fail(f"robots: {r!r} is not a robot name or a robot YAML file")
        if robots.count(r) > 1:
            fail(f"robots lists {r!r} twice")
        if r in ROBOTS:
            continue
        if not r.endswith((".yaml", ".yml")):
            fail(
                f"unknown robot {r!r} (registered: {', '.join(ROBOTS)}; or a "
                "robot YAML file)"
            )
        try:
            specs[r] = robot_config(r, base_dir)
        except ValueError as e:
            fail(f"robots: {r}: {str(e).splitlines()[0]}")
    return list(robots), specs


def choose(robots, specs, sensors, estimators, duration, h, step, files) -> dict:
    """The settings of every (robot, sensor entry, estimator): the grid's, the
    rule's where the grid leaves them out (drakeft.campaigns.settings)."""
    from drakeft.campaigns.settings import choose_settings, dynamic_config
    from drakeft.robots import load_robot

    chosen = {}
    for r in robots:
        n = int(load_robot(specs.get(r, r)).num_joints)
        for slabel, settings in sensors.items():
            config = dynamic_config(
                specs.get(r, r),
                settings,
                num_joints=n,
                duration=duration,
                time_step=h,
                sensor_step=step,
                excitation_file=files.get(r, ""),
            )
            for elabel, spec in estimators.items():
                try:
                    chosen[r, slabel, elabel] = choose_settings(spec, config)
                except ValueError as e:
                    fail(f"sensors.{slabel} (robot {r}, estimators.{elabel}): {e}")
    return chosen
