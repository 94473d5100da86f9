"""Synthetic joint logs with a known answer, for round-trip tests and benchmarks.

Layer: numerics. The torques come from Drake, not from drakeft's regressor: a
MultibodyPlant of the robot whose link inertias are perturbed (every link's mass
distribution moved by a random affine map and rescaled, so it stays physically
consistent), with joint damping (viscous friction) as Drake force elements and
actuators whose rotor inertia gives the armature; tau is
``MultibodyPlant.CalcInverseDynamics`` (gravity and damping included) plus the
smoothed Coulomb friction fc tanh(v / v_c) (and an optional constant offset),
along a multi-sine trajectory inside
the joint limits. Samples come at jittery time steps; q, v, tau get white noise.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.multibody.tree import MultibodyForces, RotationalInertia, SpatialInertia

from drakeft.identification.model import IdentificationModel, spatial_inertia_to_phi
from drakeft.logs import JointLog
from drakeft.online.natural import pseudo_inertia

__all__ = ["SyntheticConfig", "SyntheticLog", "simulate_log", "jittery_times"]


@dataclasses.dataclass
class SyntheticConfig:
    """Settings of a synthetic log (all fields documented with units).

    Attributes:
        duration: length of the log (s).
        time_step: nominal sample period (s).
        jitter: each step is uniform in time_step * [1 - jitter, 1 + jitter].
        gap_probability: chance that a step is a gap instead, uniform up to
            ``max_gap`` (s).
        max_gap: the longest gap (s).
        tau_noise: standard deviation of the white torque noise (N m).
        v_noise: standard deviation of the white velocity noise (rad/s).
        q_noise: standard deviation of the white position noise (rad).
        perturbation: size of the random change of the link inertias (relative).
        viscous: range of the true viscous friction (N m s/rad).
        coulomb: range of the true Coulomb friction (N m).
        armature: range of the true armature (kg m^2).
        offset: range of a constant torque offset per joint (N m).
        amplitude: fraction of each joint range the trajectory sweeps.
        speed: fraction of each joint's velocity limit it may reach.
        seed: seed of every random choice.
        record_velocity: write v into the log (else only q).
        tau_noise_cutoff: 0: white torque noise; > 0: colored noise, white
            noise through a first-order low-pass of this cut-off (Hz) on the
            stamps, scaled to the standard deviation ``tau_noise``.
        spike_fraction: fraction of the torque samples (per joint) that get a
            spike of +-``spike_size`` tau_noise (sensor glitches).
        spike_size: the spikes' size, in units of tau_noise.
        stick_slip: static friction above the Coulomb level, as a fraction of
            fc: tau += stick_slip fc tanh(v / v_c) exp(-(v / stribeck_velocity)^2)
            (a Stribeck curve, which the model's tanh cannot represent).
        stribeck_velocity: v_s of the stick-slip term (rad/s).
        drop_fraction: fraction of the samples removed, in bursts.
        burst: mean length of a burst of dropped samples (s).
        trajectory_seed: None: from ``seed``; else the seed of the stamps, the
            trajectory and the noise only (the same arm as ``seed``'s, moving
            another way: a log to validate on).
        payload: None, or (mass kg, com (3,) m, inertia [ixx, iyy, izz, ixy,
            ixz, iyz] kg m^2 about the centre of mass), all in the robot's
            end-effector (flange) frame: a body with that inertia welded to
            the flange of the truth plant (its parameters join the last
            link's in ``theta``; no random draw, so the rest is unchanged).
    """

    duration: float = 20.0
    time_step: float = 1e-3
    jitter: float = 0.3
    gap_probability: float = 0.01
    max_gap: float = 9e-3
    tau_noise: float = 0.05
    v_noise: float = 5e-4
    q_noise: float = 1e-5
    perturbation: float = 0.1
    viscous: tuple[float, float] = (0.05, 0.5)
    coulomb: tuple[float, float] = (0.1, 1.0)
    armature: tuple[float, float] = (0.01, 0.1)
    offset: tuple[float, float] = (0.0, 0.0)
    amplitude: float = 0.35
    speed: float = 0.5
    seed: int = 0
    record_velocity: bool = True
    tau_noise_cutoff: float = 0.0
    spike_fraction: float = 0.0
    spike_size: float = 20.0
    stick_slip: float = 0.0
    stribeck_velocity: float = 0.05
    drop_fraction: float = 0.0
    burst: float = 0.05
    trajectory_seed: int | None = None
    payload: tuple | None = None


@dataclasses.dataclass
class SyntheticLog:
    """A synthetic log and its truth.

    Attributes:
        log: the JointLog (noisy).
        theta: true standard parameters [Phi; fv; fc; ia] of ``model``.
        theta_base: their base projection (what identification can recover).
        model: the IdentificationModel of the nominal robot (the URDF's).
        config: the settings used.
        exact: (q, v, a, tau) without noise, each (K, N).
    """

    log: JointLog
    theta: np.ndarray
    theta_base: np.ndarray
    model: IdentificationModel
    config: SyntheticConfig
    exact: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def jittery_times(config: SyntheticConfig, rng) -> np.ndarray:
    """Strictly increasing sample times from 0 to >= duration (s)."""
    n = int(np.ceil(1.3 * config.duration / config.time_step)) + 10
    h = config.time_step * rng.uniform(1 - config.jitter, 1 + config.jitter, n)
    gaps = rng.random(n) < config.gap_probability
    h[gaps] = rng.uniform(config.time_step, config.max_gap, gaps.sum())
    t = np.concatenate([[0.0], np.cumsum(h)])
    return t[: int(np.searchsorted(t, config.duration)) + 1]


def _perturbed(M: SpatialInertia, size: float, rng) -> SpatialInertia:
    """M with its mass distribution moved by x -> (1 + size E) x + d, rescaled."""
    phi = spatial_inertia_to_phi(M)
    J = pseudo_inertia(phi)
    A = np.eye(4)
    A[:3, :3] += size * rng.uniform(-1, 1, (3, 3))
    A[:3, 3] = 0.2 * size * rng.uniform(-1, 1, 3) * max(np.abs(phi[1:4]).max(), 0.01)
    J = (1.0 + size * rng.uniform(-1, 1)) * (A @ J @ A.T)
    m = J[3, 3]
    Sigma = J[:3, :3]
    I_o = np.trace(Sigma) * np.eye(3) - Sigma
    c = J[:3, 3] / m
    I_cm = I_o - m * (np.dot(c, c) * np.eye(3) - np.outer(c, c))
    I = RotationalInertia(
        I_cm[0, 0], I_cm[1, 1], I_cm[2, 2], I_cm[0, 1], I_cm[0, 2], I_cm[1, 2]
    )
    return SpatialInertia.MakeFromCentralInertia(m, c, I)


def _trajectory(model: IdentificationModel, config, rng):
    """A multi-sine q(t) inside the joint limits: returns a function of t."""
    lo = model.regressor.position_lower_limits
    hi = model.regressor.position_upper_limits
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    vlim = np.array(
        [
            j.velocity_upper_limits()[0]
            if np.isfinite(j.velocity_upper_limits()[0])
            else 2.0
            for j in model.regressor.joints
        ]
    )
    freqs = np.array([0.11, 0.23, 0.37, 0.53, 0.71, 0.97])  # Hz
    n = model.num_joints
    amp = rng.uniform(0.5, 1.0, (n, freqs.size))
    phase = rng.uniform(0, 2 * np.pi, (n, freqs.size))
    half = 0.5 * config.amplitude * (hi - lo)
    scale = np.minimum(
        np.minimum(half, 1.2) / amp.sum(axis=1),
        config.speed * vlim / (amp @ (2 * np.pi * freqs)),
    )
    amp *= scale[:, None]
    center = 0.5 * (lo + hi)
    w = 2 * np.pi * freqs

    def evaluate(t):
        arg = np.outer(t, w)[:, None, :] + phase[None]  # (K, N, L)
        q = center + (amp * np.sin(arg)).sum(-1)
        v = (amp * w * np.cos(arg)).sum(-1)
        a = -(amp * w * w * np.sin(arg)).sum(-1)
        return q, v, a

    return evaluate


def simulate_log(
    robot,
    config: SyntheticConfig | None = None,
    model: IdentificationModel | None = None,
) -> SyntheticLog:
    """A noisy log of ``robot`` (perturbed as the module docstring says)."""
    config = config or SyntheticConfig()
    model = model or IdentificationModel(robot)
    rng = np.random.default_rng(config.seed)
    n = model.num_joints
    plant = _truth_plant(model, config, rng)
    context = plant.CreateDefaultContext()
    # Perturb every moving link's own inertia (welded children keep the URDF's).
    for group in model.regressor.lumped_body_names:
        body = plant.GetBodyByName(group[0])
        M = body.CalcSpatialInertiaInBodyFrame(context)
        body.SetSpatialInertiaInBodyFrame(
            context, _perturbed(M, config.perturbation, rng)
        )
    fc = rng.uniform(*config.coulomb, n)
    if config.trajectory_seed is not None:
        # the draws of seed's own log, for its offset (drawn after them)
        jittery_times(config, rng)
        _trajectory(model, config, rng)
        fo = _offset(config, rng, fc)
        rng = np.random.default_rng([config.seed, config.trajectory_seed])
    t = jittery_times(config, rng)
    q, v, a = _trajectory(model, config, rng)(t)
    if config.trajectory_seed is None:
        fo = _offset(config, rng, fc)
    tau = np.empty_like(q)
    forces = MultibodyForces(plant)
    for k in range(t.size):
        plant.SetPositions(context, q[k])
        plant.SetVelocities(context, v[k])
        forces.SetZero()
        plant.CalcForceElementsContribution(context, forces)
        tau[k] = plant.CalcInverseDynamics(context, a[k], forces)
    tau += fc * np.tanh(v / model.coulomb_velocity) + fo
    values = {
        "viscous": np.array([j.GetDamping(context) for j in _joints(plant, model)]),
        "coulomb": fc,
        "offset": fo,
        # drakeft.robots adds the actuators in chain order
        "armature": np.array(
            [
                plant.get_joint_actuator(k).calc_reflected_inertia(context)
                for k in plant.GetJointActuatorIndices()
            ]
        ),
    }
    theta = np.concatenate(
        [_true_phi(plant, context)]
        + [values[t] for t in model.dynamic.joint_model.terms]
    )
    noisy = JointLog(
        t=t,
        q=q + config.q_noise * rng.standard_normal(q.shape),
        v=(v + config.v_noise * rng.standard_normal(v.shape))
        if config.record_velocity
        else None,
        tau=tau + config.tau_noise * rng.standard_normal(tau.shape),
        joint_names=model.joint_names,
        source=f"synthetic {model.name} seed {config.seed}",
    )
    exact = (q, v, a, tau)
    noisy, exact = _disturbed(noisy, exact, fc, model, config)
    return SyntheticLog(
        log=noisy,
        theta=theta,
        theta_base=model.base.project(theta),
        model=model,
        config=config,
        exact=exact,
    )


def _offset(config: SyntheticConfig, rng, fc) -> np.ndarray:
    """The constant torque offset per joint (zeros for the default range)."""
    if config.offset == (0.0, 0.0):
        return 0 * fc
    return rng.uniform(*config.offset, fc.size)


def _disturbed(log: JointLog, exact, fc, model, config: SyntheticConfig):
    """The log (and its exact signals) with the disturbances of real logs that
    ``config`` asks for: stick-slip friction, colored torque noise, spikes,
    samples dropped in bursts. Their own random stream: a default config's
    log is unchanged."""
    wanted = (
        config.stick_slip,
        config.tau_noise_cutoff,
        config.spike_fraction,
        config.drop_fraction,
    )
    if not any(wanted):
        return log, exact
    rng = np.random.default_rng([config.seed, 21])
    q, v, a, tau = (x.copy() for x in exact)
    noisy = log.tau - tau  # the white noise drawn above
    if config.stick_slip:
        tau += (
            config.stick_slip
            * fc
            * np.tanh(v / model.coulomb_velocity)
            * np.exp(-((v / config.stribeck_velocity) ** 2))
        )
    if config.tau_noise_cutoff > 0.0:
        white = rng.standard_normal(tau.shape)
        h = np.diff(log.t, prepend=log.t[0])
        alpha = np.exp(-2 * np.pi * config.tau_noise_cutoff * h)
        colored = np.empty_like(white)
        state = white[0]
        for k in range(white.shape[0]):
            state = alpha[k] * state + (1.0 - alpha[k]) * white[k]
            colored[k] = state
        colored -= colored.mean(axis=0)
        noisy = config.tau_noise * colored / colored.std(axis=0)
    if config.spike_fraction > 0.0:
        spikes = rng.random(tau.shape) < config.spike_fraction
        signs = rng.choice([-1.0, 1.0], size=tau.shape)
        noisy = noisy + spikes * signs * config.spike_size * config.tau_noise
    keep = np.ones(log.num_samples, dtype=bool)
    if config.drop_fraction > 0.0:
        step = float(np.median(np.diff(log.t)))
        length = max(int(round(config.burst / step)), 1)
        while (~keep).mean() < config.drop_fraction:
            start = int(rng.integers(0, log.num_samples))
            n = int(rng.integers(1, 2 * length))
            keep[start : start + n] = False
        keep[[0, -1]] = True
    out = dataclasses.replace(
        log,
        t=log.t[keep],
        q=log.q[keep],
        v=None if log.v is None else log.v[keep],
        tau=(tau + noisy)[keep],
    )
    return out, tuple(x[keep] for x in (q, v, a, tau))


def _joints(plant, model):
    return [plant.GetJointByName(name) for name in model.joint_names]


def _true_phi(plant, context) -> np.ndarray:
    """Phi of the truth plant (same chain and lumping as the model's)."""
    from drakeft.dynamics import InertialRegressor

    return InertialRegressor(plant).parameters(context)


def _truth_plant(model: IdentificationModel, config: SyntheticConfig, rng):
    """The robot (drakeft.robots' plant factory) with random joint damping and
    actuator rotor inertias (gear ratio 1), finalized."""
    from pydrake.multibody.plant import MultibodyPlant

    plant = MultibodyPlant(0.0)
    instance = model.robot.add_to(plant)
    if config.payload is not None:
        _weld_payload(plant, instance, model.robot.end_effector, config.payload)
    n = model.num_joints
    fv = rng.uniform(*config.viscous, n)
    ia = rng.uniform(*config.armature, n)
    acts = {
        plant.get_joint_actuator(k).joint().name(): plant.get_joint_actuator(k)
        for k in plant.GetJointActuatorIndices()
    }
    for i, name in enumerate(model.joint_names):
        plant.GetJointByName(name).set_default_damping(fv[i])
        acts[name].set_default_rotor_inertia(ia[i])
        acts[name].set_default_gear_ratio(1.0)
    plant.Finalize()
    return plant


def _weld_payload(plant, instance, frame: str, payload) -> None:
    """A body ``synthetic_payload`` of (mass, com, inertia six) in ``frame``
    welded to that frame of ``instance`` (before Finalize)."""
    from pydrake.math import RigidTransform

    mass, com, six = payload
    ixx, iyy, izz, ixy, ixz, iyz = (float(x) for x in six)
    M = SpatialInertia.MakeFromCentralInertia(
        float(mass),
        np.asarray(com, dtype=float),
        RotationalInertia(ixx, iyy, izz, ixy, ixz, iyz),
    )
    body = plant.AddRigidBody("synthetic_payload", instance, M)
    plant.WeldFrames(
        plant.GetFrameByName(frame, instance), body.body_frame(), RigidTransform()
    )
