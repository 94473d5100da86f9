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
from dataclasses import field
from pathlib import Path

from drakeft import validation as v
from drakeft.experiments.robot import RobotConfig, load_robot
from drakeft.resources import data_root
from drakeft.systems.sensors import SensorsConfig

__all__ = [
    "CONTROLLERS",
    "CONTROLLER_SHORTHANDS",
    "ESTIMATOR_SHORTHANDS",
    "FLAT_FIELDS",
    "MIN_BASE_SAMPLES",
    "PAPER_K1",
    "PAPER_K2",
    "PAPER_ADAPTATION_GAIN",
    "AdaptiveFiniteTime",
    "Composite",
    "DynamicExperimentConfig",
    "DynamicFiniteTime",
    "FrictionConfig",
    "Na2015",
    "NoEstimator",
    "OnlineEstimator",
    "Pid",
    "SlotineLi",
    "check_flat_fields",
    "controller_kind",
    "real_signals",
    "repo_root",
    "resolved_regressor",
    "validate",
]

#: The paper's K1, K2 and Gamma_d (Section V-B; N m s/rad, N m, 1): Baxter's
#: defaults.
PAPER_K1 = (320.0, 185.0, 40.0, 42.0, 5.0, 10.0, 0.38)
PAPER_K2 = (26.0, 19.0, 3.0, 5.0, 0.4, 0.75, 0.03)
PAPER_ADAPTATION_GAIN = 20.0


def repo_root() -> Path:
    """The folder holding diagrams/ and models/: the installed package data, or
    the source tree (see drakeft.resources)."""
    return data_root()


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
        discretization: the sampled law of (27), (29): "explicit" (default,
            the paper's reproduction) or "sample_rate_aware" (damping and
            gradient through the predicted errors; stable at 1 kHz with the
            paper's gains, see drakeft.online.controllers).
        inertia_floor: mu of the inertia floor of "sample_rate_aware", >= 0.
        nominal_inertia: the inertia model M_hat of "sample_rate_aware":
            "none" (default: M(q; Q B_c), the estimator's target, no prior
            knowledge) or "urdf" (a nominal prior: M(q; Phi_r) with the
            robot model's own inertial parameters, reduced as the controller's
            parameters are; Phi_hat(0) = 0 still). Only read by
            "sample_rate_aware".
        compensate_joint_terms: when the estimator's model has friction or
            armature columns, add their estimated torque at the reference,
            f_v qdot_r + f_c phi(qdot_r) + I_a qddot_r, to (27) (the block
            drakeft.systems.controllers.JointTermFeedforward; the stability
            argument is in drakeft.online.controllers.JointTermFeedforward).
            false: the inertial feedforward only (the behaviour before issue 20).
    """

    K2: list[float] = field(default_factory=list)
    adaptation_gain: float | None = None
    robust_term: str = "boundary_layer"
    boundary_layer: float = 0.5
    leakage: str = "implicit"
    discretization: str = "explicit"
    inertia_floor: float = 0.5
    nominal_inertia: str = "none"
    compensate_joint_terms: bool = True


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


@dataclasses.dataclass
class Composite:
    """Slotine and Li's composite adaptive controller (1989): the tracking error
    and the torque-prediction error of a regressor block drive Phi_hat, with a
    bounded-gain-forgetting gain P. It is its own estimator (``estimator:
    none``; an estimator, if given, runs beside it and is logged).

    Attributes:
        forgetting: lambda_0 of the bounded-gain forgetting (1/s): 5.
        initial_gain: p_0 of P(0) = p_0 I: 100.
        max_trace: k_0, the bound on trace(P); None: 10 P p_0.
        prediction_weight: r of the prediction-error weight R = r I: 100. The
            sampled tracking error biases the estimate by about
            (r S^T S)^-1 S_r^T e_s; on Baxter (10-s runs, acceleration
            regressor, p_0 = 100, lambda_0 = 2) r = 1, 100, 1000 ended at
            relative errors 1.5e-5, 1.6e-7, 2.2e-8, converging more slowly
            with r.
        regressor: the prediction-error data: "filtered" (the momentum form
            through 1/(l s + 1), no acceleration) or "acceleration" (reads the
            plant's acceleration).
        filter_time_constant: l of the filtered regressor (s), >= 2 time_step.
    """

    forgetting: float = 5.0
    initial_gain: float = 100.0
    max_trace: float | None = None
    prediction_weight: float = 100.0
    regressor: str = "filtered"
    filter_time_constant: float = 0.02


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

    ``forgetting``, ``initial_information`` and ``filter_time_constant`` left
    out (None) are chosen: the paper's values (2, 1, 0.01 s) in the ideal world,
    else by the rule of drakeft.experiments.dynamic.auto from the declared
    signals (docs/real_signals_defaults.md); a value that is set is used as is.
    ``drakeft run`` prints each chosen value, and metrics.json records it
    (``auto_settings``).

    Attributes:
        forgetting: delta of (13), (17) (1/s). Paper: 2. None: chosen.
        initial_information: eta of Q0 = eta I (units of U_c). Not given in the
            paper; 1. None: chosen.
        time_step: period of the accumulation and solve (s), a multiple of the
            control time_step: 250 Hz. The paper runs it at the control rate
            (1 kHz); sampling does not change B_c = U_c Phi_r (exact data), so
            Q B_c converges the same (measured: 2.82e-8 at 10 s for 1 ms and for
            2 ms; 30-s FT run at 500 Hz / 250 Hz: final relative parameter error
            1.0e-13 / 1.7e-13, tracking RMSE 9.38e-6 / 9.31e-6 rad, all 43 base
            parameters within tolerance) and each halving of the rate saves half
            of the estimator's cost (30-s run: 3.87x -> 4.15x realtime).
        regressor: "fused", "acceleration" or "filtered" (see above); ""
            (default): the experiment's (:func:`resolved_regressor`): "fused"
            (the paper's exact-acceleration mode) for an ideal-world run (ideal
            ``sensors``, no ``friction``, no ``armature``), "filtered"
            otherwise: a run with any real-signal model never reads the
            plant's acceleration unless its config says so.
        filter_time_constant: l of the "filtered" form (s), >= 2 control
            time_steps. None: chosen (0.01 s in the ideal world).
    """

    forgetting: float | None = None
    initial_information: float | None = None
    time_step: float = 4e-3
    regressor: str = ""
    filter_time_constant: float | None = None


@dataclasses.dataclass
class OnlineEstimator:
    """Any estimator of drakeft.online.registry (rls, gradient, drem, composite,
    concurrent, ft) as regressor -> EstimatorSystem blocks.

    Attributes:
        kind: the registry's kind.
        options: its gains (the fields of the kind's config dataclass in
            drakeft.online.registry, with their units); left out: defaults.
        time_step: sample period of the estimator (s), > 0.
        regressor: the measurement model, "acceleration" (AccelerationRegressor)
            or "filtered" (FilteredRegressor, l = filter_time_constant).
        filter_time_constant: l of the "filtered" form (s).
    """

    kind: str = "rls"
    options: dict[str, float] = field(default_factory=dict)
    time_step: float = 4e-3
    regressor: str = "acceleration"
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
    "composite": (Composite, None, True),
}
#: The controllers the experiment can run, as shorthands.
CONTROLLERS = tuple(CONTROLLER_SHORTHANDS)
#: Robust terms and leakage discretizations of AdaptiveFiniteTime.
ROBUST_TERMS = ("boundary_layer", "sign", "none")
LEAKAGES = ("implicit", "explicit")
#: Sampled laws of the FT controller (AdaptiveFiniteTime.discretization).
DISCRETIZATIONS = ("explicit", "sample_rate_aware")
#: Inertia models of "sample_rate_aware" (AdaptiveFiniteTime.nominal_inertia).
NOMINAL_INERTIAS = ("none", "urdf")
#: Measurement models of Composite.regressor.
COMPOSITE_REGRESSORS = ("filtered", "acceleration")
#: Measurement models of DynamicFiniteTime.regressor ("" = resolved_regressor).
ESTIMATOR_REGRESSORS = ("", "fused", "acceleration", "filtered")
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

ControllerConfig = AdaptiveFiniteTime | SlotineLi | Na2015 | Pid | Composite
EstimatorConfig = DynamicFiniteTime | OnlineEstimator | NoEstimator

_KINDS = {
    AdaptiveFiniteTime: "ft",
    SlotineLi: "slotine_li",
    Na2015: "na2015",
    Pid: "pid",
    Composite: "composite",
}


@dataclasses.dataclass
class FrictionConfig:
    """Joint friction, in the plant and in the model (issue 11).

    Plant: viscous = Drake joint damping (-f_v v), Coulomb = the CoulombFriction
    block on the actuation path (-f_c tanh(v / v_s)). Model: DynamicRegressor
    columns for each term that is on (any entry > 0), with the same tanh.

    Attributes:
        viscous: f_v per joint (N m s/rad), N values or empty (off).
        coulomb: f_c per joint (N m), N values or empty (off).
        coulomb_velocity: v_s of the smoothing (rad/s), > 0.
    """

    viscous: list[float] = field(default_factory=list)
    coulomb: list[float] = field(default_factory=list)
    coulomb_velocity: float = 0.05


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
        excitation_file: YAML of the Fourier excitation (FourierExcitationConfig):
            absolute, or relative to the config file (if it is there; the
            loader makes it absolute) or to the source tree; its joint count must be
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
        friction: joint friction in the plant and in the model
            (FrictionConfig); default off (the paper).
        armature: reflected rotor inertia per joint (kg m^2), in the plant
            (JointActuator rotor inertia, gear ratio 1) and in the model (an
            armature column per joint); empty: off (the paper).
        sensors: the sensor models between the plant and the controller and
            estimator (drakeft.systems.sensors.SensorsConfig: encoder
            resolution, velocity from differences or, for the estimator, a
            lag-free central / Savitzky-Golay estimate at a delay, torque
            noise and bias, delay, seed); default ideal (the paper). The
            estimator reads them; the controller too when
            ``controller_sensors`` (never the delayed signals).
        controller_sensors: the controller reads the measured state too (true)
            or the plant's exact state (false, default). With the paper's K1
            the sampled damping loop has little margin (h lambda_max(M^-1 K1)
            = 0.87 at 2 kHz); the velocity estimate's one-sample delay
            (VelocityEstimator's output is its state) on top of the
            controller's held torque makes it unstable: measured on Baxter with
            17-bit encoders and differenced velocity, it diverged in 0.05 s for
            every velocity time constant tried (0, 0.5 ms, 2 ms).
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
    friction: FrictionConfig = field(default_factory=FrictionConfig)
    armature: list[float] = field(default_factory=list)
    sensors: SensorsConfig = field(default_factory=SensorsConfig)
    controller_sensors: bool = False
    # The first layout's flat gain fields, accepted as keyword arguments only
    # (not fields: YAML and yaml_dump_typed know the tagged form): each goes
    # into the config it belongs to if that is the chosen one (FLAT_FIELDS).
    K2: dataclasses.InitVar[list[float] | None] = None
    adaptation_gain: dataclasses.InitVar[float | None] = None
    robust_term: dataclasses.InitVar[str | None] = None
    boundary_layer: dataclasses.InitVar[float | None] = None
    leakage: dataclasses.InitVar[str | None] = None
    slotine_li_gain: dataclasses.InitVar[float | None] = None
    na2015_gain: dataclasses.InitVar[float | None] = None
    na2015_error_gain: dataclasses.InitVar[float | None] = None
    pid_kp: dataclasses.InitVar[list[float] | None] = None
    pid_ki: dataclasses.InitVar[list[float] | None] = None
    pid_kd: dataclasses.InitVar[list[float] | None] = None
    forgetting: dataclasses.InitVar[float | None] = None
    initial_information: dataclasses.InitVar[float | None] = None
    estimator_time_step: dataclasses.InitVar[float | None] = None

    def __post_init__(self, *flat):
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
        given = {k: x for k, x in zip(FLAT_FIELDS, flat, strict=True) if x is not None}
        for key, value in given.items():
            target, name = FLAT_FIELDS[key]
            if target == "estimator":
                config = self.estimator
                ok = isinstance(config, DynamicFiniteTime)
            else:
                config = self.controller
                ok = type(config).__name__ == target.split(":")[1]
            if ok:
                config = dataclasses.replace(config, **{name: value})
                if target == "estimator":
                    self.estimator = config
                else:
                    self.controller = config


def apply_controller_shorthand(config: DynamicExperimentConfig, name: str) -> None:
    """Sets ``config.controller`` (and model_reduction, and the estimator if it is
    the default) from a first-layout controller string."""
    if name not in CONTROLLER_SHORTHANDS:
        raise ValueError(f"controller must be one of {CONTROLLERS}, got {name!r}")
    cls, estimator, reduction = CONTROLLER_SHORTHANDS[name]
    config.controller = cls()
    config.model_reduction = reduction and config.model_reduction
    if estimator is None and _is_default_estimator(config.estimator):
        config.estimator = NoEstimator()


def _is_default_estimator(e) -> bool:
    """``e`` is DynamicFiniteTime() with its unset fields, or with the
    paper's values in them (what they resolve to in the ideal world)."""
    from drakeft.experiments.dynamic.auto import PAPER_ESTIMATOR as paper

    if not isinstance(e, DynamicFiniteTime):
        return False
    fill = {k: x for k, x in paper.items() if getattr(e, k) is None}
    return dataclasses.replace(e, **fill) == dataclasses.replace(
        DynamicFiniteTime(), **paper
    )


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


#: Fewest random states for the base parameters: with 10 samples the stacked
#: regressor has at least as many rows (10 N) as standard parameters.
MIN_BASE_SAMPLES = 10


def _gains(field: str, value, n: int, strict: bool) -> None:
    """A gain vector: empty (the robot's default) or n finite numbers >= 0 (> 0
    if strict)."""
    if isinstance(value, list | tuple) and len(value) == 0:
        return
    v.vector(field, value, n, low=0.0, strict=strict)


def check_flat_fields(raw: dict, num_joints: int) -> None:
    """Checks the first layout's flat fields of a raw YAML mapping under their own
    names (K1 first, then FLAT_FIELDS' order), whether or not the chosen
    controller uses them; raises drakeft.validation.FieldError."""
    n = num_joints
    if "K1" in raw:
        _gains("K1", raw["K1"], n, strict=True)
    checks = {
        "K2": lambda x: _gains("K2", x, n, strict=False),
        "adaptation_gain": lambda x: v.positive("adaptation_gain", x),
        "robust_term": lambda x: v.choice("robust_term", x, ROBUST_TERMS),
        "boundary_layer": lambda x: v.positive("boundary_layer", x),
        "leakage": lambda x: v.choice("leakage", x, LEAKAGES),
        "slotine_li_gain": lambda x: v.positive("slotine_li_gain", x),
        "na2015_gain": lambda x: v.positive("na2015_gain", x),
        "na2015_error_gain": lambda x: v.positive("na2015_error_gain", x),
        "pid_kp": lambda x: _gains("pid_kp", x, n, strict=True),
        "pid_ki": lambda x: _gains("pid_ki", x, n, strict=False),
        "pid_kd": lambda x: _gains("pid_kd", x, n, strict=True),
        "forgetting": lambda x: v.positive("forgetting", x),
        "initial_information": lambda x: v.positive("initial_information", x),
        "estimator_time_step": lambda x: v.positive("estimator_time_step", x),
    }
    for key in FLAT_FIELDS:
        if key in raw:
            checks[key](raw[key])


def _check_excitation_file(config: DynamicExperimentConfig, n: int) -> None:
    from drakeft.excitation import FourierExcitation

    expected = "a FourierExcitationConfig YAML file (period, a, b, offset)"
    name = config.excitation_file
    if not isinstance(name, str):
        raise v.FieldError("excitation_file", expected, name)
    try:
        path = excitation_path(config)
    except ValueError as e:  # no shipped excitation for this robot
        raise v.FieldError(
            "excitation_file", expected, found=f"'' ({str(e).split(': ', 1)[1]})"
        ) from e
    if not path.is_file():
        what = "a directory" if path.is_dir() else "no such file"
        raise v.FieldError(
            "excitation_file",
            expected,
            found=f"{v.short_repr(name)} ({what}: {v.short_repr(str(path))})",
        )
    try:
        excitation = FourierExcitation.load(path)
    except Exception as e:  # noqa: BLE001 - yaml and schema errors of any type
        reason = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise v.FieldError(
            "excitation_file", expected, found=f"{v.short_repr(name)} ({reason[:80]})"
        ) from e
    if excitation.num_joints != n:
        raise v.FieldError(
            "excitation_file",
            f"coefficients for {n} joints",
            found=f"{excitation.num_joints} joints in {v.short_repr(str(path))}",
        )


def validate(config: DynamicExperimentConfig, num_joints: int | None = None) -> None:
    """Checks every field of ``config``; a config that passes builds and runs.

    Gain vectors that are set must have ``num_joints`` entries (default: the
    robot's, which this loads).

    Raises:
        drakeft.validation.FieldError (a ValueError): the first bad field, as
            ``FIELD: expected ..., got ...`` (``controller.kp[2]: ...``).
        drakeft.robots.RobotError: a robot that does not load.
    """
    from pydrake.systems.analysis import GetIntegrationSchemes

    if not isinstance(config.controller, ControllerConfig):
        raise v.FieldError(
            "controller", f"one of {list(CONTROLLERS)}", config.controller
        )
    if not isinstance(config.estimator, EstimatorConfig):
        raise v.FieldError(
            "estimator", f"one of {list(ESTIMATOR_SHORTHANDS)}", config.estimator
        )
    n = num_joints if num_joints is not None else load_robot(config.robot).num_joints
    for name in ("duration", "time_step", "log_period", "lambda_"):
        v.positive(name, getattr(config, name))
    _gains("K1", config.K1, n, strict=True)
    c = config.controller
    if isinstance(c, AdaptiveFiniteTime):
        _gains("controller.K2", c.K2, n, strict=False)
        if c.adaptation_gain is not None:
            v.positive("controller.adaptation_gain", c.adaptation_gain)
        v.choice("controller.robust_term", c.robust_term, ROBUST_TERMS)
        v.positive("controller.boundary_layer", c.boundary_layer)
        v.choice("controller.leakage", c.leakage, LEAKAGES)
        v.choice("controller.discretization", c.discretization, DISCRETIZATIONS)
        v.nonnegative("controller.inertia_floor", c.inertia_floor)
        v.choice("controller.nominal_inertia", c.nominal_inertia, NOMINAL_INERTIAS)
        if c.nominal_inertia != "none" and c.discretization != "sample_rate_aware":
            raise v.FieldError(
                "controller.nominal_inertia",
                '"none" with discretization "explicit" (only "sample_rate_aware" '
                "reads it)",
                c.nominal_inertia,
            )
    elif isinstance(c, SlotineLi):
        v.positive("controller.adaptation_gain", c.adaptation_gain)
    elif isinstance(c, Na2015):
        v.positive("controller.adaptation_gain", c.adaptation_gain)
        v.positive("controller.error_gain", c.error_gain)
    elif isinstance(c, Pid):
        # The blocks' own rules: kp, kd > 0 (PidBaseline rejects kd = 0), ki >= 0.
        _gains("controller.kp", c.kp, n, strict=True)
        _gains("controller.ki", c.ki, n, strict=False)
        _gains("controller.kd", c.kd, n, strict=True)
    elif isinstance(c, Composite):
        v.nonnegative("controller.forgetting", c.forgetting)
        v.positive("controller.initial_gain", c.initial_gain)
        if c.max_trace is not None:
            v.positive("controller.max_trace", c.max_trace)
        v.positive("controller.prediction_weight", c.prediction_weight)
        v.choice("controller.regressor", c.regressor, COMPOSITE_REGRESSORS)
        v.positive("controller.filter_time_constant", c.filter_time_constant)
        if c.regressor == "filtered" and c.filter_time_constant < 2 * config.time_step:
            raise v.FieldError(
                "controller.filter_time_constant",
                f"at least 2 time_step = {2 * config.time_step:g} s",
                c.filter_time_constant,
            )
    e = config.estimator
    if isinstance(e, DynamicFiniteTime):
        # Any period > 0 runs: when it is not a multiple of time_step, the
        # integrator's steps end at its samples too.
        # None: chosen later (drakeft.experiments.dynamic.auto).
        if e.forgetting is not None:
            v.positive("estimator.forgetting", e.forgetting)
        if e.initial_information is not None:
            v.positive("estimator.initial_information", e.initial_information)
        v.positive("estimator.time_step", e.time_step)
        v.choice("estimator.regressor", e.regressor, ESTIMATOR_REGRESSORS)
        if e.filter_time_constant is not None:
            v.positive("estimator.filter_time_constant", e.filter_time_constant)
        if (
            resolved_regressor(config) == "filtered"
            and e.filter_time_constant is not None
            and e.filter_time_constant < 2 * config.time_step
        ):
            raise v.FieldError(
                "estimator.filter_time_constant",
                f"at least 2 time_step = {2 * config.time_step:g} s",
                e.filter_time_constant,
            )
    if isinstance(e, OnlineEstimator):
        from drakeft.online.registry import estimator_config

        v.positive("estimator.time_step", e.time_step)
        v.choice("estimator.regressor", e.regressor, ("acceleration", "filtered"))
        v.positive("estimator.filter_time_constant", e.filter_time_constant)
        try:
            estimator_config({"kind": e.kind, **e.options})
        except ValueError as err:
            raise v.FieldError(
                "estimator",
                "a kind and options of drakeft.online.registry",
                found=str(err),
            ) from err
    if isinstance(c, AdaptiveFiniteTime | Na2015) and isinstance(e, NoEstimator):
        raise v.FieldError(
            "estimator",
            f"an estimator for controller {controller_kind(config)!r}, which reads "
            "one (estimator: ft, or leave it out)",
            "none",
        )
    if not isinstance(config.saturate, bool):
        raise v.FieldError("saturate", "true or false", config.saturate)
    if not isinstance(config.controller_sensors, bool):
        raise v.FieldError(
            "controller_sensors", "true or false", config.controller_sensors
        )
    if not isinstance(config.model_reduction, bool):
        raise v.FieldError("model_reduction", "true or false", config.model_reduction)
    schemes = [s for s in GetIntegrationSchemes() if s != "cenic"]  # cenic needs
    # a SceneGraph-connected plant, which the experiment's plant is not.
    v.choice("integration_scheme", config.integration_scheme, schemes)
    v.integer("base_samples", config.base_samples, low=MIN_BASE_SAMPLES)
    v.integer("base_seed", config.base_seed, low=0, high=2**32)
    _check_joint_terms(config, n)
    _check_excitation_file(config, n)


def real_signals(config: DynamicExperimentConfig) -> bool:
    """True when ``config`` models friction, armature or non-ideal sensors."""
    f = config.friction
    return bool(
        any(x > 0 for x in f.viscous)
        or any(x > 0 for x in f.coulomb)
        or any(x > 0 for x in config.armature)
        or not config.sensors.is_ideal()
    )


def resolved_regressor(config: DynamicExperimentConfig) -> str:
    """The estimator's measurement model: ``estimator.regressor``, or for ""
    "fused" (the paper's exact acceleration) in the ideal world and
    "filtered" (acceleration-free) when ``real_signals(config)``."""
    e = config.estimator
    if not isinstance(e, DynamicFiniteTime):
        return ""
    if e.regressor:
        return e.regressor
    return "filtered" if real_signals(config) else "fused"


def _check_joint_terms(config: DynamicExperimentConfig, n: int) -> None:
    f = config.friction
    if not isinstance(f, FrictionConfig):
        raise v.FieldError("friction", "a mapping {viscous: [...], coulomb: [...]}", f)
    _gains("friction.viscous", f.viscous, n, strict=False)
    _gains("friction.coulomb", f.coulomb, n, strict=False)
    v.positive("friction.coulomb_velocity", f.coulomb_velocity)
    _gains("armature", config.armature, n, strict=False)
    s = config.sensors
    if not isinstance(s, SensorsConfig):
        raise v.FieldError("sensors", "a mapping of SensorsConfig fields", s)
    check_sensors(s, load_robot(config.robot).plant, config.time_step)


def check_sensors(sensors: SensorsConfig, plant, time_step=None) -> None:
    """SensorsConfig.validate as a FieldError (the CLI's one-line config error):
    e.g. an encoder resolution coarser than a joint's range, or a velocity
    window that is not an even number of control periods ``time_step``."""
    try:
        sensors.validate(plant, time_step)
    except ValueError as e:
        text = str(e).splitlines()[0]
        field_name = text.split(" ", 1)[0].split("[", 1)[0].rstrip(":")
        error = v.FieldError(field_name, "valid sensor settings")
        error.message = text
        error.args = (text,)
        raise error from e


#: Before issue 9 the validator was private; kept for callers of that name.
_validate = validate
