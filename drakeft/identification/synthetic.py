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

from drakeft.identification.model import (
    IdentificationModel,
    pseudo_inertia,
    spatial_inertia_to_phi,
)
from drakeft.logs import JointLog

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
        trajectory_seed: None: from ``seed``; else the seed of the stamps, the
            trajectory and the noise only (the same arm as ``seed``'s, moving
            another way: a log to validate on).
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
    trajectory_seed: int | None = None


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
    fo = rng.uniform(*config.offset, n) if config.offset != (0.0, 0.0) else 0 * fc
    if config.trajectory_seed is not None:
        rng = np.random.default_rng([config.seed, config.trajectory_seed])
    t = jittery_times(config, rng)
    q, v, a = _trajectory(model, config, rng)(t)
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
    return SyntheticLog(
        log=noisy,
        theta=theta,
        theta_base=model.base.project(theta),
        model=model,
        config=config,
        exact=(q, v, a, tau),
    )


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
    model.robot.add_to(plant)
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
