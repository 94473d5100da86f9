"""A closed-loop payload run: pick-up, swap and release on a simulated arm.

Layer: payload (builds a small Drake diagram; no drakeft.experiments).

The arm is a continuous MultibodyPlant (drakeft.robots) with a body
``payload`` welded to the end-effector frame (the "flange" F here); at the
configured times its spatial inertia is changed in the plant's context
(``RigidBody.SetSpatialInertiaInBodyFrame``): a pick-up, swap or release.
Joint friction is in the plant: viscous as Drake joint damping, Coulomb as the
CoulombFriction block on the actuation path (drakeft.systems.friction, the
dynamic experiment's blocks). The control loop runs at ``time_step`` with a
zero-order hold (the actuation input is fixed between samples, as on
hardware).

What the loop reads (the ``sensors:`` models of the dynamic experiment that
a sampled loop has): q_m = the encoder's count delta floor(q / delta + 1/2)
(EncoderQuantizer's rule), qdot_m = the plant's velocity or the difference of
successive q_m through the first-order low-pass v_k = a v_k-1 + (1 - a) d_k,
a = exp(-h / tau) (VelocityEstimator's rule), and the measured torque = the
held command + bias + sigma w_k with w_k = seeded_normal(seed, k, N)
(GaussianNoiseSource's stream).

Controller: tau = S_r(q_m, qdot_m, qdot_r, qddot_r) (Phi_arm + Phi_p_hat)
+ f(qdot_m) - K s, the Slotine-Li law with the known arm, the current payload
estimate and the known friction f. Estimator: drakeft.payload.estimator.
PayloadEstimator on (q_m, qdot_m, tau_m - f), the torque net of the known
friction (the mean of f at the interval's two samples: the torque is held, the
friction is not). Its acceleration-free regressor is the momentum filter's.

Gains: K empty takes the robot's default-gain rule K1 = 2 omega_b diag M(q_ready)
(drakeft.stability.default_gains) with M that of the arm holding the heaviest
payload of the run (``payload_gains``): the rule scaled by diag M_loaded /
diag M_arm. On Baxter the 2-kg box at 5 cm raises the wrist's M_77 from
5.7e-4 to ~1e-2 kg m^2 (18x); the gains of the bare arm then leave the loaded
wrist at a fraction of the bandwidth the rule gives the others.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import RotationalInertia, SpatialInertia, UnitInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drakeft.dynamics import InertialRegressor
from drakeft.excitation import FourierExcitation
from drakeft.online.natural import pseudo_inertia
from drakeft.payload.config import PayloadSpec
from drakeft.payload.estimator import (
    PayloadEstimator,
    check_payload,
    inertia_matrix,
    payload_from_parameters,
    payload_parameters,
)
from drakeft.payload.motion import PickAndPlace
from drakeft.robots import load_robot
from drakeft.systems.friction import CoulombFriction, set_joint_terms
from drakeft.systems.sensors import STENCILS, derivative_stencil, seeded_normal

__all__ = [
    "DEFAULT_PAYLOAD",
    "PayloadEvent",
    "PayloadRun",
    "PickAndPlace",
    "build_payload_plant",
    "payload_gains",
    "payload_metrics",
    "simulate_payload",
]

#: A payload event (time, mass, com, inertia): the YAML's PayloadSpec.
PayloadEvent = PayloadSpec

#: The issue's default: a 2-kg box (10 x 10 x 10 cm) whose centre is 5 cm off
#: the flange.
DEFAULT_PAYLOAD = PayloadEvent(
    time=0.5, mass=2.0, com=[0.0, 0.0, 0.05],
    inertia=[2.0 * 0.02 / 12] * 3 + [0.0, 0.0, 0.0],
)  # fmt: skip


@dataclasses.dataclass
class PayloadRun:
    """Time series of a run (K samples) and the truth."""

    t: np.ndarray  # (K,)
    phi_hat: np.ndarray  # (K, 10) in the last link's frame
    phi_true: np.ndarray  # (K, 10)
    q: np.ndarray
    q_d: np.ndarray
    min_eigenvalue: np.ndarray  # (K,) of the estimate's pseudo-inertia
    raw_min_eigenvalue: np.ndarray  # (K,) of the FT estimate before projection
    X_BF: tuple
    events: list
    tau: np.ndarray = None  # (K, N) commanded
    K: np.ndarray = None  # (N,) the damping gains used
    diverged: dict | None = None
    #: loop times (s) at which the estimator detected a payload change
    change_times: list = dataclasses.field(default_factory=list)

    def vendor(self, k: int = -1):
        """(mass, com_F, I_c_F) of the estimate at sample k."""
        return payload_from_parameters(self.phi_hat[k], self.X_BF)


def build_payload_plant(robot, viscous=None):
    """(model, plant (finalized), payload body, instance): the arm with the
    massless ``payload`` body welded to its end-effector frame and the viscous
    friction as joint damping."""
    model = load_robot(robot)
    plant = MultibodyPlant(0.0)
    instance = model.add_to(plant)
    F = plant.GetFrameByName(model.end_effector, instance)
    body = plant.AddRigidBody(
        "payload", instance, SpatialInertia(0.0, np.zeros(3), UnitInertia(0, 0, 0))
    )
    plant.WeldFrames(F, body.body_frame(), RigidTransform())
    if viscous is not None and np.any(np.asarray(viscous, float) > 0):
        set_joint_terms(plant, model.joint_names, viscous=list(viscous))
    plant.Finalize()
    return model, plant, body, instance


def _build(robot):
    model, plant, body, _ = build_payload_plant(robot)
    return model, plant, body


def _spatial(e) -> SpatialInertia:
    if e.mass > 0:
        ixx, iyy, izz, ixy, ixz, iyz = (float(x) for x in e.inertia)
        return SpatialInertia.MakeFromCentralInertia(
            e.mass, np.asarray(e.com, float),
            RotationalInertia(ixx, iyy, izz, ixy, ixz, iyz),
        )  # fmt: skip
    return SpatialInertia(0.0, np.zeros(3), UnitInertia(0, 0, 0))


def payload_gains(model, plant, body, events, time_step: float) -> np.ndarray:
    """The default-gain rule's K1 for the arm holding the heaviest payload of
    ``events``: model.default_gains(h).K1 x diag M_loaded(q_ready) / diag
    M_arm(q_ready) (K1 = 2 omega_b diag M(q_ready), so this is the rule
    evaluated on the loaded arm)."""
    K = np.asarray(model.default_gains(time_step).K1, float)
    heavy = max(events, key=lambda e: e.mass, default=None)
    if heavy is None or not heavy.mass > 0:
        return K
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, model.q_ready)
    M0 = np.diag(plant.CalcMassMatrix(ctx)).copy()
    body.SetSpatialInertiaInBodyFrame(ctx, _spatial(heavy))
    M1 = np.diag(plant.CalcMassMatrix(ctx))
    return K * M1 / M0


def simulate_payload(
    robot="panda",
    events=None,
    *,
    duration: float = 3.0,
    time_step: float = 1e-3,
    law: str = "finite_time",
    torque_noise=0.0,
    torque_bias=0.0,
    encoder_resolution=0.0,
    velocity="true",
    velocity_time_constant: float = 0.0,
    velocity_window: float = 0.005,
    velocity_degree: int = 1,
    seed: int = 0,
    K=None,
    lambda_: float = 5.0,
    estimator_options=None,
    accuracy: float = 1e-6,
    use_estimate: bool | str = True,
    viscous=None,
    coulomb=None,
    coulomb_velocity: float = 0.05,
    trajectory=None,
    gain_rule: str = "loaded",
    controller_filter: float = 0.0,
) -> PayloadRun:
    """Runs the loop (see the module docstring); returns the samples.

    robot: a name, a RobotConfig or a RobotConfig file. trajectory: an object
    with ``evaluate(t) -> (q_d, qdot_d, qddot_d)``; default the robot's
    shipped excitation. velocity: "true" (the plant's), "difference", or a
    lag-free stencil ("central", "savitzky_golay" over ``velocity_window``
    s with ``velocity_degree``) for the estimator, which then reads q, qdot and
    the torque m = velocity_window / (2 h) samples late while the controller
    reads the "difference" estimate (the dynamic experiment's rule).
    K None: the default-gain rule, with the heaviest payload (``gain_rule``
    "loaded", the default) or on the bare arm ("arm"). A run whose tracking
    error exceeds pi rad or whose state is not finite stops there
    (``diverged``)."""
    events = [DEFAULT_PAYLOAD] if events is None else list(events)
    for k, e in enumerate(events):
        check_payload(e.mass, e.com, e.inertia, where=f"payloads[{k}]")
        if not (0.0 <= e.time < duration):
            raise ValueError(
                f"payloads[{k}]: time {e.time} s is outside the run [0, {duration})"
            )
    model, plant, body, instance = build_payload_plant(robot, viscous)
    regressor = InertialRegressor(plant)
    n = regressor.num_joints
    if trajectory is None:
        if model.excitation_file is None:
            raise ValueError(f"robot {model.name} has no shipped excitation")
        trajectory = FourierExcitation.load(model.excitation_file)
    plant_ctx0 = plant.CreateDefaultContext()
    phi_arm = regressor.parameters(plant_ctx0)
    B = plant.GetBodyByName(regressor.link_names[-1])
    X = plant.CalcRelativeTransform(plant_ctx0, B.body_frame(), body.body_frame())
    X_BF = (X.rotation().matrix(), X.translation())
    order = sorted(range(len(events)), key=lambda k: events[k].time)
    events = [events[k] for k in order]
    truth = [
        payload_parameters(e.mass, e.com, inertia_matrix(e.inertia), X_BF)
        for e in events
    ]
    fv = np.zeros(n) if viscous is None else np.asarray(viscous, float) * np.ones(n)
    fc = np.zeros(n) if coulomb is None else np.asarray(coulomb, float) * np.ones(n)
    vs = float(coulomb_velocity)

    builder = DiagramBuilder()
    builder.AddSystem(plant)
    if np.any(fc > 0):
        cf = builder.AddSystem(CoulombFriction(fc, vs))
        builder.Connect(
            cf.get_output_port_actuation(), plant.get_actuation_input_port()
        )
        builder.Connect(
            plant.get_state_output_port(), cf.get_input_port_estimated_state()
        )
        builder.ExportInput(cf.get_input_port_actuation(), "actuation")
    else:
        builder.ExportInput(plant.get_actuation_input_port(), "actuation")
    diagram = builder.Build()
    sim = Simulator(diagram)
    root = sim.get_mutable_context()
    ctx = plant.GetMyMutableContextFromRoot(root)
    sim.get_mutable_integrator().set_target_accuracy(accuracy)
    q0, v0, _ = trajectory.evaluate(0.0)
    plant.SetPositions(ctx, q0)
    plant.SetVelocities(ctx, v0)
    if K is None:
        Kv = (
            payload_gains(model, plant, body, events, time_step)
            if gain_rule == "loaded"
            else np.asarray(model.default_gains(time_step).K1, float)
        )
    else:
        Kv = np.asarray(K, float) * np.ones(n)
    est = PayloadEstimator(
        regressor, phi_arm, time_step=time_step, law=law, flange=X_BF,
        **(estimator_options or {}),
    )  # fmt: skip
    res = np.asarray(encoder_resolution, float) * np.ones(n)
    inv_res = np.where(res > 0, 1.0 / np.where(res > 0, res, 1.0), 0.0)
    sigma = np.asarray(torque_noise, float) * np.ones(n)
    bias = np.asarray(torque_bias, float) * np.ones(n)
    a = (
        math.exp(-time_step / velocity_time_constant)
        if velocity_time_constant > 0
        else 0.0
    )
    stencil = velocity in STENCILS
    difference = velocity == "difference" or stencil
    if stencil:
        m = int(round(velocity_window / (2.0 * time_step)))
        weights = derivative_stencil(velocity, m, velocity_degree) / time_step
        window_q, window_tau = deque(maxlen=2 * m + 1), deque(maxlen=2 * m + 1)
        f_prev_c = None

    def friction(v):
        return fv * v + fc * np.tanh(v / vs)

    steps = int(round(duration / time_step))
    phi_ctrl = np.zeros(10)
    a_ctrl = math.exp(-time_step / controller_filter) if controller_filter > 0 else 0.0
    out_t, out_phi, out_true, out_q, out_qd, out_lam, out_raw, out_tau = (
        [] for _ in range(8)
    )
    tau_prev = np.zeros(n)
    f_prev = None
    q_m_prev, v_m = None, None
    actuation = diagram.get_input_port(0)
    phi_true = np.zeros(10)
    next_event = 0
    diverged = None
    change_times = []
    for k in range(steps + 1):
        t = k * time_step
        if k:
            sim.AdvanceTo(t)
        while next_event < len(events) and events[next_event].time <= t + 1e-12:
            phi_true = truth[next_event]
            body.SetSpatialInertiaInBodyFrame(ctx, _spatial(events[next_event]))
            next_event += 1
        q, v = plant.GetPositions(ctx), plant.GetVelocities(ctx)
        q_m = np.where(res > 0, res * np.floor(q * inv_res + 0.5), q)
        if difference:
            d = v if q_m_prev is None else (q_m - q_m_prev) / time_step
            v_m = d if v_m is None else a * v_m + (1.0 - a) * d
        else:
            v_m = v
        q_m_prev = q_m
        f_now = friction(v_m)
        tau_meas = tau_prev + bias
        if np.any(sigma > 0):
            tau_meas = tau_meas + sigma * seeded_normal(seed, k, n)
        if stencil:
            window_q.append(q_m)
            window_tau.append(tau_meas)
            if len(window_q) == 2 * m + 1:
                v_c = weights @ np.array(window_q)
                f_c = friction(v_c)
                f_held = f_c if f_prev_c is None else 0.5 * (f_c + f_prev_c)
                f_prev_c = f_c
                phi_hat = est.update(window_q[m], v_c, window_tau[m] - f_held)
            else:
                phi_hat = est.estimate()
        else:
            f_held = f_now if f_prev is None else 0.5 * (f_now + f_prev)
            f_prev = f_now
            phi_hat = est.update(q_m, v_m, tau_meas - f_held)
        if len(est.changes) > len(change_times):
            change_times.append(t)
        q_d, v_d, a_d = trajectory.evaluate(t)
        if not (np.all(np.isfinite(q)) and np.max(np.abs(q - q_d)) <= math.pi):
            diverged = {
                "time": t,
                "reason": "tracking error above pi rad or not finite",
            }
            break
        v_r = v_d - lambda_ * (q_m - q_d)
        a_r = a_d - lambda_ * (v_m - v_d)
        S = regressor.slotine_li(q_m, v_m, v_r, a_r)
        phi = phi_arm.copy()
        if use_estimate == "truth":  # the oracle, for comparisons
            phi[10 * (n - 1) :] += phi_true
        elif use_estimate == "true_inertia":  # estimated m, c; true I_c
            phi[10 * (n - 1) :] += _with_inertia_of(phi_hat, phi_true)
        elif use_estimate:
            if controller_filter > 0:
                phi_ctrl += (1.0 - a_ctrl) * (phi_hat - phi_ctrl)
                phi[10 * (n - 1) :] += phi_ctrl
            else:
                phi[10 * (n - 1) :] += phi_hat
        tau = S @ phi + f_now - Kv * (v_m - v_r)
        actuation.FixValue(root, tau)
        tau_prev = tau
        out_t.append(t)
        out_phi.append(phi_hat.copy())
        out_true.append(phi_true.copy())
        out_q.append(q)
        out_qd.append(q_d)
        out_tau.append(tau)
        out_lam.append(np.linalg.eigvalsh(pseudo_inertia(phi_hat))[0])
        out_raw.append(np.linalg.eigvalsh(pseudo_inertia(est.raw_estimate()))[0])
    return PayloadRun(
        np.array(out_t), np.array(out_phi), np.array(out_true), np.array(out_q),
        np.array(out_qd), np.array(out_lam), np.array(out_raw), X_BF, events,
        np.array(out_tau), Kv, diverged, change_times,
    )  # fmt: skip


def _with_inertia_of(phi, phi_true) -> np.ndarray:
    """phi's mass and first moment with phi_true's inertia about the centre
    of mass (the diagnostic oracle ``use_estimate="true_inertia"``)."""
    out = np.array(phi, float)
    m, h = float(out[0]), out[1:4]
    mt, ht = float(phi_true[0]), phi_true[1:4]
    pa = lambda m, h: (float(h @ h) * np.eye(3) - np.outer(h, h)) / m  # noqa: E731
    I_t = np.zeros((3, 3))
    if mt > 0:
        P = pseudo_inertia(phi_true)
        I_t = np.trace(P[:3, :3]) * np.eye(3) - P[:3, :3] - pa(mt, ht)
    I_o = I_t + (pa(m, h) if m > 0 else 0.0)
    out[4:] = I_o[[0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2]]
    return out


def payload_metrics(run: PayloadRun, settle_window: float = 0.0) -> list[dict]:
    """Per event: final mass relative error, final com error (m), the relative
    (Frobenius) error of the 3 x 3 inertia about the centre of mass, and the
    times (s after the event) from which mass is within 2 % and the com within
    5 mm until the next event (None if never). A release (mass 0) is scored on
    the absolute mass (kg) with the same 0.02 bound, and has no com."""
    out = []
    times = [e.time for e in run.events] + [run.t[-1] + 1.0]
    for k, e in enumerate(run.events):
        sel = (run.t >= e.time) & (run.t < times[k + 1])
        idx = np.flatnonzero(sel)
        if idx.size == 0:
            continue
        mass_err, com_err = [], []
        for i in idx:
            m, c, _ = payload_from_parameters(run.phi_hat[i], run.X_BF)
            mass_err.append(abs(m - e.mass) / e.mass if e.mass > 0 else abs(m))
            com_err.append(
                float(np.linalg.norm(c - np.asarray(e.com))) if e.mass > 0 else 0.0
            )
        mass_err, com_err = np.array(mass_err), np.array(com_err)
        com_err = np.where(np.isfinite(com_err), com_err, np.inf)
        inertia_err = None
        if e.mass > 0:
            _, _, I_hat = run.vendor(idx[-1])
            I_true = inertia_matrix(e.inertia)
            norm = np.linalg.norm(I_true)
            if norm > 0 and np.all(np.isfinite(I_hat)):
                inertia_err = float(np.linalg.norm(I_hat - I_true) / norm)
        out.append(
            {
                "time": e.time,
                "mass": e.mass,
                "final_mass_rel_error": float(mass_err[-1]),
                "final_com_error_m": float(com_err[-1]),
                "final_inertia_rel_error": inertia_err,
                "time_to_mass_2pct_s": _settle(run.t[idx] - e.time, mass_err, 0.02),
                "time_to_com_5mm_s": _settle(run.t[idx] - e.time, com_err, 0.005),
            }
        )
    return out


def _settle(t, err, bound):
    """The first t from which err <= bound to the end (None if never)."""
    bad = np.flatnonzero(~(err <= bound))
    if bad.size == 0:
        return 0.0
    if bad[-1] == err.size - 1:
        return None
    return float(t[bad[-1] + 1])
