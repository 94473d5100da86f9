"""The controller configs of the dynamic experiment (``controller:``), a tagged union.

Each choice is its own dataclass with its own gains and one default per gain;
the YAML names it with a tag (``controller: !Pid {kp: [...]}``). The strings of
the first layout are shorthands of these (drakeft.experiments.dynamic.shorthands).

Layer: builders (plain dataclasses).
"""

import dataclasses
from dataclasses import field

from drakeft.online.controllers.composite import (
    COMPOSITE_INITIAL_GAIN,
    COMPOSITE_PREDICTION_WEIGHT,
)

__all__ = [
    "COMPOSITE_REGRESSORS",
    "DISCRETIZATIONS",
    "LEAKAGES",
    "NOMINAL_INERTIAS",
    "PAPER_ADAPTATION_GAIN",
    "PAPER_K1",
    "PAPER_K2",
    "ROBUST_TERMS",
    "AdaptiveFiniteTime",
    "Composite",
    "ControllerConfig",
    "NATURAL_STEPS",
    "Na2015",
    "NaturalAdaptive",
    "Pid",
    "SlotineLi",
]

#: The paper's K1, K2 and Gamma_d (Section V-B; N m s/rad, N m, 1): Baxter's
#: defaults.
PAPER_K1 = (320.0, 185.0, 40.0, 42.0, 5.0, 10.0, 0.38)
PAPER_K2 = (26.0, 19.0, 3.0, 5.0, 0.4, 0.75, 0.03)
PAPER_ADAPTATION_GAIN = 20.0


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
            parameters are; Phi_hat(0) = 0 still) or "prior" (M(q; Phi_hat(0))
            with the config's ``prior``, e.g. an identified robot). Only read
            by "sample_rate_aware".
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
    estimator's information [vec U_c; B_c]. With declared friction or
    armature that information is on the estimator model's [Phi_r; theta_f],
    and the law runs on those parameters (tracking regressor
    [S_r, Y_f(qdot_r, qddot_r)], feedforward (27) + (27f)).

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
        forgetting: lambda_0 of the bounded-gain forgetting (1/s). None
            (left out): chosen (drakeft.experiments.dynamic.composite_settings):
            5 with exact measurements, the estimator rule's forgetting with
            noisy ones.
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
        filter_time_constant: l of the filtered regressor (s), >= 2
            time_step. None (left out): chosen: 0.02 s with exact
            measurements, the estimator rule's 1/omega_rms with noisy ones.
        compensate_joint_terms: with declared friction or armature, adapt
            the estimator model's parameters [Phi_r; theta_f] (tracking
            regressor [S_r, Y_f(qdot_r, qddot_r)], feedforward (27) + (27f)
            with the controller's own theta_hat_f, prediction-error samples of
            the model's own regressor); false: the inertial law alone, the
            joint terms left uncompensated.
    """

    forgetting: float | None = None
    initial_gain: float = COMPOSITE_INITIAL_GAIN
    max_trace: float | None = None
    prediction_weight: float = COMPOSITE_PREDICTION_WEIGHT
    regressor: str = "filtered"
    filter_time_constant: float | None = None
    compensate_joint_terms: bool = True


@dataclasses.dataclass
class NaturalAdaptive:
    """Slotine-Li control with the natural adaptive law on the links'
    pseudo-inertias (Lee, Kwon and Park 2018; docs/natural.md): every estimate
    physically consistent. It is its own estimator (``estimator: none``; an
    estimator, if given, runs beside it and is logged, not read). K is the
    experiment's ``K1``, lambda its ``lambda_``, the period its ``time_step``.

    Attributes:
        adaptation_gain: gamma > 0 (the step is h / gamma; smaller adapts
            faster): 0.005, the best base-parameter error of a sweep on
            Baxter (10 s, noise-free, default guess, K1 the paper's, h =
            0.5 ms): gamma = 2e-4 diverged; 5e-4, 1e-3, 2e-3, 5e-3, 0.02,
            0.2 ended at 0.059, 0.056, 0.048, 0.027, 0.040, 0.070
            (docs/natural.md).
        step: "exponential" (P+ = P^1/2 expm(-(h/gamma) P^1/2 B P^1/2) P^1/2,
            default) or "mirror" (P+^-1 = P^-1 + (h/gamma) B, with the
            exponential step where that is not positive definite).
        max_log_step: the largest |log| of a pseudo-inertia eigenvalue change
            in one step (a floating-point guard, never reached so far): 10.
        initial_mass, initial_radius: the initial guess without ``prior:``
            (the documented default): every link a uniform solid sphere of
            this mass (kg) and radius (m) at its body origin. With ``prior:``
            the prior robot's standard parameters are the guess (each link
            must be physically consistent).
    """

    adaptation_gain: float = 0.005
    step: str = "exponential"
    max_log_step: float = 10.0
    initial_mass: float = 1.0
    initial_radius: float = 0.1


#: Steps of NaturalAdaptive.step.
NATURAL_STEPS = ("exponential", "mirror")

#: Robust terms and leakage discretizations of AdaptiveFiniteTime.
ROBUST_TERMS = ("boundary_layer", "sign", "none")
LEAKAGES = ("implicit", "explicit")
#: Sampled laws of the FT controller (AdaptiveFiniteTime.discretization).
DISCRETIZATIONS = ("explicit", "sample_rate_aware")
#: Inertia models of "sample_rate_aware" (AdaptiveFiniteTime.nominal_inertia).
NOMINAL_INERTIAS = ("none", "urdf", "prior")
#: Measurement models of Composite.regressor.
COMPOSITE_REGRESSORS = ("filtered", "acceleration")

ControllerConfig = (
    AdaptiveFiniteTime | SlotineLi | Na2015 | Pid | Composite | NaturalAdaptive
)
