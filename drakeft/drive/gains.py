"""The drive's default gains: drakeft's default-gain rule, derated for the loop
delay of a robot driver (:func:`drive_gains`).

Why a drive needs its own rule. In ``drakeft run`` the controller reads the
state at t_k and its torque acts on [t_k, t_k + h]. On a robot driver it acts
one period later: drake-franka-driver publishes the status of t_k, then polls
LCM for commands, so the answer to that status is applied from t_k+1 on (one
period of delay, d = 1); an answer later than a period is applied a period
later still (d = 2), and the status's measured torque is the one applied over
[t_k-1, t_k].

The argument (per joint, M and the loop damping K = K1 + K2/epsilon frozen,
inside the boundary layer): the sampled sliding error with a zero-order hold
and d periods of delay is

    e_k+1 = e_k - a e_k-d,        a = h K / M,

with characteristic polynomial z^(d+1) - z^d + a. It is stable if and only if
a < L(d) = 2 sin(pi / (2 (2 d + 1))): L(0) = 2 (the explicit limit the
default rule keeps a factor 5 below), L(1) = 1, L(2) = 0.618, L(3) = 0.445
(tests/drive check L(d) against the polynomial's roots). With the default
rule's ratio at the ready pose (0.4, i.e. L(0) / 5) the undelayed loop at
d = 2 keeps only a factor 1.5, and M^-1 grows along the trajectory: the Panda
wrist (joint 7, K/M largest) then oscillated into its velocity limit in
two-process runs with late answers. The drive's rule keeps the default rule's
margin at the design delay D = 2 (the protocol's period plus one period of
lateness):

    damping step ratio at ready = 0.4 L(D) / L(0) = 0.124,

so a = 0.124 at the ready pose. Along the Panda's shipped reference the
default rule's a peaks at 1.107 (above L(1): its wrist oscillated into the
velocity limit with one period of delay and 2 ms of jitter); the drive's peaks
at 0.342, stable up to d = 4 periods (L(4) = 0.347). K2 = 0.08 K1
and epsilon = 0.5 rad/s are the default rule's. Gamma_d: the default rule's
bisection, on the delayed sampled loop (:func:`delayed_spectral_radius`, the
loop (*) of drakeft.stability with the controller's torque d periods late)
at the design delay D, with the same margin of 2, capped at 20.

A gain the config sets is never overridden (drakeft.experiments.dynamic.gains
resolve_gains, as drakeft run). The rule is a function of the protocol's
period (and of the model and the reference), not of a run.

Layer: builders (numpy on the robot model; no diagram).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = [
    "DESIGN_DELAY_PERIODS",
    "delay_limit",
    "delayed_spectral_radius",
    "drive_gains",
]

#: The loop delay the drive's rule designs for (periods): the driver applies
#: an answer at the next tick (1), plus one period of lateness (1).
DESIGN_DELAY_PERIODS = 2
#: Samples of one period of the reference along which Gamma_d is checked.
SAMPLES = 100


def delay_limit(d: int) -> float:
    """L(d) = 2 sin(pi / (2 (2 d + 1))): the largest a = h K / M for which
    e_k+1 = e_k - a e_k-d is stable (d >= 0 periods of delay)."""
    if d < 0:
        raise ValueError(f"delay must be >= 0 periods, got {d}")
    return 2.0 * math.sin(math.pi / (2 * (2 * d + 1)))


def _frozen(model, Q, V, A):
    """(M^-1, S_r) at each sample (S_r with qdot_r = qdot, base columns)."""
    plant = model.plant
    context = plant.CreateDefaultContext()
    S_all = model.regressor.slotine_li_batch(Q, V, V, A)
    for q, S in zip(Q, S_all, strict=True):
        plant.SetPositions(context, q)
        yield np.linalg.inv(plant.CalcMassMatrix(context)), model.base.reduce(S)


def delayed_spectral_radius(model, K, adaptation_gain, h, Q, V, A, delay) -> float:
    """Largest spectral radius over the samples of the sampled FT loop with
    the controller's output ``delay`` periods late:

        e_k+1 = e_k + h M^-1 (-(K + h Gamma S S^T) e_k-d + S dPhi_k),
        dPhi_k+1 = dPhi_k - h Gamma S^T e_k-d

    (state [e_k, ..., e_k-d, dPhi_k]; delay 0 is drakeft.stability's (*))."""
    K = np.asarray(K, float)
    n, d, G = K.size, int(delay), float(adaptation_gain)
    worst = 0.0
    for Minv, S in _frozen(model, Q, V, A):
        p = S.shape[1]
        m = n * (d + 1) + p
        T = np.zeros((m, m))
        last = slice(n * d, n * (d + 1))
        T[:n, :n] = np.eye(n)
        T[:n, last] += -h * Minv * K[None, :] - h * h * G * Minv @ S @ S.T
        T[:n, n * (d + 1) :] = h * Minv @ S
        for j in range(d):  # shift register e_k-j -> e_k-j-1
            T[n * (j + 1) : n * (j + 2), n * j : n * (j + 1)] = np.eye(n)
        T[n * (d + 1) :, last] = -h * G * S.T
        T[n * (d + 1) :, n * (d + 1) :] = np.eye(p)
        worst = max(worst, float(np.abs(np.linalg.eigvals(T)).max()))
    return worst


def _config_sets_gains(config) -> bool:
    c = config.controller
    return bool(
        len(config.K1)
        or len(getattr(c, "K2", []) or [])
        or getattr(c, "adaptation_gain", None) is not None
    )


def drive_gains(config, robot, period: float, excitation):
    """The Gains a drive of ``config`` uses: the config's (as drakeft run's)
    when it sets any of K1, K2, Gamma_d or the controller is not the FT law;
    else the delay-derated rule of this module (source "drive-rule")."""
    from drakeft import stability
    from drakeft.experiments.dynamic.config import AdaptiveFiniteTime
    from drakeft.experiments.dynamic.gains import resolve_gains

    base = resolve_gains(config, robot)
    if not isinstance(config.controller, AdaptiveFiniteTime) or _config_sets_gains(
        config
    ):
        return base
    model = robot.model
    D = DESIGN_DELAY_PERIODS
    ratio = stability.READY_DAMPING_STEP_RATIO * delay_limit(D) / delay_limit(0)
    g = stability.default_gains(
        model, period, trajectory=None, damping_step_ratio_at_ready=ratio
    )
    K1, K2 = np.asarray(g.K1, float), np.asarray(g.K2, float)
    eps = config.controller.boundary_layer
    K = K1 + K2 / eps
    t = np.linspace(0.0, excitation.period, SAMPLES, endpoint=False)
    Q, V, A = excitation.evaluate_batch(t)
    cap = stability.MAX_ADAPTATION_GAIN
    margin = stability.ADAPTATION_MARGIN

    def stable(G):
        r = delayed_spectral_radius(model, K, G, period, Q, V, A, D)
        return r <= 1.0 + stability.RADIUS_TOLERANCE

    if stable(cap / margin):
        boundary = cap / margin
    else:
        lo, hi = math.log(1e-6), math.log(cap / margin)
        if not stable(1e-6):
            raise ValueError(
                f"robot {model.name}: the delayed sampled loop (d = {D} periods of "
                f"{period:g} s) is unstable even with Gamma_d = 1e-6; set K1, K2 "
                "and adaptation_gain"
            )
        for _ in range(16):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if stable(math.exp(mid)) else (lo, mid)
        boundary = math.exp(lo)
    gamma = min(cap, margin * boundary)
    note = (
        f"drive rule: {g.note.split(', Gamma_d')[0]}; damping step ratio at "
        f"ready {ratio:.3g} = {stability.READY_DAMPING_STEP_RATIO:g} L({D})/L(0) "
        f"for a loop delay of {D} periods; Gamma_d = min({cap:g}, {margin:g} x "
        f"the delayed loop's boundary {boundary:.4g} on {SAMPLES} samples)"
    )
    return dataclasses.replace(
        base, K1=K1, K2=K2, adaptation_gain=float(gamma), source="drive-rule",
        note=note,
    )  # fmt: skip
