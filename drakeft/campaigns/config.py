"""The benchmark grid (BENCH.yaml) and its expansion into cells.

A grid::

    robots: [baxter, panda, arm.yaml] # registered arms or robot YAMLs (relative
                                      # to the grid's folder)
    estimators:                      # label: {kind: ..., gains...} (online.registry)
      ft: {kind: ft}                 # unset FT fields: drakeft's rule (see below)
      rls: {kind: rls, forgetting: 0.5}
    sensors:                         # label: a sensor entry (SensorSettings)
      clean: {}
      noisy: {torque_noise_sigma: 0.05}
      real:                          # every field of the dynamic experiment's
        encoder_resolution: 4.79e-5  # sensors: block, plus friction:, armature:
        velocity: savitzky_golay     # and regressor: (acceleration | filtered)
        torque_noise_sigma: 0.05
        friction: {viscous: 0.2, coulomb: 0.1}
        regressor: filtered
    seeds: 10                        # an int n (seeds 0..n-1) or a list of ints
    duration: 20.0                   # simulated s per cell
    initial_estimates: {zero: 0.0}   # optional, label: f, Phi_hat(0) = f Phi_r
    time_step: 0.001                 # optional, estimator period (s)
    sensor_time_step: 0.0005         # optional, sensor / plant step (s);
                                     # default time_step
    excitation_files: {arm.yaml: ex.yaml}  # optional, per robot entry; default
                                     # the arm's shipped excitation

An estimator's fields that the grid leaves out take their documented defaults
(drakeft.online.registry), except the FT estimator's forgetting, initial
information and (on the filtered regressor) every estimator's filter time
constant, which are chosen by the dynamic experiment's rule
(drakeft.experiments.dynamic.auto, docs/real_signals_defaults.md) from the
cell's robot, sensors, friction, duration and periods. ``filter_time_constant``
may be set in an estimator's entry (it is the regressor's, not the
estimator's). See docs/benchmark.md.

Every error is a one-line ``BenchmarkConfigError`` (a
:class:`drakeft.schema.ConfigError`, a ValueError) naming the key, raised before
anything runs. The file is read by drakeft.schema's one YAML reader (YAML 1.2
numbers: ``time_step: 1e-3`` is a float; a key given twice is an error).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
from dataclasses import dataclass, field
from pathlib import Path

from drakeft.campaigns.entries import (
    ENTRY_KEYS,
    ESTIMATOR_KEYS,
    REGRESSORS,
    SensorSettings,
    check_entry,
    choose,
    fail,
    number,
    robots_of,
    sensor_entry,
)
from drakeft.campaigns.errors import BenchmarkConfigError
from drakeft.online.registry import estimator_config, make_estimator
from drakeft.schema import load_yaml

__all__ = [
    "ENTRY_KEYS",
    "ESTIMATOR_KEYS",
    "REGRESSORS",
    "BenchmarkConfig",
    "BenchmarkConfigError",
    "Cell",
    "SensorSettings",
    "expand_cells",
    "load_benchmark",
]

TOP_LEVEL = (
    "robots",
    "estimators",
    "sensors",
    "seeds",
    "duration",
    "initial_estimates",
    "time_step",
    "sensor_time_step",
    "excitation_files",
)
_LABEL = re.compile(r"^[A-Za-z0-9_.+-]+$")


@dataclass
class Cell:
    """One run of the grid: its labels, resolved settings and seed."""

    robot: str  # label (a registered name or the YAML path as given)
    estimator: str  # label
    spec: dict  # {kind: ..., gains...}
    sensors: str  # label
    sensor_settings: SensorSettings
    initial_estimate: str  # label
    initial_fraction: float
    seed: int
    duration: float
    time_step: float
    sensor_time_step: float | None = None  # None: time_step
    robot_spec: object = None  # RobotConfig (None: the registered name ``robot``)
    excitation_file: str = ""  # "" : the robot's shipped excitation
    filter_time_constant: float | None = None  # l of the filtered regressor (s)
    settings: dict = field(default_factory=dict)  # the chosen settings' record

    @property
    def sensor_step(self) -> float:
        """The sensors' sample period and the plant's integration step (s)."""
        return (
            self.time_step if self.sensor_time_step is None else self.sensor_time_step
        )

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
            "sensor_settings": _canonical(self.sensor_settings.record()),
            "initial_estimate": self.initial_estimate,
            "initial_fraction": float(self.initial_fraction),
            "seed": int(self.seed),
            "duration": float(self.duration),
            "time_step": float(self.time_step),
            # Fields added after the first benchmark: only when set, so that
            # its cells keep their keys.
            **(
                {}
                if self.sensor_time_step is None
                else {"sensor_time_step": float(self.sensor_time_step)}
            ),
            **(
                {}
                if self.robot_spec is None
                else {"robot_spec": _canonical(dataclasses.asdict(self.robot_spec))}
            ),
            **(
                {"excitation_file": self.excitation_file}
                if self.excitation_file
                else {}
            ),
            **(
                {}
                if self.filter_time_constant is None
                else {"filter_time_constant": float(self.filter_time_constant)}
            ),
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
    sensor_time_step: float | None = None
    robot_specs: dict = field(default_factory=dict)  # label: RobotConfig (YAMLs)
    excitation_files: dict = field(default_factory=dict)  # label: absolute path
    #: (robot, sensors label, estimator label): drakeft.campaigns.settings.
    #: ChosenSettings (filled by parse_benchmark).
    chosen: dict = field(default_factory=dict)


def _err(msg: str):
    fail(msg)


def _number(where: str, value, *, positive: bool = True) -> float:
    return number(where, value, positive=positive)


def _labels(where: str, value) -> dict:
    if not isinstance(value, dict) or not value:
        _err(f"{where} must be a non-empty mapping label: settings")
    for label in value:
        if not isinstance(label, str) or not _LABEL.match(label):
            _err(f"{where}: bad label {label!r} (letters, digits, _ . + - only)")
    return value


def parse_benchmark(
    data, num_parameters: int = 43, num_outputs: int = 7, base_dir=None
):
    """BenchmarkConfig from the YAML mapping, fully validated (estimator gains are
    checked by constructing each estimator once at P = num_parameters; the
    sensor entries against each robot). ``base_dir``: the folder of the grid
    file (relative robot and excitation files)."""
    if not isinstance(data, dict):
        _err("the benchmark file must hold a mapping")
    for key in data:
        if key not in TOP_LEVEL:
            _err(f"unknown key {key!r} (keys: {', '.join(TOP_LEVEL)})")
    for key in ("robots", "estimators", "sensors", "seeds", "duration"):
        if key not in data:
            _err(f"missing key {key!r}")
    robots, robot_specs = robots_of(data, base_dir)
    estimators = {}
    for label, spec in _labels("estimators", data["estimators"]).items():
        if not isinstance(spec, dict):
            _err(f"estimators.{label} must be a mapping {{kind: ..., gains...}}")
        gains = {k: x for k, x in spec.items() if k not in ESTIMATOR_KEYS}
        if "filter_time_constant" in spec:
            _number(
                f"estimators.{label}.filter_time_constant", spec["filter_time_constant"]
            )
        try:
            kind, _ = estimator_config(gains)
            make_estimator(gains, num_parameters, num_outputs)
        except ValueError as e:
            _err(f"estimators.{label}: {e}")
        estimators[label] = dict(spec)
    sensors = {
        label: sensor_entry(label, spec)
        for label, spec in _labels("sensors", data["sensors"]).items()
    }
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
    sensor_time_step = None
    if "sensor_time_step" in data:
        sensor_time_step = _number("sensor_time_step", data["sensor_time_step"])
        ratio = time_step / sensor_time_step
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            _err(
                f"time_step ({time_step}) must be a whole multiple of "
                f"sensor_time_step ({sensor_time_step})"
            )
    excitation_files = {}
    given = data.get("excitation_files", {}) or {}
    if not isinstance(given, dict):
        _err("excitation_files must be a mapping robot: FILE.yaml")
    for r, name in given.items():
        if r not in robots:
            _err(f"excitation_files: {r!r} is not one of robots")
        path = Path(str(name)).expanduser()
        if not path.is_absolute() and base_dir is not None:
            path = Path(base_dir) / path
        if not path.is_file():
            _err(f"excitation_files.{r}: no such file: {path}")
        excitation_files[r] = str(path.resolve())
    step = time_step if sensor_time_step is None else sensor_time_step
    legacy = all(s.legacy for s in sensors.values())
    if not (legacy and robots == ["baxter"]):
        from drakeft.robots import load_robot

        for r in robots:
            model = load_robot(robot_specs.get(r, r))
            for label, settings in sensors.items():
                check_entry(label, settings, r, model, step)
    chosen = choose(
        robots,
        robot_specs,
        sensors,
        estimators,
        duration,
        time_step,
        step,
        excitation_files,
    )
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
        sensor_time_step=sensor_time_step,
        robot_specs=robot_specs,
        excitation_files=excitation_files,
        chosen=chosen,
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
    return parse_benchmark(data, base_dir=path.resolve().parent)


def expand_cells(config: BenchmarkConfig) -> list[Cell]:
    """The grid's cells, in a fixed order (robot, estimator, sensors, initial
    estimate, seed)."""
    cells = []
    for robot in config.robots:
        for elabel, spec in config.estimators.items():
            for slabel, settings in config.sensors.items():
                for ilabel, frac in config.initial_estimates.items():
                    chosen = config.chosen.get((robot, slabel, elabel))
                    for seed in config.seeds:
                        cells.append(
                            Cell(
                                robot=robot,
                                estimator=elabel,
                                spec=dict(spec if chosen is None else chosen.spec),
                                sensors=slabel,
                                sensor_settings=settings,
                                initial_estimate=ilabel,
                                initial_fraction=frac,
                                seed=int(seed),
                                duration=config.duration,
                                time_step=config.time_step,
                                sensor_time_step=config.sensor_time_step,
                                robot_spec=config.robot_specs.get(robot),
                                excitation_file=config.excitation_files.get(robot, ""),
                                filter_time_constant=(
                                    None
                                    if chosen is None
                                    else chosen.filter_time_constant
                                ),
                                settings={} if chosen is None else chosen.record,
                            )
                        )
    return cells
