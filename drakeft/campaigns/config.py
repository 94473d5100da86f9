"""The benchmark grid (BENCH.yaml) and its expansion into cells.

A grid::

    robots: [baxter]                 # robot names
    estimators:                      # label: {kind: ..., gains...} (online.registry)
      ft: {kind: ft}
      rls: {kind: rls, forgetting: 0.5}
    sensors:                         # label: sensor settings (SensorSettings fields)
      clean: {}
      noisy: {torque_noise_sigma: 0.05}
    seeds: 10                        # an int n (seeds 0..n-1) or a list of ints
    duration: 20.0                   # simulated s per cell
    initial_estimates: {zero: 0.0}   # optional, label: f, Phi_hat(0) = f Phi_r
    time_step: 0.001                 # optional, estimator period (s)

Every error is a one-line ``BenchmarkConfigError`` (a
:class:`drakeft.schema.ConfigError`, a ValueError) naming the key, raised before
anything runs. The file is read by drakeft.schema's one YAML reader (YAML 1.2
numbers: ``time_step: 1e-3`` is a float; a key given twice is an error).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from drakeft.online.registry import estimator_config, make_estimator
from drakeft.schema import ConfigError, load_yaml

__all__ = [
    "BenchmarkConfig",
    "BenchmarkConfigError",
    "Cell",
    "SensorSettings",
    "expand_cells",
    "load_benchmark",
]

#: Robots a cell can simulate (the shipped excitation is designed for Baxter).
KNOWN_ROBOTS = ("baxter",)
TOP_LEVEL = (
    "robots",
    "estimators",
    "sensors",
    "seeds",
    "duration",
    "initial_estimates",
    "time_step",
)
_LABEL = re.compile(r"^[A-Za-z0-9_.+-]+$")


class BenchmarkConfigError(ConfigError):
    """A bad benchmark grid (one line)."""

    def __init__(self, message: str):
        super().__init__(None, None, message)


@dataclass
class SensorSettings:
    """What the estimator measures (until the sensor blocks land: torque noise).

    torque_noise_sigma: standard deviation (N m) of white Gaussian noise added to
        the measured joint torque, drawn once per estimator period by a Drake
        RandomSource (the applied torque is exact). 0 = clean.
    """

    torque_noise_sigma: float = 0.0


@dataclass
class Cell:
    """One run of the grid: its labels, resolved settings and seed."""

    robot: str
    estimator: str  # label
    spec: dict  # {kind: ..., gains...}
    sensors: str  # label
    sensor_settings: SensorSettings
    initial_estimate: str  # label
    initial_fraction: float
    seed: int
    duration: float
    time_step: float

    @property
    def labels(self) -> dict:
        """The cell's label columns of results.csv (robot ... duration)."""
        return {
            "robot": self.robot,
            "estimator": self.estimator,
            "kind": self.spec.get("kind", ""),
            "sensors": self.sensors,
            "torque_noise_sigma": self.sensor_settings.torque_noise_sigma,
            "initial_estimate": self.initial_estimate,
            "seed": self.seed,
            "duration": self.duration,
        }

    @property
    def parameters(self) -> dict:
        """Every setting that determines the cell's result (integers that are gains
        become floats, so that ``gain: 50`` and ``gain: 50.0`` are one cell)."""
        return {
            "version": CELL_KEY_VERSION,
            "robot": self.robot,
            "estimator": self.estimator,
            "spec": _canonical(self.spec),
            "sensors": self.sensors,
            "sensor_settings": _canonical(dataclasses.asdict(self.sensor_settings)),
            "initial_estimate": self.initial_estimate,
            "initial_fraction": float(self.initial_fraction),
            "seed": int(self.seed),
            "duration": float(self.duration),
            "time_step": float(self.time_step),
        }

    @property
    def parameter_hash(self) -> str:
        """A stable hash (16 hex digits) of :attr:`parameters`."""
        text = json.dumps(self.parameters, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:KEY_HASH_DIGITS]

    @property
    def key(self) -> str:
        """Stable identity (used by --resume): the labels, the seed and the hash of
        every parameter, so that a cell whose duration, gains, noise or time step
        changed is a new cell."""
        return "|".join(
            [
                self.robot,
                self.estimator,
                self.sensors,
                self.initial_estimate,
                str(self.seed),
                self.parameter_hash,
            ]
        )


#: Bumped when the meaning of a cell's parameters changes (old rows then rerun).
CELL_KEY_VERSION = 1
#: Hex digits of the parameter hash at the end of a cell key.
KEY_HASH_DIGITS = 16


def _canonical(value):
    """``value`` with numbers as floats (bools and strings kept), dicts sorted."""
    if isinstance(value, dict):
        return {str(k): _canonical(v) for k, v in sorted(value.items())}
    if isinstance(value, list | tuple):
        return [_canonical(v) for v in value]
    if isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    return value


@dataclass
class BenchmarkConfig:
    robots: list[str]
    estimators: dict[str, dict]
    sensors: dict[str, SensorSettings]
    seeds: list[int]
    duration: float
    initial_estimates: dict[str, float] = field(default_factory=lambda: {"zero": 0.0})
    time_step: float = 1e-3


def _err(msg: str):
    raise BenchmarkConfigError(msg)


def _number(where: str, value, *, positive: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        _err(f"{where} must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value) or (value <= 0 if positive else value < 0):
        _err(f"{where} must be finite and {'> 0' if positive else '>= 0'}, got {value}")
    return value


def _labels(where: str, value) -> dict:
    if not isinstance(value, dict) or not value:
        _err(f"{where} must be a non-empty mapping label: settings")
    for label in value:
        if not isinstance(label, str) or not _LABEL.match(label):
            _err(f"{where}: bad label {label!r} (letters, digits, _ . + - only)")
    return value


def parse_benchmark(data, num_parameters: int = 43, num_outputs: int = 7):
    """BenchmarkConfig from the YAML mapping, fully validated (estimator gains are
    checked by constructing each estimator once at P = num_parameters)."""
    if not isinstance(data, dict):
        _err("the benchmark file must hold a mapping")
    for key in data:
        if key not in TOP_LEVEL:
            _err(f"unknown key {key!r} (keys: {', '.join(TOP_LEVEL)})")
    for key in ("robots", "estimators", "sensors", "seeds", "duration"):
        if key not in data:
            _err(f"missing key {key!r}")
    robots = data["robots"]
    if not isinstance(robots, list) or not robots:
        _err("robots must be a non-empty list of names")
    for r in robots:
        if r not in KNOWN_ROBOTS:
            _err(f"unknown robot {r!r} (known: {', '.join(KNOWN_ROBOTS)})")
    estimators = {}
    for label, spec in _labels("estimators", data["estimators"]).items():
        try:
            kind, _ = estimator_config(spec)
            make_estimator(spec, num_parameters, num_outputs)
        except ValueError as e:
            _err(f"estimators.{label}: {e}")
        estimators[label] = dict(spec)
    sensors = {}
    names = {f.name for f in dataclasses.fields(SensorSettings)}
    for label, spec in _labels("sensors", data["sensors"]).items():
        spec = {} if spec is None else spec
        if not isinstance(spec, dict):
            _err(f"sensors.{label} must be a mapping")
        for k in spec:
            if k not in names:
                _err(
                    f"sensors.{label}: unknown field {k!r} (fields: {', '.join(names)})"
                )
        settings = SensorSettings(
            **{
                k: _number(f"sensors.{label}.{k}", v, positive=False)
                for k, v in spec.items()
            }
        )
        sensors[label] = settings
    seeds = data["seeds"]
    if isinstance(seeds, int) and not isinstance(seeds, bool):
        if seeds < 1:
            _err(f"seeds must be >= 1, got {seeds}")
        seeds = list(range(seeds))
    elif (
        isinstance(seeds, list)
        and seeds
        and all(
            isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds
        )
    ):
        if len(set(seeds)) != len(seeds):
            _err("seeds has duplicates")
    else:
        _err(f"seeds must be an int >= 1 or a list of ints >= 0, got {seeds!r}")
    duration = _number("duration", data["duration"])
    time_step = _number("time_step", data.get("time_step", 1e-3))
    if duration < 10 * time_step:
        _err(f"duration ({duration}) must be at least 10 time steps ({time_step})")
    initial = data.get("initial_estimates", {"zero": 0.0})
    initial = {
        label: _number(f"initial_estimates.{label}", f, positive=False)
        for label, f in _labels("initial_estimates", initial).items()
    }
    for elabel, spec in estimators.items():
        for ilabel, f in initial.items():
            if f != 0.0 and spec.get("kind") == "ft":
                _err(
                    f"estimators.{elabel} (ft) starts at Q B_c = 0: initial_estimates."
                    f"{ilabel} = {f} does not apply"
                )
    return BenchmarkConfig(
        robots=list(robots),
        estimators=estimators,
        sensors=sensors,
        seeds=list(seeds),
        duration=duration,
        initial_estimates=initial,
        time_step=time_step,
    )


def load_benchmark(path: str | Path) -> BenchmarkConfig:
    """Loads and validates BENCH.yaml (BenchmarkConfigError on any problem)."""
    path = Path(path)
    if not path.is_file():
        _err(f"no such file: {path}")
    try:
        with open(path, encoding="utf-8") as f:
            data = load_yaml(f)
    except Exception as e:  # yaml syntax errors come in several types
        _err(f"{path}: not valid YAML ({str(e).splitlines()[0]})")
    return parse_benchmark(data)


def expand_cells(config: BenchmarkConfig) -> list[Cell]:
    """The grid's cells, in a fixed order (robot, estimator, sensors, initial
    estimate, seed)."""
    cells = []
    for robot in config.robots:
        for elabel, spec in config.estimators.items():
            for slabel, settings in config.sensors.items():
                for ilabel, frac in config.initial_estimates.items():
                    for seed in config.seeds:
                        cells.append(
                            Cell(
                                robot=robot,
                                estimator=elabel,
                                spec=dict(spec),
                                sensors=slabel,
                                sensor_settings=settings,
                                initial_estimate=ilabel,
                                initial_fraction=frac,
                                seed=int(seed),
                                duration=config.duration,
                                time_step=config.time_step,
                            )
                        )
    return cells
