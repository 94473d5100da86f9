"""The dynamic estimation and adaptive control experiment (Sections III-B, IV, V-B).

``DynamicExperimentConfig`` holds every setting, with the paper's setup as the
defaults; diagrams/dynamic_estimation.yaml holds the same values.
``make_dynamic_diagram(config)`` wires

    FourierTrajectorySource --desired_state, desired_acceleration--> controller
    controller --actuation--> Saturation (effort limits) --> plant (continuous)
    plant state -----------------------------------------------> controller
    plant state, generalized_acceleration, saturated torque --> estimator
    estimator --Q B_c (or [U_c; B_c] for "na2015")-----------> controller

and ``run_dynamic_experiment(config)`` simulates it and returns logs and metrics.

Simulation: the plant is a continuous MultibodyPlant; every controller and the
estimator update periodically at ``time_step`` and hold their outputs (ZOH).
Between updates the plant is integrated by fixed-step explicit RK2 with step
``time_step`` (one step per control period: the torque is constant over it and
the arm has no stiff element, so a higher order buys nothing the estimator can
see; the estimator samples exact (q, v, vdot, tau) of the simulated arm
whatever the integrator's truncation error).

Layer: builders. This module imports numerics and systems.
"""

import dataclasses
import math
import time
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_load_typed
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.analysis import (
    ApplySimulatorConfig,
    Simulator,
    SimulatorConfig,
)
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, Multiplexer, Saturation

from drakeft.dynamics import BaseParameters, InertialRegressor
from drakeft.excitation import FourierExcitation
from drakeft.laws import ft_sampled_closed_loop_matrix
from drakeft.models import add_baxter
from drakeft.progress import (
    DivergenceMonitor,
    advance_or_diverge,
    bound_check,
    finite_check,
    port_value,
)
from drakeft.resources import data_root
from drakeft.systems.controllers import (
    AdaptiveFiniteTimeController,
    Na2015Controller,
    PidBaseline,
    SlotineLiController,
)
from drakeft.systems.dynamic_estimator import DynamicFiniteTimeEstimator
from drakeft.systems.excitation import FourierTrajectorySource
from drakeft.visualization import add_meshcat_visualizer

__all__ = [
    "CONTROLLERS",
    "DynamicExperimentConfig",
    "DynamicExperimentResult",
    "load_dynamic_config",
    "make_dynamic_diagram",
    "run_dynamic_experiment",
    "damping_step_ratio",
    "regressor_call_time",
    "repo_root",
]

#: The controllers the experiment can run (DynamicExperimentConfig.controller).
CONTROLLERS = ("ft", "slotine_li", "na2015", "pid", "ft_full")


def repo_root() -> Path:
    """The folder holding diagrams/ and models/ (drakeft.resources.data_root():
    the source tree, or the installed package data)."""
    return data_root()


@dataclasses.dataclass
class DynamicExperimentConfig:
    """Settings of the dynamic experiment. Defaults are the paper's setup (V-B).

    Attributes:
        controller: "ft" (eqs. 27, 29 on the base parameters), "slotine_li"
            (gradient law), "na2015" (estimation-error law after [26]), "pid",
            or "ft_full" (eqs. 27, 29 on all 70 parameters: no model reduction).
        duration: simulated time (s). Paper: 30 s.
        time_step: control period h (s): 2 kHz. The paper's "1 kHz" is not
            stable with its gains: the gradient term of (29) with Gamma_d = 20
            closes a loop through the wrist (M_77 ~ 5.7e-4 kg m^2) whose sampled
            spectral radius over the trajectory is ~10.6 at 1 ms and 1.0 at
            0.5 ms (`closed_loop_spectral_radius`); the 1 kHz run diverges.
            h lambda_max(M^-1 K1) is 1.74 at q = 0 for 1 ms, 0.87 for 0.5 ms.
        estimator_time_step: period of the estimator's accumulation and solve
            (s): 250 Hz, a multiple of time_step (any period > 0 runs: when it is
            not a multiple, the integrator's steps end at its samples too). The
            paper runs it at the control rate (1 kHz); sampling does not change
            B_c = U_c Phi_r (exact data),
            so Q B_c converges the same (measured: 2.82e-8 at 10 s for 1 ms and
            for 2 ms; 30-s FT run at 500 Hz / 250 Hz: final relative parameter
            error 1.0e-13 / 1.7e-13, tracking RMSE 9.38e-6 / 9.31e-6 rad, all 43
            base parameters within tolerance) and each halving of the rate saves
            half of the estimator's cost (30-s run: 3.87x -> 4.15x realtime).
        K2: robust-term gains of (27) (N m). Paper: diag[26, 19, 3, 5, 0.4, 0.75,
            0.03].
        adaptation_gain: Gamma_d of (29). Paper: 20.
        forgetting: delta of (13), (17) (1/s). Paper: 2.
        initial_information: eta of Q0 = eta I (units of U_c). Not given in the
            paper; 1.
        lambda_: lambda of (25) (1/s). Not given in the paper; 5 (as in the
            reference of NOTES.md).
        robust_term: "boundary_layer" (chattering-free, default), "sign" (the
            literal -K2 e_s/||e_s||) or "none".
        boundary_layer: epsilon of the boundary layer (rad/s). Inside the layer
            tau_r is a damping K2/epsilon; it is sized from the control period:
            the sampled closed loop (damping K1 + K2/epsilon, gradient Gamma_d)
            is stable along the trajectory for epsilon >= 0.2 rad/s at
            h = 0.5 ms (`closed_loop_spectral_radius`); 0.5 rad/s keeps a margin.
        leakage: "implicit" (backward Euler, chattering-free) or "explicit"
            discretization of the leakage of (29).
        slotine_li_gain: Gamma of the Slotine-Li baseline: 10. Gamma = 20 (the
            paper's Gamma_d) diverges at 2 kHz without the leakage (10-s runs:
            Gamma = 5 -> tracking RMSE 8.5e-4 rad, 10 -> 4.8e-4, 20 -> diverged).
        na2015_gain: Gamma of the after-[26] baseline (the same as Gamma_d).
        na2015_error_gain: kappa of the after-[26] baseline (1/(units of U_c)):
            100, the best of {1, 10, 100} in 10-s runs (relative parameter error
            6.8e-5, 8.8e-6, 9.2e-7); the implicit step is stable for any kappa.
        pid_kp: PID proportional gains (N m/rad): 200 K1 (1/s).
        pid_ki: PID integral gains (N m/(rad s)): 3000 K1 (1/s^2).
        pid_kd: PID derivative gains (N m s/rad): K1, the damping the control
            rate allows. Chosen as the best of a sweep kp/ki = {5/5, 20/50,
            50/300, 100/1000, 200/3000} K1 (10-s tracking RMSE 2.0e-2, 3.6e-3,
            8.2e-4, 2.7e-4, 9.4e-5 rad), none of which clipped the torque;
            kd = 1.5 K1 did not help. These are far stiffer than a real Baxter.
        saturate: clip the commanded torque at the model's effort limits.
        excitation_file: YAML of the Fourier excitation (FourierExcitationConfig),
            relative to the source tree unless absolute.
        integration_scheme: Drake integrator of the continuous plant between
            control steps, run with a fixed step equal to time_step.
        log_period: sampling period of the state/parameter logs (s); the torque
            is logged at every control step, lambda_min(U_c) every 0.1 s.
        base_samples: random states used to compute the base parameters.
        base_seed: seed of those states.
    """

    controller: str = "ft"
    duration: float = 30.0
    time_step: float = 5e-4
    estimator_time_step: float = 4e-3
    K1: list[float] = dataclasses.field(
        default_factory=lambda: [320.0, 185.0, 40.0, 42.0, 5.0, 10.0, 0.38]
    )
    K2: list[float] = dataclasses.field(
        default_factory=lambda: [26.0, 19.0, 3.0, 5.0, 0.4, 0.75, 0.03]
    )
    adaptation_gain: float = 20.0
    forgetting: float = 2.0
    initial_information: float = 1.0
    lambda_: float = 5.0
    robust_term: str = "boundary_layer"
    boundary_layer: float = 0.5
    leakage: str = "implicit"
    slotine_li_gain: float = 10.0
    na2015_gain: float = 20.0
    na2015_error_gain: float = 100.0
    pid_kp: list[float] = dataclasses.field(
        default_factory=lambda: [64000.0, 37000.0, 8000.0, 8400.0, 1000.0, 2000.0, 76.0]
    )
    pid_ki: list[float] = dataclasses.field(
        default_factory=lambda: [
            960000.0,
            555000.0,
            120000.0,
            126000.0,
            15000.0,
            30000.0,
            1140.0,
        ]
    )
    pid_kd: list[float] = dataclasses.field(
        default_factory=lambda: [320.0, 185.0, 40.0, 42.0, 5.0, 10.0, 0.38]
    )
    saturate: bool = True
    excitation_file: str = "diagrams/dynamic_excitation.yaml"
    integration_scheme: str = "runge_kutta2"
    log_period: float = 0.01
    base_samples: int = 100
    base_seed: int = 0


def load_dynamic_config(filename=None, **overrides) -> DynamicExperimentConfig:
    """Loads a DynamicExperimentConfig from YAML (defaults if None), then applies
    keyword overrides (field names)."""
    if filename is None:
        config = DynamicExperimentConfig()
    else:
        config = yaml_load_typed(schema=DynamicExperimentConfig, filename=str(filename))
    return dataclasses.replace(config, **overrides) if overrides else config


#: Period of the divergence checks during a run (simulated s). One round of
#: checks took 0.1-0.3 ms of wall time on the FT run (loaded machine): about
#: 1 % of the run at 20 rounds per simulated second. A block that meets a
#: non-finite value between checks raises, and that counts as divergence too.
DIVERGENCE_CHECK_PERIOD = 0.05
#: A run has diverged when a joint's tracking error |q_i - q_d,i| exceeds this
#: (rad): half a turn, far outside any tracking controller's working range.
DIVERGENCE_TRACKING_ERROR = math.pi
#: ... or when a commanded torque exceeds this many times the joint's effort
#: limit (before saturation), or any state, torque or estimate is not finite.
DIVERGENCE_TORQUE_FACTOR = 100.0
#: Fewest random states for the base parameters: with 10 samples the stacked
#: regressor has at least as many rows (10 N) as standard parameters.
MIN_BASE_SAMPLES = 10


def validate(config: DynamicExperimentConfig) -> None:
    """Checks every field of ``config``; a config that passes builds and runs.

    Raises:
        drakeft.validation.FieldError (a ValueError): the first bad field, as
            ``FIELD: expected ..., got ...``.
    """
    from pydrake.systems.analysis import GetIntegrationSchemes

    from drakeft import models
    from drakeft import validation as v

    n = len(models.BAXTER_JOINTS)
    v.choice("controller", config.controller, CONTROLLERS)
    for name in ("duration", "time_step", "estimator_time_step", "log_period"):
        v.positive(name, getattr(config, name))
    for name in (
        "adaptation_gain",
        "forgetting",
        "initial_information",
        "lambda_",
        "boundary_layer",
        "slotine_li_gain",
        "na2015_gain",
        "na2015_error_gain",
    ):
        v.positive(name, getattr(config, name))
    # The blocks' own rules: K1, kp, kd > 0 (PidBaseline rejects kd = 0);
    # K2 and the integral gains >= 0.
    for name, strict in (
        ("K1", True),
        ("K2", False),
        ("pid_kp", True),
        ("pid_ki", False),
        ("pid_kd", True),
    ):
        v.vector(name, getattr(config, name), n, low=0.0, strict=strict)
    v.choice("robust_term", config.robust_term, ("boundary_layer", "sign", "none"))
    v.choice("leakage", config.leakage, ("implicit", "explicit"))
    if not isinstance(config.saturate, bool):
        raise v.FieldError("saturate", "true or false", config.saturate)
    schemes = [s for s in GetIntegrationSchemes() if s != "cenic"]  # cenic needs
    # a SceneGraph-connected plant, which the experiment's plant is not.
    v.choice("integration_scheme", config.integration_scheme, schemes)
    v.integer("base_samples", config.base_samples, low=MIN_BASE_SAMPLES)
    v.integer("base_seed", config.base_seed, low=0, high=2**32)
    _check_excitation_file(config, n)


def _check_excitation_file(config: DynamicExperimentConfig, n: int) -> None:
    from drakeft.validation import FieldError, short_repr

    name = config.excitation_file
    expected = "a FourierExcitationConfig YAML file (period, a, b, offset)"
    if not isinstance(name, str) or not name:
        raise FieldError("excitation_file", expected, name)
    path = excitation_path(config)
    if not path.is_file():
        what = "a directory" if path.is_dir() else "no such file"
        raise FieldError(
            "excitation_file",
            expected,
            found=f"{short_repr(name)} ({what}: {short_repr(str(path))})",
        )
    try:
        excitation = FourierExcitation.load(path)
    except Exception as e:  # noqa: BLE001 - yaml and schema errors of any type
        reason = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise FieldError(
            "excitation_file", expected, found=f"{short_repr(name)} ({reason[:80]})"
        ) from e
    if excitation.num_joints != n:
        raise FieldError(
            "excitation_file",
            f"coefficients for {n} joints",
            found=f"{excitation.num_joints} joints in {short_repr(name)}",
        )


#: Before issue 9 the validator was private; kept for callers of that name.
_validate = validate


def excitation_path(config: DynamicExperimentConfig) -> Path:
    p = Path(config.excitation_file)
    return p if p.is_absolute() else repo_root() / p


def damping_step_ratio(plant: MultibodyPlant, gains, positions, time_step: float):
    """h lambda_max(M(q)^-1 diag(gains)) at each row of ``positions`` (K, N).

    For a sampled damping -K qdot with zero-order hold this is the per-step
    contraction factor's distance from 1; the explicit loop is stable only below 2.
    """
    context = plant.CreateDefaultContext()
    k_half = np.sqrt(np.asarray(gains, dtype=float))
    out = np.empty(len(positions))
    for i, q in enumerate(np.atleast_2d(positions)):
        plant.SetPositions(context, q)
        Minv = np.linalg.inv(plant.CalcMassMatrix(context))
        A = k_half[:, None] * Minv * k_half[None, :]
        out[i] = time_step * np.linalg.eigvalsh(0.5 * (A + A.T))[-1]
    return out


@dataclasses.dataclass
class _Model:
    plant: MultibodyPlant
    regressor: InertialRegressor
    base: BaseParameters
    phi: np.ndarray  # true standard parameters (10N)
    phi_r: np.ndarray  # true base parameters


_MODEL_CACHE: dict = {}


def _model(config: DynamicExperimentConfig) -> _Model:
    """The numerics plant, regressor and base parameters (cached per seed)."""
    key = (config.base_samples, config.base_seed)
    if key not in _MODEL_CACHE:
        plant = MultibodyPlant(0.0)
        add_baxter(plant)
        plant.Finalize()
        regressor = InertialRegressor(plant)
        base = BaseParameters.from_regressor(
            regressor, num_samples=config.base_samples, seed=config.base_seed
        )
        phi = regressor.parameters(plant.CreateDefaultContext())
        _MODEL_CACHE[key] = _Model(plant, regressor, base, phi, base.project(phi))
    return _MODEL_CACHE[key]


def make_dynamic_diagram(config: DynamicExperimentConfig, meshcat=None):
    """Builds the experiment's diagram.

    Returns:
        (diagram, parts) where parts is a dict with the subsystems ("plant",
        "source", "controller", "estimator" or None, "saturation" or None), the
        loggers ("state_log", "desired_log", "actuation_log", "applied_log",
        "parameter_log" or None, "estimate_log" or None, "excitation_log" or
        None), and the numerics ("regressor", "base", "phi", "phi_r",
        "excitation").
    """
    _validate(config)
    model = _model(config)
    regressor, base = model.regressor, model.base
    h = config.time_step
    excitation = FourierExcitation.load(excitation_path(config))

    builder = DiagramBuilder()
    if meshcat is None:
        plant = builder.AddNamedSystem("plant", MultibodyPlant(0.0))
        add_baxter(builder)
        plant.Finalize()
    else:
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
        add_baxter(plant)
        plant.Finalize()
        add_meshcat_visualizer(builder, scene_graph, meshcat)
    n = plant.num_actuated_dofs()
    if excitation.num_joints != n:
        raise ValueError(
            f"excitation has {excitation.num_joints} joints, the plant {n} actuators"
        )

    source = builder.AddNamedSystem("excitation", FourierTrajectorySource(excitation))
    kind = config.controller
    gains = dict(K1=config.K1, lambda_=config.lambda_, time_step=h)
    if kind in ("ft", "ft_full"):
        controller = AdaptiveFiniteTimeController(
            regressor,
            base if kind == "ft" else None,
            K2=config.K2,
            adaptation_gain=config.adaptation_gain,
            robust=config.robust_term,
            boundary_layer=config.boundary_layer,
            leakage=config.leakage,
            **gains,
        )
    elif kind == "slotine_li":
        controller = SlotineLiController(
            regressor, base, adaptation_gain=config.slotine_li_gain, **gains
        )
    elif kind == "na2015":
        controller = Na2015Controller(
            regressor,
            base,
            adaptation_gain=config.na2015_gain,
            error_gain=config.na2015_error_gain,
            **gains,
        )
    else:
        controller = PidBaseline(
            kp=config.pid_kp, ki=config.pid_ki, kd=config.pid_kd, time_step=h
        )
    controller = builder.AddNamedSystem("controller", controller)

    effort = np.array(
        [
            plant.get_joint_actuator(i).effort_limit()
            for i in plant.GetJointActuatorIndices()
        ]
    )
    if config.saturate:
        saturation = builder.AddNamedSystem("saturation", Saturation(-effort, effort))
        builder.Connect(
            controller.get_output_port_actuation(), saturation.get_input_port()
        )
        applied = saturation.get_output_port()
    else:
        saturation = None
        applied = controller.get_output_port_actuation()
    builder.Connect(applied, plant.get_actuation_input_port())
    builder.Connect(
        plant.get_state_output_port(), controller.get_input_port_estimated_state()
    )
    builder.Connect(
        source.get_output_port_desired_state(),
        controller.get_input_port_desired_state(),
    )
    builder.Connect(
        source.get_output_port_desired_acceleration(),
        controller.get_input_port_desired_acceleration(),
    )

    estimator = None
    if kind in ("ft", "ft_full", "na2015"):
        estimator = builder.AddNamedSystem(
            "estimator",
            DynamicFiniteTimeEstimator(
                regressor,
                base if kind != "ft_full" else None,
                forgetting=config.forgetting,
                initial_information=config.initial_information,
                time_step=config.estimator_time_step,
            ),
        )
        builder.Connect(
            plant.get_state_output_port(), estimator.get_input_port_estimated_state()
        )
        builder.Connect(
            plant.get_generalized_acceleration_output_port(),
            estimator.get_input_port_generalized_acceleration(),
        )
        builder.Connect(applied, estimator.get_input_port_actuation())
        if kind == "na2015":
            p = estimator.num_parameters
            mux = builder.AddNamedSystem("information_mux", Multiplexer([p * p, p]))
            builder.Connect(
                estimator.get_output_port_information_matrix(), mux.get_input_port(0)
            )
            builder.Connect(
                estimator.get_output_port_information_vector(), mux.get_input_port(1)
            )
            builder.Connect(
                mux.get_output_port(), controller.get_input_port_estimator()
            )
        else:
            builder.Connect(
                estimator.get_output_port_estimated_parameters(),
                controller.get_input_port_estimator(),
            )

    lp = config.log_period
    parts = dict(
        plant=plant,
        source=source,
        controller=controller,
        estimator=estimator,
        saturation=saturation,
        regressor=regressor,
        base=base,
        phi=model.phi,
        phi_r=model.phi_r,
        excitation=excitation,
        effort_limits=effort,
        numerics_plant=model.plant,
    )
    parts["state_log"] = LogVectorOutput(plant.get_state_output_port(), builder, lp)
    parts["desired_log"] = LogVectorOutput(
        source.get_output_port_desired_state(), builder, lp
    )
    parts["actuation_log"] = LogVectorOutput(
        controller.get_output_port_actuation(), builder, h
    )
    parts["parameter_log"] = (
        LogVectorOutput(controller.get_output_port_estimated_parameters(), builder, lp)
        if controller.num_parameters
        else None
    )
    if estimator is not None:
        parts["estimate_log"] = LogVectorOutput(
            estimator.get_output_port_estimated_parameters(), builder, lp
        )
        parts["excitation_log"] = LogVectorOutput(
            estimator.get_output_port_excitation(), builder, max(lp, 0.1)
        )
    else:
        parts["estimate_log"] = parts["excitation_log"] = None
    diagram = builder.Build()
    diagram.set_name(f"dynamic_{kind}")
    return diagram, parts


@dataclasses.dataclass
class DynamicExperimentResult:
    """Logs (numpy arrays) and metrics of one run.

    Attributes:
        config: the configuration run.
        t: log times (s), (K,).
        q, v: joint positions and velocities (K, N).
        q_d, v_d: desired positions and velocities (K, N).
        t_tau: actuation log times (s), (M,).
        tau: commanded torque (M, N) (before saturation).
        phi_hat: the controller's estimate in base-parameter coordinates (K, P),
            or None (PID). For "ft_full" it is the projection of the 70-parameter
            estimate on the base parameters.
        qb: the estimator's Q B_c in base coordinates (K, P), or None.
        excitation: lambda_min(U_c) every 0.1 s (from t = 0), or None.
        phi_r: true base parameters (P,).
        base_names: names of the base parameters.
        metrics: dict (see `compute_metrics`).
    """

    config: DynamicExperimentConfig
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    q_d: np.ndarray
    v_d: np.ndarray
    t_tau: np.ndarray
    tau: np.ndarray
    phi_hat: np.ndarray | None
    qb: np.ndarray | None
    excitation: np.ndarray | None
    phi_r: np.ndarray
    base_names: tuple
    metrics: dict


def _settling_time(t, rel, threshold):
    """First log time after which rel stays <= threshold; None if never."""
    above = np.flatnonzero(~(rel <= threshold))
    if above.size == 0:
        return float(t[0])
    if above[-1] == len(rel) - 1:
        return None
    return float(t[above[-1] + 1])


def compute_metrics(
    result: DynamicExperimentResult, effort, tracking_start=5.0, duration=None
):
    """Tracking, parameter, chattering and saturation metrics of a run.

    - tracking_rmse: per joint sqrt(mean (q - q_d)^2) over t >= tracking_start (rad);
      tracking_rmse_overall: the same over all joints.
    - final_param_error: |Phi_hat_r - Phi_r| per base parameter at the end (None
      for PID); final_rel_error ||.||/||Phi_r||; num_outside_tolerance: entries
      outside max(1% |Phi_r|, 1e-4).
    - time_to_rel_error_5pct / 1pct: first time after which ||Phi_hat_r - Phi_r||
      / ||Phi_r|| stays below 5% / 1% (None if it does not).
    - torque_tv_per_s: sum over steps and joints of |tau_k+1 - tau_k|, divided by
      the duration (N m/s), of the commanded torque.
    - saturation_clips: control steps where a joint's command exceeded its effort
      limit (per joint and total).

    ``duration``: simulated time of the run (s) if it stopped early, else the
    config's.
    """
    t, cfg = result.t, result.config
    span = cfg.duration if duration is None else duration
    mask = t >= tracking_start - 1e-9
    err = result.q - result.q_d
    rmse = (
        np.sqrt(np.mean(err[mask] ** 2, axis=0))
        if mask.any()
        else np.full(err.shape[1], np.nan)
    )
    m = dict(
        tracking_rmse=rmse.tolist(),
        tracking_rmse_overall=float(np.sqrt(np.mean(err[mask] ** 2)))
        if mask.any()
        else None,
        max_abs_tracking_error=np.abs(err[mask]).max(axis=0).tolist()
        if mask.any()
        else None,
    )
    phi_r = result.phi_r
    norm_r = float(np.linalg.norm(phi_r))
    if result.phi_hat is not None:
        final = np.abs(result.phi_hat[-1] - phi_r)
        rel = np.linalg.norm(result.phi_hat - phi_r, axis=1) / norm_r
        tol = np.maximum(0.01 * np.abs(phi_r), 1e-4)
        m.update(
            final_param_error=final.tolist(),
            final_rel_error=float(rel[-1]),
            num_outside_tolerance=int(np.sum(final > tol)),
            time_to_rel_error_5pct=_settling_time(t, rel, 0.05),
            time_to_rel_error_1pct=_settling_time(t, rel, 0.01),
        )
    else:
        m.update(
            final_param_error=None,
            final_rel_error=None,
            num_outside_tolerance=None,
            time_to_rel_error_5pct=None,
            time_to_rel_error_1pct=None,
        )
    if result.qb is not None:
        m["final_qb_rel_error"] = float(np.linalg.norm(result.qb[-1] - phi_r) / norm_r)
    tau = result.tau
    m["torque_tv_per_s"] = float(np.abs(np.diff(tau, axis=0)).sum() / span)
    m["torque_tv_per_s_per_joint"] = (
        np.abs(np.diff(tau, axis=0)).sum(axis=0) / span
    ).tolist()
    clips = (np.abs(tau) > effort[None, :]).sum(axis=0)
    m["saturation_clips"] = int(clips.sum())
    m["saturation_clips_per_joint"] = clips.astype(int).tolist()
    m["saturation_enabled"] = bool(cfg.saturate)
    m["max_abs_torque"] = np.abs(tau).max(axis=0).tolist()
    return m


def regressor_call_time(regressor: InertialRegressor, q, v, num: int = 200) -> float:
    """Time (s) of one call of the compiled regressor inside a kernel: the median
    over 5 rounds of the per-sample time of ``regressor_batch`` on ``num`` rows of
    the (K, N) arrays q, v (vdot = 0), without Python's per-call overhead."""
    k = min(num, len(q))
    Q = np.ascontiguousarray(q[:k])
    V = np.ascontiguousarray(v[:k])
    rounds = []
    for _ in range(5):
        t0 = time.perf_counter()
        regressor.regressor_batch(Q, V, np.zeros_like(V))
        rounds.append((time.perf_counter() - t0) / k)
    return float(np.median(rounds))


def divergence_checks(parts: dict) -> list:
    """The checks that stop a diverged run (see DivergenceMonitor): a finite
    plant state and estimate, |q_i - q_d,i| <= DIVERGENCE_TRACKING_ERROR, and a
    commanded |tau_i| <= DIVERGENCE_TORQUE_FACTOR x effort limit_i."""
    plant, controller = parts["plant"], parts["controller"]
    excitation = parts["excitation"]
    n = plant.num_positions()

    def state(root):
        # The state itself: Eval of the state output port costs ~0.2 ms here.
        return plant.GetPositionsAndVelocities(plant.GetMyContextFromRoot(root))

    def tracking_error(root):
        # q_d from the excitation itself (what `source` outputs), without a
        # Python system evaluation.
        return state(root)[:n] - excitation.evaluate(root.get_time())[0]

    def torque(root):
        return controller.get_output_port_actuation().Eval(
            controller.GetMyContextFromRoot(root)
        )

    checks = [
        finite_check("plant state", state),
        bound_check("q - q_d", "rad", tracking_error, DIVERGENCE_TRACKING_ERROR),
        bound_check(
            "tau",
            "N m",
            torque,
            DIVERGENCE_TORQUE_FACTOR * np.asarray(parts["effort_limits"]),
        ),
    ]
    if controller.num_parameters:
        checks.append(
            finite_check(
                "estimated parameters",
                port_value(
                    controller.get_output_port_estimated_parameters(), controller
                ),
            )
        )
    return checks


def run_dynamic_experiment(
    config: DynamicExperimentConfig, monitor=None, meshcat=None
) -> DynamicExperimentResult:
    """Builds and simulates the experiment; returns logs and metrics.

    Args:
        config: the settings.
        monitor: optional callable(simulator) that attaches a progress monitor
            (e.g. ``drakeft.progress.ProgressMonitor(...).attach``).
        meshcat: optional pydrake.geometry.Meshcat that shows the arm.
    """
    t_build = time.perf_counter()
    diagram, parts = make_dynamic_diagram(config, meshcat=meshcat)
    build_time = time.perf_counter() - t_build
    simulator = Simulator(diagram)
    ApplySimulatorConfig(
        SimulatorConfig(
            integration_scheme=config.integration_scheme,
            max_step_size=config.time_step,
            use_error_control=False,
            target_realtime_rate=0.0,
            publish_every_time_step=False,
        ),
        simulator,
    )
    if monitor is not None:
        monitor(simulator)
    guard = DivergenceMonitor(divergence_checks(parts), DIVERGENCE_CHECK_PERIOD)
    guard.attach(simulator)
    t0 = time.perf_counter()
    advance_or_diverge(simulator, config.duration, guard)
    wall = time.perf_counter() - t0
    context = simulator.get_context()

    n = parts["plant"].num_positions()
    base = parts["base"]

    def log(name):
        logger = parts[name]
        if logger is None:
            return None, None
        data = logger.FindLog(context)
        return data.sample_times(), data.data().T

    t, x = log("state_log")
    _, xd = log("desired_log")
    t_tau, tau = log("actuation_log")
    _, phi_hat = log("parameter_log")
    _, qb = log("estimate_log")
    _, exc = log("excitation_log")
    if config.controller == "ft_full":
        phi_hat = base.project(phi_hat)
        qb = base.project(qb)
    k = min(len(t), len(xd))
    result = DynamicExperimentResult(
        config=config,
        t=t[:k],
        q=x[:k, :n],
        v=x[:k, n:],
        q_d=xd[:k, :n],
        v_d=xd[:k, n:],
        t_tau=t_tau,
        tau=tau,
        phi_hat=None if phi_hat is None else phi_hat[:k],
        qb=None if qb is None else qb[:k],
        excitation=None if exc is None else exc[:, 0],
        phi_r=parts["phi_r"],
        base_names=tuple(base.names),
        metrics={},
    )
    # The paper's window starts after 5 s; shorter (test) runs use their 2nd half.
    tracking_start = min(5.0, 0.5 * config.duration)
    sim_time = context.get_time()
    metrics = compute_metrics(
        result,
        parts["effort_limits"],
        tracking_start,
        None if guard.diverged is None else max(sim_time, config.time_step),
    )
    metrics["tracking_start_s"] = tracking_start
    metrics["sim_time_s"] = sim_time
    if guard.diverged is not None:
        metrics["diverged"] = guard.diverged
    timing = {
        "wall_time_s": wall,
        "build_time_s": build_time,
        "realtime_factor": sim_time / wall,
    }
    ctrl, est = parts["controller"], parts["estimator"]
    per_call = regressor_call_time(parts["regressor"], result.q, result.v)
    timing["regressor_call_s"] = per_call

    def regressor_time(system):
        # None: the regressor runs inside the update's kernel and is not timed
        # apart; it is then estimated as calls x the kernel's per-call time.
        t = system.timing["regressor"]
        return system.timing["calls"] * per_call if t is None else t

    timing["controller_update_s"] = ctrl.timing["update"]
    timing["controller_regressor_s"] = regressor_time(ctrl)
    timing["controller_updates"] = ctrl.timing["calls"]
    if est is not None:
        timing["estimator_update_s"] = est.timing["update"]
        timing["estimator_regressor_s"] = regressor_time(est)
        timing["estimator_updates"] = est.timing["calls"]
        status = est.get_output_port_status().Eval(est.GetMyContextFromRoot(context))
        metrics["estimator_holds"] = int(status[0])
        # Rejected samples of each block (issue 9): the estimator holds its
        # estimate on a sample it rejects; the other blocks reject none.
        metrics["rejected_samples"] = {"estimator": int(status[0])}
    else:
        metrics["rejected_samples"] = {}
        timing["estimator_update_s"] = timing["estimator_regressor_s"] = 0.0
        timing["estimator_updates"] = 0
    timing["drake_overhead_s"] = (
        wall - timing["controller_update_s"] - timing["estimator_update_s"]
    )
    timing["regressor_s"] = (
        timing["controller_regressor_s"] + timing["estimator_regressor_s"]
    )
    metrics.update(timing)
    result.metrics = metrics
    return result


# ------------------------------------------------------------------------------
# Design checks (reported in metrics.json)
# ------------------------------------------------------------------------------


def closed_loop_spectral_radius(
    config: DynamicExperimentConfig,
    time_step: float | None = None,
    num: int = 100,
    discretization: str = "explicit",
    inertia: str = "exact",
    inertia_floor: float = 0.5,
) -> float:
    """Largest spectral radius of the sampled FT closed loop, frozen along q_d.

    At each of ``num`` samples over one period of the excitation, with M, S_r
    frozen and C neglected, the loop of one control step is
    drakeft.laws.ft_sampled_closed_loop_matrix for ``discretization``
    ("explicit": Phi_hat_k+1 first, then tau_k with it; "sample_rate_aware":
    damping and gradient through the predicted errors), with K = K1 (+
    K2/epsilon inside the boundary layer). For "sample_rate_aware", ``inertia``
    is the controller's M_hat without its floor: "exact" (M: a converged target
    or an exact prior) or "none" (0: the floor alone, Phi_hat = Q B_c = 0), and
    ``inertia_floor`` the controller's mu (floor mu h K1).
    Radius > 1 means the sampled adaptive loop diverges. Parameter directions
    S_r cannot see have eigenvalue exactly 1.
    """
    h = config.time_step if time_step is None else time_step
    if inertia not in ("exact", "none"):
        raise ValueError(f"inertia must be 'exact' or 'none', got {inertia!r}")
    model = _model(config)
    plant, context = model.plant, model.plant.CreateDefaultContext()
    excitation = FourierExcitation.load(excitation_path(config))
    K = np.asarray(config.K1, float)
    if config.robust_term == "boundary_layer":
        K = K + np.asarray(config.K2, float) / config.boundary_layer
    worst = 0.0
    for t in np.linspace(0.0, excitation.period, num, endpoint=False):
        q, v, a = excitation.evaluate(t)
        plant.SetPositions(context, q)
        M = plant.CalcMassMatrix(context)
        S = model.base.reduce(model.regressor.slotine_li(q, v, v, a))
        A = ft_sampled_closed_loop_matrix(
            M,
            S,
            K,
            config.adaptation_gain,
            h,
            discretization,
            inertia_model=None if inertia == "exact" else np.zeros_like(M),
            inertia_floor=inertia_floor,
            floor_damping=config.K1,
        )
        worst = max(worst, float(np.abs(np.linalg.eigvals(A)).max()))
    return worst


def design_checks(config: DynamicExperimentConfig) -> dict:
    """Stability and excitation numbers of the configured setup along q_d."""
    model = _model(config)
    excitation = FourierExcitation.load(excitation_path(config))
    t = np.linspace(0.0, excitation.period, 400, endpoint=False)
    Q, V, A = excitation.evaluate_batch(t)
    rho = {}
    for label, h in (("control", config.time_step), ("1kHz", 1e-3)):
        r1 = damping_step_ratio(model.plant, config.K1, Q, h)
        r2 = damping_step_ratio(model.plant, config.K2, Q, h)
        rho[label] = dict(
            time_step=h,
            h_lambda_max_Minv_K1_max=float(r1.max()),
            h_lambda_max_Minv_K1_at_q0=float(
                damping_step_ratio(
                    model.plant, config.K1, np.zeros((1, Q.shape[1])), h
                )[0]
            ),
            h_lambda_max_Minv_K2_max=float(r2.max()),
            closed_loop_spectral_radius=closed_loop_spectral_radius(config, h),
        )
    S = model.regressor.regressor_batch(Q, V, A)
    Sr = model.base.reduce(S).reshape(-1, model.base.num_base)
    return dict(
        stability=rho,
        cond_stacked_base_regressor=float(np.linalg.cond(Sr)),
        excitation_period=excitation.period,
        excitation_harmonics=int(excitation.a.shape[1]),
    )


# ------------------------------------------------------------------------------
# Figures and tables (Figs. 16-25, Table III)
# ------------------------------------------------------------------------------

#: Plot labels of the controllers.
LABELS = {
    "ft": "FT (proposed)",
    "ft_sign": "FT, literal sign term",
    "na2015": "adaptive after [26]",
    "slotine_li": "Slotine-Li",
    "pid": "PID",
    "ft_full": "FT, no MR (70 params)",
}
_STYLES = {
    "ft": dict(color="C0", lw=1.4),
    "ft_sign": dict(color="C5", lw=0.8),
    "na2015": dict(color="C1", lw=1.0, ls="--"),
    "slotine_li": dict(color="C2", lw=1.0, ls=":"),
    "pid": dict(color="C3", lw=1.0, ls="-."),
    "ft_full": dict(color="C4", lw=1.0, ls="--"),
}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def write_tracking_figures(
    results: dict, out_dir: Path, keys=("ft", "na2015", "slotine_li", "pid")
) -> list[str]:
    """Figs. 16-22: per joint, q_d and q (top) and q - q_d (bottom)."""
    plt = _plt()
    names = []
    ref = results[keys[0]]
    for j in range(ref.q.shape[1]):
        fig, (ax0, ax1) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
        ax0.plot(ref.t, ref.q_d[:, j], "k", lw=2.0, alpha=0.35, label="reference")
        for k in keys:
            if k in results:
                r = results[k]
                ax0.plot(r.t, r.q[:, j], label=LABELS[k], **_STYLES[k])
                ax1.plot(r.t, r.q[:, j] - r.q_d[:, j], label=LABELS[k], **_STYLES[k])
        ax0.set_ylabel(f"q{j + 1} (rad)")
        ax1.set_ylabel(f"q{j + 1} - q{j + 1},d (rad)")
        ax1.set_xlabel("t (s)")
        ax1.set_yscale("symlog", linthresh=1e-5)
        ax0.legend(fontsize=7, loc="upper right")
        ax0.set_title(f"Tracking performance of joint {j + 1} (cf. Fig. {16 + j})")
        fig.tight_layout()
        name = f"fig{16 + j}_tracking_joint{j + 1}.png"
        fig.savefig(out_dir / name, dpi=110)
        plt.close(fig)
        names.append(name)
    return names


def write_rmse_figure(
    results: dict, out_dir: Path, keys=("ft", "na2015", "slotine_li", "pid", "ft_full")
) -> str:
    """Fig. 23: tracking RMSE per joint (after 5 s) and the running RMSE."""
    plt = _plt()
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(11, 4))
    keys = [k for k in keys if k in results]
    width = 0.8 / len(keys)
    for i, k in enumerate(keys):
        r = results[k]
        rmse = np.asarray(r.metrics["tracking_rmse"])
        x = np.arange(len(rmse)) + (i - (len(keys) - 1) / 2) * width
        ax0.bar(x, rmse, width, label=LABELS[k], color=_STYLES[k]["color"])
        err2 = np.mean((r.q - r.q_d) ** 2, axis=1)
        window = max(1, min(len(err2), int(round(1.0 / r.config.log_period))))
        running = np.sqrt(np.convolve(err2, np.ones(window) / window, mode="same"))
        ax1.plot(r.t, running, label=LABELS[k], **_STYLES[k])
    ax0.set_yscale("log")
    ax0.set_xticks(range(7), [f"J{j + 1}" for j in range(7)])
    ax0.set_ylabel("tracking RMSE after 5 s (rad)")
    ax0.legend(fontsize=7)
    ax1.set_yscale("log")
    ax1.set_xlabel("t (s)")
    ax1.set_ylabel("1-s running RMSE over joints (rad)")
    fig.suptitle("RMSE of the tracking error (cf. Fig. 23)")
    fig.tight_layout()
    name = "fig23_tracking_rmse.png"
    fig.savefig(out_dir / name, dpi=110)
    plt.close(fig)
    return name


def write_parameter_figure(result: DynamicExperimentResult, out_dir: Path) -> str:
    """Fig. 24: Phi_hat_r(t) and Q B_c(t) of the FT run against Phi_r."""
    plt = _plt()
    fig, (ax0, ax1) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    for i in range(result.phi_r.shape[0]):
        c = f"C{i % 10}"
        ax0.plot(result.t, result.phi_hat[:, i], color=c, lw=0.8)
        ax0.axhline(result.phi_r[i], color=c, lw=0.6, ls="--")
    ax0.set_ylabel("Phi_hat_r (solid), Phi_r (dashed)")
    err = np.abs(result.phi_hat - result.phi_r)
    ax1.semilogy(result.t, np.maximum(err, 1e-16), lw=0.6)
    tol = np.maximum(0.01 * np.abs(result.phi_r), 1e-4)
    ax1.semilogy(
        result.t,
        np.max(err / tol, axis=1),
        "k",
        lw=1.5,
        label="max_i |error_i| / max(1% |Phi_r,i|, 1e-4)",
    )
    ax1.axhline(1.0, color="k", ls=":", lw=1)
    ax1.set_ylabel("|Phi_hat_r,i - Phi_r,i|")
    ax1.set_xlabel("t (s)")
    ax1.legend(fontsize=7)
    fig.suptitle(
        f"FT estimates of the {result.phi_r.shape[0]} base parameters (cf. Fig. 24)"
    )
    fig.tight_layout()
    name = "fig24_parameters.png"
    fig.savefig(out_dir / name, dpi=110)
    plt.close(fig)
    return name


def write_parameter_rmse_figure(
    results: dict, out_dir: Path, keys=("ft", "na2015", "slotine_li", "ft_full")
) -> str:
    """Fig. 25: the paper's e_RMSE = sum_i sqrt((Phi_hat_i - Phi_i)^2 / n) and the
    ordinary RMSE, over time."""
    plt = _plt()
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(11, 4))
    for k in keys:
        if k in results and results[k].phi_hat is not None:
            r = results[k]
            e = r.phi_hat - r.phi_r
            n = e.shape[1]
            ax0.semilogy(
                r.t, np.abs(e).sum(axis=1) / np.sqrt(n), label=LABELS[k], **_STYLES[k]
            )
            ax1.semilogy(
                r.t, np.sqrt(np.mean(e**2, axis=1)), label=LABELS[k], **_STYLES[k]
            )
    ax0.set_ylabel("paper's e_RMSE")
    ax1.set_ylabel("RMSE of Phi_hat_r")
    for ax in (ax0, ax1):
        ax.set_xlabel("t (s)")
        ax.legend(fontsize=7)
    fig.suptitle("RMSE of the estimated base parameters (cf. Fig. 25)")
    fig.tight_layout()
    name = "fig25_parameter_rmse.png"
    fig.savefig(out_dir / name, dpi=110)
    plt.close(fig)
    return name


def write_robust_term_figure(results: dict, out_dir: Path) -> str | None:
    """Commanded torque of the FT controller with the literal sign term and with
    the boundary layer (chattering)."""
    if "ft" not in results or "ft_sign" not in results:
        return None
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for ax, j in zip(axes, (0, 6), strict=True):
        for k in ("ft_sign", "ft"):
            r = results[k]
            sel = r.t_tau >= r.t_tau[-1] - 0.1
            ax.plot(
                r.t_tau[sel],
                r.tau[sel, j],
                label=(f"{LABELS[k]}: TV {r.metrics['torque_tv_per_s']:.0f} N m/s"),
                **_STYLES[k],
            )
        ax.set_ylabel(f"tau{j + 1} (N m)")
        ax.legend(fontsize=7)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle("Robust term: literal -K2 e_s/||e_s|| vs boundary layer (last 0.1 s)")
    fig.tight_layout()
    name = "robust_term_chattering.png"
    fig.savefig(out_dir / name, dpi=110)
    plt.close(fig)
    return name


def table3_rows(results: dict):
    """Rows (number, name, real, FT, adaptive after [26], Slotine-Li) of Table III."""
    ft = results["ft"]
    adaptive = results.get("na2015")
    sl = results.get("slotine_li")
    rows = []
    for i, name in enumerate(ft.base_names):
        rows.append(
            (
                i + 1,
                name,
                float(ft.phi_r[i]),
                float(ft.phi_hat[-1, i]),
                float(adaptive.phi_hat[-1, i])
                if adaptive is not None
                else float("nan"),
                float(sl.phi_hat[-1, i]) if sl is not None else float("nan"),
            )
        )
    return rows


def write_table3(results: dict, out_dir: Path) -> None:
    """table3.csv and table3.md: every base parameter, like the paper's Table III."""
    import csv

    rows = table3_rows(results)
    header = ["number", "name", "real", "ft", "adaptive_after_26", "slotine_li"]
    with open(out_dir / "table3.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for r in rows:
            w.writerow([r[0], r[1], *(f"{x:.10g}" for x in r[2:])])
    lines = [
        f"# Table III: estimated base parameters at t = "
        f"{results['ft'].config.duration:g} s",
        "",
        "Units: kg, kg m, kg m^2 (combinations mix them). 'Adaptive' is the "
        "estimation-error law after [26]; Slotine-Li is the gradient law.",
        "",
        "| No. | name | real | FT | adaptive (after [26]) | Slotine-Li |",
        "|---:|---|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r[0]} | `{r[1]}` | {r[2]:.6g} | {r[3]:.6g} | {r[4]:.6g} | {r[5]:.6g} |"
        )
    (out_dir / "table3.md").write_text("\n".join(lines) + "\n")
