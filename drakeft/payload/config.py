"""``experiment: payload``: its YAML schema (dataclasses) and ``validate``.

A run of the payload experiment (issue 23, item 1)::

    experiment: payload
    robot: panda                      # a name, a URDF, or an identified_robot.yaml
    duration: 6.0
    payloads:                         # each holds from its time on; mass 0: release
      - {time: 0.5, mass: 2.0, com: [0.0, 0.0, 0.05],
         inertia: [0.00333, 0.00333, 0.00333, 0.0, 0.0, 0.0]}
    estimator: !PayloadFiniteTime {law: finite_time, forgetting: 8.0}
    sensors: {encoder_resolution: 4.79e-5, velocity: difference,
              torque_noise_sigma: 0.05}
    friction: {viscous: [...], coulomb: [...]}

``payloads[k]``: ``mass`` (kg) >= 0, ``com`` (m, flange frame = the robot's
end-effector frame), ``inertia`` [ixx, iyy, izz, ixy, ixz, iyz] (kg m^2, about
the centre of mass, flange axes) in the physical set (principal moments >= 0,
triangle inequalities); mass 0 needs inertia 0 (a release). Times strictly
increasing, in [0, duration).

``sensors:`` is the dynamic experiment's block (drakeft.systems.sensors.
SensorsConfig) with what this loop models: encoder_resolution, velocity
(true, "difference" with velocity_time_constant, or the estimator's lag-free
"central" / "savitzky_golay" over velocity_window, velocity_degree, the
estimator then reading q, qdot and the torque at the window's centre),
torque_noise_sigma, torque_bias, seed; delay_steps and jitter_steps other
than 0 are an error here. ``friction:`` has the dynamic experiment's fields
(viscous, coulomb, coulomb_velocity): in the plant (joint damping, the
CoulombFriction block) and, as the arm's known part, in the controller and on
the estimator's measured side. Unset Coulomb friction takes the robot config's
``coulomb_friction`` (an identified_robot.yaml's).

Layer: payload (plain dataclasses; imports drakeft.robots, drakeft.schema and
drakeft.systems.sensors' config).
"""

import dataclasses
import math
from dataclasses import field

from drakeft.payload.estimator import check_payload
from drakeft.robots import RobotConfig, load_robot
from drakeft.schema import FieldError, choice, gains, integer, nonnegative, positive
from drakeft.systems.sensors import STENCILS, VELOCITY_SOURCES, SensorsConfig

__all__ = [
    "PAYLOAD_LAWS",
    "TRAJECTORIES",
    "DEFAULT_PAYLOADS",
    "PayloadExperimentConfig",
    "PayloadFiniteTime",
    "NoPayloadEstimator",
    "PayloadEstimatorConfig",
    "PayloadFriction",
    "PayloadSpec",
    "validate",
]

#: Values of PayloadExperimentConfig.trajectory.
TRAJECTORIES = ("excitation", "pick_and_place")
#: Values of PayloadFiniteTime.law.
PAYLOAD_LAWS = ("finite_time", "natural")
#: the natural law's step rules (drakeft.payload.estimator.NATURAL_STEPS)
NATURAL_STEP_RULES = ("steepest", "fixed")
_BOX_I = 2.0 * (0.1**2 + 0.1**2) / 12.0  # 2-kg, 10-cm cube about its centre


@dataclasses.dataclass
class PayloadSpec:
    """From ``time`` (s) on, the held payload (mass kg, com m in the flange
    frame, inertia [ixx, iyy, izz, ixy, ixz, iyz] kg m^2 about the centre of
    mass). mass 0 (and inertia 0) is a release."""

    time: float = 0.0
    mass: float = 0.0
    com: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    inertia: list[float] = field(default_factory=lambda: [0.0] * 6)


def _default_payloads() -> list[PayloadSpec]:
    return [
        PayloadSpec(0.5, 2.0, [0.0, 0.0, 0.05], [_BOX_I] * 3 + [0.0] * 3),
        PayloadSpec(3.0, 1.0, [0.03, -0.02, 0.08], [0.002, 0.003, 0.004, 0, 0, 0]),
        PayloadSpec(5.5, 0.0, [0.0, 0.0, 0.0], [0.0] * 6),
    ]


#: The issue's default: pick-up of a 2-kg box (10 cm cube) whose centre is
#: 5 cm off the flange at 0.5 s, a swap for a 1-kg payload at 3 s, a release
#: at 5.5 s (the default duration is 7 s).
DEFAULT_PAYLOADS = _default_payloads()


@dataclasses.dataclass
class PayloadFiniteTime:
    """The payload estimator (drakeft.payload.estimator.PayloadEstimator).

    Attributes:
        law: "finite_time" (the FT law with forgetting on the end link's 10
            columns; with ``consistent`` projected on the pseudo-inertia cone)
            or "natural" (the natural law's exponential step on the payload's
            pseudo-inertia, driven by the FT information U phi - b; P stays
            positive definite at every step).
        forgetting: delta (1/s) > 0 of the FT information. Default 6: the
            change detection (``change_threshold``) forgets a swapped payload,
            so delta only has to follow the excitation; with the shipped
            sensors (docs/payload.md) mass within 2 % 0.08-0.23 s and the
            centre of mass within 5 mm 0.16-0.41 s after a pick-up or swap
            (delta 12: Panda's swap reached 5 mm only 2.5 s after, the
            estimate's short memory losing the centre of mass's height on
            parts of the excitation; delta 4 tracked worse on Baxter).
        time_constant: l (s) of the momentum filter, >= 2 time_step. Default
            0.1: velocity errors enter the filtered regressor as M dv / l.
        initial_information: eta > 0 of Q0 = eta 1.
        consistent: (finite_time) project on the pseudo-inertia cone.
        adaptation_gain: (natural, ``natural_step: fixed``) gamma > 0, the
            step c = h / gamma.
        natural_step: (natural) "steepest" (default): the step length that
            minimizes the cost along the natural direction, capped at a
            factor e^0.1 on any eigenvalue of P, two steps per sample
            (``adaptation_gain`` is not used); "fixed": c = h / gamma
            (drakeft.payload.estimator.PayloadEstimator, docs/payload.md).
        prior_radius: r (m) >= 0, (finite_time) the payload lies within r of
            its centre of mass; its inertia about the centre of mass gets the
            prior of drakeft.payload.estimator.inertia_prior (the uniform cube
            inscribed in that ball, 100 % standard deviation), weighed
            against the FT information by the fit's own residual variance.
            0: no prior. Default 0.1 (a payload within a 20-cm ball about its
            centre of mass; the shipped payloads' farthest points are 8.7
            and ~11 cm off): it bounds the transient inertia, and the
            tracking after a pick-up (docs/payload.md).
        change_threshold: kappa >= 0, (finite_time) detect a payload change
            when the residual of 5 successive samples against the current
            estimate exceeds kappa times the fit's residual RMS; then restart
            the momentum filter and discount the FT information by 1e-3
            (drakeft.payload.estimator.PayloadEstimator). 0: off. Default
            4: with the shipped sensors, in the four acceptance runs
            (benchmarks/payload_table.py), exactly one detection per pick-up,
            swap and release, 10-16 ms after it (the estimator reads 10 ms
            late), none between.
    """

    law: str = "finite_time"
    forgetting: float = 6.0
    time_constant: float = 0.1
    initial_information: float = 1e-3
    consistent: bool = True
    adaptation_gain: float = 1.0
    natural_step: str = "steepest"
    prior_radius: float = 0.1
    change_threshold: float = 4.0


@dataclasses.dataclass
class NoPayloadEstimator:
    """``estimator: !NoPayloadEstimator {}``: no payload estimation; the
    controller uses the known arm only (the comparison run: what the payload
    does to tracking when nothing estimates it)."""


#: The ``estimator:`` of the payload experiment (a tagged union; untagged is
#: PayloadFiniteTime).
PayloadEstimatorConfig = PayloadFiniteTime | NoPayloadEstimator


@dataclasses.dataclass
class PayloadFriction:
    """Joint friction: the fields of the dynamic experiment's ``friction:``
    (drakeft.experiments.dynamic.FrictionConfig), in the plant and in the
    known arm model."""

    viscous: list[float] = field(default_factory=list)
    coulomb: list[float] = field(default_factory=list)
    coulomb_velocity: float = 0.05


def _panda() -> RobotConfig:
    return RobotConfig(name="panda")


@dataclasses.dataclass
class PayloadExperimentConfig:
    """Settings of ``experiment: payload``.

    Attributes:
        robot: the arm (a registered name, a URDF, an identified_robot.yaml,
            or a RobotConfig mapping); its model is the known arm.
        payloads: the events (PayloadSpec), default DEFAULT_PAYLOADS.
        estimator: PayloadFiniteTime (``!PayloadFiniteTime {law: ...}``) or
            NoPayloadEstimator.
        sensors: SensorsConfig (see the module docstring for what is modelled).
        friction: PayloadFriction.
        duration: simulated time (s).
        time_step: control and estimation period h (s).
        lambda_: lambda of the Slotine-Li sliding variable (1/s).
        K: damping gains (N m s/rad), N values; empty: the robot's default-gain
            rule (K1 = 2 omega_b diag M(q_ready)) evaluated with the heaviest
            payload of ``payloads`` held (the chosen value is printed).
        excitation_file: the Fourier excitation YAML; "" = the robot's shipped
            one (diagrams/excitations/NAME.yaml, Baxter's the paper's).
        trajectory: "excitation" (the Fourier excitation) or "pick_and_place"
            (drakeft.payload.motion.PickAndPlace from the excitation's start
            pose: minimum-jerk moves to a place pose and back, ~2 s a cycle,
            at rest for 0.3 s around every payload event, as a grasp needs).
        accuracy: target accuracy of the plant's integrator.
        tracking_window: the tracking RMSE after re-convergence is measured
            from ``tracking_window`` s after each event to the next (s, > 0).
    """

    robot: RobotConfig = field(default_factory=_panda)
    payloads: list[PayloadSpec] = field(default_factory=_default_payloads)
    estimator: PayloadEstimatorConfig = field(default_factory=PayloadFiniteTime)
    sensors: SensorsConfig = field(default_factory=SensorsConfig)
    friction: PayloadFriction = field(default_factory=PayloadFriction)
    duration: float = 7.0
    time_step: float = 1e-3
    lambda_: float = 5.0
    K: list[float] = field(default_factory=list)
    excitation_file: str = ""
    trajectory: str = "excitation"
    accuracy: float = 1e-6
    tracking_window: float = 1.0


def _check_excitation(path: str, n: int) -> None:
    from drakeft.excitation import FourierExcitation

    try:
        excitation = FourierExcitation.load(path)
    except Exception as e:  # noqa: BLE001 - any unreadable file is bad input
        text = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise FieldError(
            "excitation_file", "a Fourier excitation YAML", found=text
        ) from None
    if excitation.a.shape[0] != n:
        raise FieldError(
            "excitation_file", f"an excitation of {n} joints (the robot's)",
            found=f"{excitation.a.shape[0]} joints in {path}",
        )  # fmt: skip


def validate(config: PayloadExperimentConfig, num_joints: int | None = None) -> None:
    """Every value of ``config``; FieldError (one line naming the field). The
    per-joint lengths are checked against ``num_joints``, default the robot's
    (loading it: a bad robot is drakeft.robots' RobotError)."""
    if num_joints is None:
        model = load_robot(config.robot)
        num_joints = model.num_joints
        if not config.excitation_file and model.excitation_file is None:
            raise FieldError(
                "excitation_file",
                f"a Fourier excitation YAML (robot {model.name} has no shipped "
                "one; drakeft design-excitation --robot ... writes one)",
                "",
            )
        if config.excitation_file:
            _check_excitation(config.excitation_file, num_joints)
    duration = positive("duration", config.duration)
    h = positive("time_step", config.time_step)
    positive("lambda_", config.lambda_)
    positive("accuracy", config.accuracy)
    positive("tracking_window", config.tracking_window)
    choice("trajectory", config.trajectory, TRAJECTORIES)
    if not config.payloads:
        raise FieldError("payloads", "at least one payload event", [])
    previous = -math.inf
    for k, p in enumerate(config.payloads):
        where = f"payloads[{k}]"
        t = nonnegative(f"{where}.time", p.time)
        if not t < duration:
            raise FieldError(
                f"{where}.time", f"a time in the run [0, {duration:g}) s", p.time
            )
        if not t > previous:
            raise FieldError(
                f"{where}.time", f"a time after payloads[{k - 1}]'s", p.time
            )
        previous = t
        try:
            check_payload(p.mass, p.com, p.inertia, where=where)
        except ValueError as e:
            text = str(e).splitlines()[0]
            error = FieldError(where, "a physical payload")
            error.message = text.split(": ", 1)[1] if ": " in text else text
            error.args = (text,)
            raise error from None
    e = config.estimator
    if isinstance(e, NoPayloadEstimator):
        e = PayloadFiniteTime()
    choice("estimator.law", e.law, PAYLOAD_LAWS)
    positive("estimator.forgetting", e.forgetting)
    positive("estimator.initial_information", e.initial_information)
    positive("estimator.adaptation_gain", e.adaptation_gain)
    choice("estimator.natural_step", e.natural_step, NATURAL_STEP_RULES)
    nonnegative("estimator.prior_radius", e.prior_radius)
    nonnegative("estimator.change_threshold", e.change_threshold)
    tc = positive("estimator.time_constant", e.time_constant)
    if tc < 2 * h * (1 - 1e-9):
        raise FieldError(
            "estimator.time_constant", f"a time constant >= 2 time_step = {2 * h:g} s",
            e.time_constant,
        )  # fmt: skip
    s = config.sensors
    if s.velocity not in VELOCITY_SOURCES:
        raise FieldError(
            "sensors.velocity", f"one of {list(VELOCITY_SOURCES)}", s.velocity
        )
    if s.velocity in STENCILS:
        try:
            s.half_window(h)
        except ValueError as err:
            error = FieldError("sensors.velocity_window", "valid")
            error.message = str(err).split(" = ", 1)[-1]
            error.args = (str(err),)
            raise error from None
        integer("sensors.velocity_degree", s.velocity_degree, low=1,
                high=2 * s.half_window(h) + 1)  # fmt: skip
    nonnegative("sensors.velocity_time_constant", s.velocity_time_constant)
    integer("sensors.delay_steps", s.delay_steps, low=0, high=1)
    integer("sensors.jitter_steps", s.jitter_steps, low=0, high=1)
    integer("sensors.seed", s.seed, low=0)
    f = config.friction
    positive("friction.coulomb_velocity", f.coulomb_velocity)
    n = num_joints
    gains("K", config.K, n)
    gains("friction.viscous", f.viscous, n, strict=False)
    gains("friction.coulomb", f.coulomb, n, strict=False)
    for name in ("encoder_resolution", "torque_noise_sigma", "torque_bias"):
        value = getattr(s, name)
        if isinstance(value, list):
            gains(f"sensors.{name}", value, n, low=None)
        if name != "torque_bias":
            vals = value if isinstance(value, list) else [value]
            for i, x in enumerate(vals):
                nonnegative(f"sensors.{name}[{i}]", x)
