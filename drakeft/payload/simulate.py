"""A closed-loop payload run: pick-up, swap and release on a simulated arm.

Layer: builders. The arm is a continuous MultibodyPlant (drakeft.robots) with a
body ``payload`` welded to the end-effector frame (the "flange" F here); at
the configured times its spatial inertia is changed in the plant's context
(``RigidBody.SetSpatialInertiaInBodyFrame``), a pick-up, swap or release. The
control loop runs at ``time_step`` with a zero-order hold (the plant's
actuation input is fixed between samples, as on hardware): the Slotine-Li
controller tau = S_r (Phi_arm + Phi_p_hat) - K s uses the known arm and the
current payload estimate, and the PayloadEstimator sees the measured torque
(with optional Gaussian noise) and q, qdot (optionally quantized like an
encoder, with qdot from the quantized q by a first difference).

Not yet here (issue 23): joint friction in the plant, the sensors and filters
of drakeft.systems (the real-signals diagram), and the ``experiment: payload``
YAML and its metrics.json.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import SpatialInertia, UnitInertia
from pydrake.systems.analysis import Simulator

from drakeft.dynamics import InertialRegressor
from drakeft.excitation import FourierExcitation
from drakeft.online.natural import pseudo_inertia
from drakeft.payload.estimator import (
    PayloadEstimator,
    check_payload,
    inertia_matrix,
    payload_from_parameters,
    payload_parameters,
)
from drakeft.robots import load_robot

__all__ = [
    "DEFAULT_PAYLOAD",
    "PayloadEvent",
    "PayloadRun",
    "payload_metrics",
    "simulate_payload",
]


@dataclasses.dataclass
class PayloadEvent:
    """From ``time`` (s) on, the payload is (mass kg, com m in F, inertia
    [ixx, iyy, izz, ixy, ixz, iyz] kg m^2 about the centre of mass in F)."""

    time: float
    mass: float
    com: list
    inertia: list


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

    def vendor(self, k: int = -1):
        """(mass, com_F, I_c_F) of the estimate at sample k."""
        return payload_from_parameters(self.phi_hat[k], self.X_BF)


def _build(robot):
    model = load_robot(robot)
    plant = MultibodyPlant(0.0)
    instance = model.add_to(plant)
    F = plant.GetFrameByName(model.end_effector, instance)
    body = plant.AddRigidBody(
        "payload", instance, SpatialInertia(0.0, np.zeros(3), UnitInertia(0, 0, 0))
    )
    plant.WeldFrames(F, body.body_frame(), RigidTransform())
    plant.Finalize()
    return model, plant, body


def simulate_payload(
    robot: str = "panda",
    events=None,
    *,
    duration: float = 3.0,
    time_step: float = 1e-3,
    law: str = "finite_time",
    torque_noise: float = 0.0,
    encoder_resolution: float = 0.0,
    seed: int = 0,
    K=None,
    lambda_: float = 5.0,
    estimator_options=None,
    accuracy: float = 1e-6,
    use_estimate: bool = True,
) -> PayloadRun:
    """Runs the loop (see the module docstring) on the robot's shipped
    excitation trajectory; returns the samples."""
    events = [DEFAULT_PAYLOAD] if events is None else list(events)
    for k, e in enumerate(events):
        check_payload(e.mass, e.com, e.inertia, where=f"payloads[{k}]")
        if not (0.0 <= e.time < duration):
            raise ValueError(
                f"payloads[{k}]: time {e.time} s is outside the run [0, {duration})"
            )
    model, plant, body = _build(robot)
    regressor = InertialRegressor(plant)
    n = regressor.num_joints
    excitation = FourierExcitation.load(model.excitation_file)
    sim_ctx_plant = plant.CreateDefaultContext()
    phi_arm = regressor.parameters(sim_ctx_plant)
    B = plant.GetBodyByName(regressor.link_names[-1])
    X = plant.CalcRelativeTransform(sim_ctx_plant, B.body_frame(), body.body_frame())
    X_BF = (X.rotation().matrix(), X.translation())
    truth = [
        (e.time, payload_parameters(e.mass, e.com, inertia_matrix(e.inertia), X_BF))
        for e in events
    ]
    truth.sort(key=lambda x: x[0])
    sim = Simulator(plant)
    ctx = sim.get_mutable_context()
    sim.get_mutable_integrator().set_target_accuracy(accuracy)
    q0, v0, _ = excitation.evaluate(0.0)
    plant.SetPositions(ctx, q0)
    plant.SetVelocities(ctx, v0)
    gains = model.default_gains(time_step)
    Kv = np.asarray(gains.K1 if K is None else K, float) * np.ones(n)
    est = PayloadEstimator(
        regressor, phi_arm, time_step=time_step, law=law, **(estimator_options or {})
    )
    rng = np.random.default_rng(seed)
    steps = int(round(duration / time_step))
    out_t, out_phi, out_true, out_q, out_qd, out_lam, out_raw = ([] for _ in range(7))
    tau_prev = np.zeros(n)
    q_meas_prev = None
    actuation = plant.get_actuation_input_port()
    phi_true = np.zeros(10)
    next_event = 0
    for k in range(steps + 1):
        t = k * time_step
        if k:
            sim.AdvanceTo(t)
        while next_event < len(truth) and truth[next_event][0] <= t + 1e-12:
            phi_true = truth[next_event][1]
            e = events[next_event]
            M = (
                SpatialInertia.MakeFromCentralInertia(
                    e.mass, np.asarray(e.com, float), _rot(e.inertia)
                )
                if e.mass > 0
                else SpatialInertia(0.0, np.zeros(3), UnitInertia(0, 0, 0))
            )
            body.SetSpatialInertiaInBodyFrame(ctx, M)
            next_event += 1
        q, v = plant.GetPositions(ctx), plant.GetVelocities(ctx)
        if encoder_resolution > 0:
            q_m = np.round(q / encoder_resolution) * encoder_resolution
            v_m = v if q_meas_prev is None else (q_m - q_meas_prev) / time_step
            q_meas_prev = q_m
        else:
            q_m, v_m = q, v
        tau_meas = tau_prev + (
            torque_noise * rng.standard_normal(n) if torque_noise > 0 else 0.0
        )
        phi_hat = est.update(q_m, v_m, tau_meas)
        q_d, v_d, a_d = excitation.evaluate(t)
        v_r = v_d - lambda_ * (q_m - q_d)
        a_r = a_d - lambda_ * (v_m - v_d)
        S = regressor.slotine_li(q_m, v_m, v_r, a_r)
        phi = phi_arm.copy()
        if use_estimate:
            phi[10 * (n - 1) :] += phi_hat
        tau = S @ phi - Kv * (v_m - v_r)
        actuation.FixValue(ctx, tau)
        tau_prev = tau
        out_t.append(t)
        out_phi.append(phi_hat.copy())
        out_true.append(phi_true.copy())
        out_q.append(q)
        out_qd.append(q_d)
        out_lam.append(np.linalg.eigvalsh(pseudo_inertia(phi_hat))[0])
        out_raw.append(np.linalg.eigvalsh(pseudo_inertia(est.raw_estimate()))[0])
    return PayloadRun(
        np.array(out_t), np.array(out_phi), np.array(out_true), np.array(out_q),
        np.array(out_qd), np.array(out_lam), np.array(out_raw), X_BF, events,
    )  # fmt: skip


def _rot(six):
    from pydrake.multibody.tree import RotationalInertia

    ixx, iyy, izz, ixy, ixz, iyz = (float(x) for x in six)
    return RotationalInertia(ixx, iyy, izz, ixy, ixz, iyz)


def payload_metrics(run: PayloadRun, settle_window: float = 0.0) -> list[dict]:
    """Per event: final mass relative error, final com error (m), and the
    times (s after the event) from which mass is within 2 % and the com within
    5 mm until the next event (None if never)."""
    out = []
    times = [e.time for e in run.events] + [run.t[-1] + 1.0]
    for k, e in enumerate(run.events):
        sel = (run.t >= e.time) & (run.t < times[k + 1])
        idx = np.flatnonzero(sel)
        mass_err, com_err = [], []
        for i in idx:
            m, c, _ = payload_from_parameters(run.phi_hat[i], run.X_BF)
            mass_err.append(abs(m - e.mass) / e.mass if e.mass > 0 else abs(m))
            com_err.append(
                float(np.linalg.norm(c - np.asarray(e.com))) if e.mass > 0 else 0.0
            )
        mass_err, com_err = np.array(mass_err), np.array(com_err)
        com_err = np.where(np.isfinite(com_err), com_err, np.inf)

        out.append(
            {
                "time": e.time,
                "final_mass_rel_error": float(mass_err[-1]),
                "final_com_error_m": float(com_err[-1]),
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
