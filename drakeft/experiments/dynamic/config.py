"""Settings of the dynamic experiment (Sections III-B, IV, V-B), as dataclasses.

Controllers and estimators are tagged unions, as in manipulation's
``model_drivers``: each choice is its own dataclass with its own gains, and the
YAML names it with a tag (pydrake's yaml_load_typed reads and yaml_dump_typed
writes them)::

    controller: !AdaptiveFiniteTime
      adaptation_gain: 20.0
      robust_term: boundary_layer
    estimator: !DynamicFiniteTime
      forgetting: 2.0

An untagged mapping is the first alternative (AdaptiveFiniteTime, resp.
DynamicFiniteTime), as in Drake. The strings of the first layout stay valid
shorthands of the tagged configs, with every gain at its default
(:data:`CONTROLLER_SHORTHANDS`, :data:`ESTIMATOR_SHORTHANDS`):

- ``controller: ft`` = ``!AdaptiveFiniteTime {}``;
- ``controller: ft_full`` = ``!AdaptiveFiniteTime {}`` with ``model_reduction: false``;
- ``controller: slotine_li`` = ``!SlotineLi {}`` and no estimator;
- ``controller: na2015`` = ``!Na2015 {}``;
- ``controller: pid`` = ``!Pid {}`` and no estimator;
- ``estimator: ft`` = ``!DynamicFiniteTime {}``, ``estimator: none`` = no estimator.

The flat gain fields of the first layout (``pid_kp``, ``slotine_li_gain``,
``forgetting``, ...) are read by ``drakeft.configs.load_config`` into the
tagged config they belong to (:data:`FLAT_FIELDS`).

Gains that depend on the arm default to the robot's: K1, K2 and the PID gains
left empty are the paper's for ``robot: baxter`` and the robot's default-gain
rule otherwise (:func:`drakeft.experiments.dynamic.build.resolve_gains`).

Layer: builders (plain dataclasses; no Drake systems here).
"""

import dataclasses
import math
from dataclasses import field
from pathlib import Path

import numpy as np

from drakeft.experiments.robot import RobotConfig, load_robot

__all__ = [
    "CONTROLLERS",
    "CONTROLLER_SHORTHANDS",
    "ESTIMATOR_SHORTHANDS",
    "FLAT_FIELDS",
    "PAPER_K1",
    "PAPER_K2",
    "PAPER_ADAPTATION_GAIN",
    "AdaptiveFiniteTime",
    "DynamicExperimentConfig",
    "DynamicFiniteTime",
    "Na2015",
    "NoEstimator",
    "Pid",
    "SlotineLi",
    "controller_kind",
    "repo_root",
    "validate",
]

#: The paper's K1, K2 and Gamma_d (Section V-B; N m s/rad, N m, 1): Baxter's
#: defaults.
PAPER_K1 = (320.0, 185.0, 40.0, 42.0, 5.0, 10.0, 0.38)
PAPER_K2 = (26.0, 19.0, 3.0, 5.0, 0.4, 0.75, 0.03)
PAPER_ADAPTATION_GAIN = 20.0


def repo_root() -> Path:
    """The source tree holding diagrams/ and models/."""
    return Path(__file__).resolve().parents[3]


# ----------------------------------------------------------------- controllers


@dataclasses.dataclass
class AdaptiveFiniteTime:
    """The proposed controller, eqs. (27), (29), with the estimator's Q B_c.

    Attributes:
        K2: robust-term gains of (27) (N m), one per joint; empty: the robot's
            (Baxter: the paper's diag[26, 19, 3, 5, 0.4, 0.75, 0.03]).
        adaptation_gain: Gamma_d of (29); None (left out): the robot's
            (Baxter: the paper's 20; other arms: the default-gain rule, which
            keeps the sampled loop's spectral radius at 1 along the reference).
        robust_term: "boundary_layer" (chattering-free, default), "sign" (the
            literal -K2 e_s/||e_s||) or "none".
        boundary_layer: epsilon of the boundary layer (rad/s). Inside the layer
            tau_r is a damping K2/epsilon; it is sized from the control period:
            the sampled closed loop (damping K1 + K2/epsilon, gradient Gamma_d)
            is stable along the trajectory for epsilon >= 0.2 rad/s at
            h = 0.5 ms (`closed_loop_spectral_radius`); 0.5 rad/s keeps a margin.
        leakage: "implicit" (backward Euler, chattering-free) or "explicit"
            discretization of the leakage of (29).
    """

    K2: list[float] = field(default_factory=list)
    adaptation_gain: float | None = None
    robust_term: str = "boundary_layer"
    boundary_layer: float = 0.5
    leakage: str = "implicit"


@dataclasses.dataclass
class SlotineLi:
    """The Slotine-Li gradient law (no estimator).

    Attributes:
        adaptation_gain: Gamma: 10. Gamma = 20 (the paper's Gamma_d) diverges at
            2 kHz without the leakage (10-s runs: Gamma = 5 -> tracking RMSE
            8.5e-4 rad, 10 -> 4.8e-4, 20 -> diverged).
    """

    adaptation_gain: float = 10.0


@dataclasses.dataclass
class Na2015:
    """The estimation-error law after [26] (Na et al. 2015); reads the
    estimator's information [vec U_c; B_c].

    Attributes:
        adaptation_gain: Gamma (the same as Gamma_d): 20.
        error_gain: kappa (1/(units of U_c)): 100, the best of {1, 10, 100} in
            10-s runs (relative parameter error 6.8e-5, 8.8e-6, 9.2e-7); the
            implicit step is stable for any kappa.
    """

    adaptation_gain: float = 20.0
    error_gain: float = 100.0


@dataclasses.dataclass
class Pid:
    """A discrete PID baseline (no model, no estimator).

    Attributes:
        kp: proportional gains (N m/rad); empty: 200 K1 (1/s).
        ki: integral gains (N m/(rad s)); empty: 3000 K1 (1/s^2).
        kd: derivative gains (N m s/rad); empty: K1, the damping the control
            rate allows. Chosen on Baxter as the best of a sweep kp/ki = {5/5,
            20/50, 50/300, 100/1000, 200/3000} K1 (10-s tracking RMSE 2.0e-2,
            3.6e-3, 8.2e-4, 2.7e-4, 9.4e-5 rad), none of which clipped the
            torque; kd = 1.5 K1 did not help. Far stiffer than a real Baxter.
    """

    kp: list[float] = field(default_factory=list)
    ki: list[float] = field(default_factory=list)
    kd: list[float] = field(default_factory=list)


# ------------------------------------------------------------------ estimators


@dataclasses.dataclass
class DynamicFiniteTime:
    """The FT dynamic estimator, eqs. (13)-(19): information U_c, B_c with
    forgetting and the closed-form Q B_c.

    The chain is regressor -> estimator: ``regressor`` chooses the measurement
    model y = S Phi it reads,

    - "fused" (default): the paper's acceleration form, regressor, accumulation
      and solve in one numba kernel (DynamicFiniteTimeEstimator; the fast path);
    - "acceleration": the same measurement model as separate blocks,
      AccelerationRegressor -> EstimatorSystem(FiniteTimeEstimator) (bitwise the
      same estimate; a filter or another estimator can be put in between);
    - "filtered": the acceleration-free momentum form, FilteredRegressor
      (1/(l s + 1), l = ``filter_time_constant``) -> EstimatorSystem.

    Attributes:
        forgetting: delta of (13), (17) (1/s). Paper: 2.
        initial_information: eta of Q0 = eta I (units of U_c). Not given in the
            paper; 1.
        time_step: period of the accumulation and solve (s), a multiple of the
            control time_step: 250 Hz. The paper runs it at the control rate
            (1 kHz); sampling does not change B_c = U_c Phi_r (exact data), so
            Q B_c converges the same (measured: 2.82e-8 at 10 s for 1 ms and for
            2 ms; 30-s FT run at 500 Hz / 250 Hz: final relative parameter error
            1.0e-13 / 1.7e-13, tracking RMSE 9.38e-6 / 9.31e-6 rad, all 43 base
            parameters within tolerance) and each halving of the rate saves half
            of the estimator's cost (30-s run: 3.87x -> 4.15x realtime).
        regressor: "fused", "acceleration" or "filtered" (see above).
        filter_time_constant: l of the "filtered" form (s), >= 2 control
            time_steps.
    """

    forgetting: float = 2.0
    initial_information: float = 1.0
    time_step: float = 4e-3
    regressor: str = "fused"
    filter_time_constant: float = 0.01


@dataclasses.dataclass
class NoEstimator:
    """No estimator block (``estimator: none``; for PID and Slotine-Li)."""


#: Tag-less names of the first layout -> (controller config, estimator or
#: "default" (the field's default), model_reduction).
CONTROLLER_SHORTHANDS = {
    "ft": (AdaptiveFiniteTime, "default", True),
    "ft_full": (AdaptiveFiniteTime, "default", False),
    "slotine_li": (SlotineLi, None, True),
    "na2015": (Na2015, "default", True),
    "pid": (Pid, None, True),
}
#: The controllers the experiment can run, as shorthands.
CONTROLLERS = tuple(CONTROLLER_SHORTHANDS)
#: Measurement models of DynamicFiniteTime.regressor.
ESTIMATOR_REGRESSORS = ("fused", "acceleration", "filtered")
#: Estimator shorthands -> estimator config class (None: no estimator).
ESTIMATOR_SHORTHANDS = {"ft": DynamicFiniteTime, "none": NoEstimator}

#: Flat fields of the first layout -> (which config, its field). "controller:X"
#: applies when the controller is X; "estimator" to the estimator.
FLAT_FIELDS = {
    "K2": ("controller:AdaptiveFiniteTime", "K2"),
    "adaptation_gain": ("controller:AdaptiveFiniteTime", "adaptation_gain"),
    "robust_term": ("controller:AdaptiveFiniteTime", "robust_term"),
    "boundary_layer": ("controller:AdaptiveFiniteTime", "boundary_layer"),
    "leakage": ("controller:AdaptiveFiniteTime", "leakage"),
    "slotine_li_gain": ("controller:SlotineLi", "adaptation_gain"),
    "na2015_gain": ("controller:Na2015", "adaptation_gain"),
    "na2015_error_gain": ("controller:Na2015", "error_gain"),
    "pid_kp": ("controller:Pid", "kp"),
    "pid_ki": ("controller:Pid", "ki"),
    "pid_kd": ("controller:Pid", "kd"),
    "forgetting": ("estimator", "forgetting"),
    "initial_information": ("estimator", "initial_information"),
    "estimator_time_step": ("estimator", "time_step"),
}

ControllerConfig = AdaptiveFiniteTime | SlotineLi | Na2015 | Pid
EstimatorConfig = DynamicFiniteTime | NoEstimator

_KINDS = {
    AdaptiveFiniteTime: "ft",
    SlotineLi: "slotine_li",
    Na2015: "na2015",
    Pid: "pid",
}


def _baxter() -> RobotConfig:
    return RobotConfig(name="baxter")


@dataclasses.dataclass
class DynamicExperimentConfig:
    """Settings of the dynamic experiment. Defaults are the paper's setup (V-B).

    Attributes:
        robot: the arm: a registered name (``robot: panda``) or a mapping with
            the fields of RobotConfig (urdf, base, end_effector, lock, ready).
            Default: the paper's Baxter left arm.
        controller: a tagged controller config (AdaptiveFiniteTime, SlotineLi,
            Na2015, Pid) or a shorthand string (see the module docstring).
        estimator: a tagged estimator config (DynamicFiniteTime, or NoEstimator
            = ``estimator: none``; None in Python means NoEstimator). A
            controller that reads an estimator (AdaptiveFiniteTime,
            Na2015) needs one; with the others it runs as an observer.
        model_reduction: estimate the base parameters (SVD-MR, eqs. 14-16); false
            runs the controller and the estimator on all 10 N standard ones (the
            "ft_full" run; its logs are projected on the base parameters).
        duration: simulated time (s). Paper: 30 s.
        time_step: control period h (s): 2 kHz. The paper's "1 kHz" is not
            stable with its gains: the gradient term of (29) with Gamma_d = 20
            closes a loop through the wrist (M_77 ~ 5.7e-4 kg m^2) whose sampled
            spectral radius over the trajectory is ~10.6 at 1 ms and 1.0 at
            0.5 ms (`closed_loop_spectral_radius`); the 1 kHz run diverges.
            h lambda_max(M^-1 K1) is 1.74 at q = 0 for 1 ms, 0.87 for 0.5 ms.
        K1: damping gains of (27) (N m s/rad), shared by the model-based
            controllers; empty: the robot's (Baxter: the paper's diag[320, 185,
            40, 42, 5, 10, 0.38]; other arms: the default-gain rule).
        lambda_: lambda of (25) (1/s). Not given in the paper; 5 (as in the
            reference of NOTES.md).
        saturate: clip the commanded torque at the model's effort limits.
        excitation_file: YAML of the Fourier excitation (FourierExcitationConfig),
            relative to the source tree unless absolute; its joint count must be
            the robot's (``drakeft design-excitation --robot NAME`` writes one).
            "" (default): the robot's: the paper's diagrams/dynamic_excitation.yaml
            for Baxter, diagrams/excitations/NAME.yaml for another registered
            arm.
        integration_scheme: Drake integrator of the continuous plant between
            control steps, run with a fixed step equal to time_step.
        log_period: sampling period of the state/parameter logs (s); the torque
            is logged at every control step, lambda_min(U_c) every 0.1 s.
        base_samples: random states used to compute the base parameters.
        base_seed: seed of those states.
    """

    robot: RobotConfig = field(default_factory=_baxter)
    controller: ControllerConfig = field(default_factory=AdaptiveFiniteTime)
    estimator: EstimatorConfig = field(default_factory=DynamicFiniteTime)
    model_reduction: bool = True
    duration: float = 30.0
    time_step: float = 5e-4
    K1: list[float] = field(default_factory=list)
    lambda_: float = 5.0
    saturate: bool = True
    excitation_file: str = ""
    integration_scheme: str = "runge_kutta2"
    log_period: float = 0.01
    base_samples: int = 100
    base_seed: int = 0

    def __post_init__(self):
        # Python-side shorthands (DynamicExperimentConfig(controller="pid"),
        # dataclasses.replace(config, controller="ft_full")).
        if isinstance(self.robot, str):
            self.robot = RobotConfig(name=self.robot)
        elif isinstance(self.robot, dict):
            self.robot = RobotConfig(**self.robot)
        if isinstance(self.controller, str):
            apply_controller_shorthand(self, self.controller)
        if isinstance(self.estimator, str):
            self.estimator = estimator_from_shorthand(self.estimator)
        elif self.estimator is None:
            self.estimator = NoEstimator()


def apply_controller_shorthand(config: DynamicExperimentConfig, name: str) -> None:
    """Sets ``config.controller`` (and model_reduction, and the estimator if it is
    the default) from a first-layout controller string."""
    if name not in CONTROLLER_SHORTHANDS:
        raise ValueError(f"controller must be one of {CONTROLLERS}, got {name!r}")
    cls, estimator, reduction = CONTROLLER_SHORTHANDS[name]
    config.controller = cls()
    config.model_reduction = reduction and config.model_reduction
    if estimator is None and config.estimator == DynamicFiniteTime():
        config.estimator = NoEstimator()


def estimator_from_shorthand(name: str):
    """The estimator config of a shorthand string ("ft", "none")."""
    if name not in ESTIMATOR_SHORTHANDS:
        raise ValueError(
            f"estimator must be one of {tuple(ESTIMATOR_SHORTHANDS)}, got {name!r}"
        )
    return ESTIMATOR_SHORTHANDS[name]()


def controller_kind(config: DynamicExperimentConfig) -> str:
    """The run's first-layout name: "ft", "ft_full", "slotine_li", "na2015", "pid"."""
    kind = _KINDS[type(config.controller)]
    return "ft_full" if kind == "ft" and not config.model_reduction else kind


#: The paper's excitation (Baxter's default).
PAPER_EXCITATION_FILE = "diagrams/dynamic_excitation.yaml"


def excitation_path(config: DynamicExperimentConfig) -> Path:
    """The excitation file of ``config`` (see DynamicExperimentConfig)."""
    name = config.excitation_file
    if not name:
        robot = load_robot(config.robot).name
        name = (
            PAPER_EXCITATION_FILE
            if robot == "baxter"
            else f"diagrams/excitations/{robot}.yaml"
        )
        if not (repo_root() / name).is_file():
            raise ValueError(
                f"excitation_file: robot {robot} has no shipped excitation; write "
                f"one with `drakeft design-excitation --robot {robot} --out "
                "FILE.yaml` and set excitation_file: FILE.yaml"
            )
    p = Path(name)
    return p if p.is_absolute() else repo_root() / p


def _positive(name: str, v, allow_zero: bool = False) -> None:
    ok = math.isfinite(v) and (v >= 0 if allow_zero else v > 0)
    if not ok:
        raise ValueError(
            f"{name} must be finite and {'>= 0' if allow_zero else '> 0'}, got {v!r}"
        )


def _gain_vector(name: str, v, n: int | None, allow_zero: bool) -> None:
    v = np.asarray(v, float)
    if v.size == 0:
        return  # the robot's default
    if n is not None and v.shape != (n,):
        raise ValueError(f"{name} must have {n} entries, got {v.size}")
    if (
        not np.all(np.isfinite(v))
        or np.any(v < 0)
        or (not allow_zero and np.any(v == 0))
    ):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be finite and {bound}, got {list(v)}")


def validate(config: DynamicExperimentConfig, num_joints: int | None = None) -> None:
    """Raises ValueError naming the offending field (``controller.kp`` etc.).

    The gain vectors that are set must have ``num_joints`` entries (default:
    the robot's).
    """
    if not isinstance(config.controller, ControllerConfig):
        raise ValueError(
            f"controller must be one of {CONTROLLERS}, got {config.controller!r}"
        )
    for name in ("duration", "time_step", "log_period", "lambda_"):
        _positive(name, getattr(config, name))
    n = num_joints if num_joints is not None else load_robot(config.robot).num_joints
    _gain_vector("K1", config.K1, n, allow_zero=False)
    c = config.controller
    if isinstance(c, AdaptiveFiniteTime):
        if c.adaptation_gain is not None:
            _positive("controller.adaptation_gain", c.adaptation_gain)
        _positive("controller.boundary_layer", c.boundary_layer)
        _gain_vector("controller.K2", c.K2, n, allow_zero=True)
        for name, options in (
            ("robust_term", ("boundary_layer", "sign", "none")),
            ("leakage", ("implicit", "explicit")),
        ):
            if getattr(c, name) not in options:
                raise ValueError(
                    f"controller.{name} must be one of {options}, got "
                    f"{getattr(c, name)!r}"
                )
    elif isinstance(c, SlotineLi):
        _positive("controller.adaptation_gain", c.adaptation_gain)
    elif isinstance(c, Na2015):
        _positive("controller.adaptation_gain", c.adaptation_gain)
        _positive("controller.error_gain", c.error_gain)
    elif isinstance(c, Pid):
        _gain_vector("controller.kp", c.kp, n, allow_zero=False)
        _gain_vector("controller.ki", c.ki, n, allow_zero=True)
        _gain_vector("controller.kd", c.kd, n, allow_zero=False)
    e = config.estimator
    if isinstance(e, DynamicFiniteTime):
        _positive("estimator.forgetting", e.forgetting)
        _positive("estimator.initial_information", e.initial_information)
        _positive("estimator.time_step", e.time_step)
        _positive("estimator.filter_time_constant", e.filter_time_constant)
        if e.regressor not in ESTIMATOR_REGRESSORS:
            raise ValueError(
                f"estimator.regressor must be one of {ESTIMATOR_REGRESSORS}, got "
                f"{e.regressor!r}"
            )
        ratio = e.time_step / config.time_step
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(
                f"estimator.time_step {e.time_step} must be a multiple of "
                f"time_step {config.time_step}"
            )
    path = excitation_path(config)
    if not path.is_file():
        raise ValueError(f"excitation_file {str(path)!r} is not a file")
    if isinstance(c, AdaptiveFiniteTime | Na2015) and isinstance(e, NoEstimator):
        raise ValueError(
            f"controller {controller_kind(config)!r} reads an estimator; set "
            "estimator: !DynamicFiniteTime {} (or leave estimator out)"
        )
