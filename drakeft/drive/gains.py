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

The delay margin, the delayed loop and the derated rule's core are shared
with a run whose controller reads the declared sensors
(drakeft.experiments.dynamic.delay_gains); this module keeps the drive's
design delay and its note.

Layer: builders (numpy on the robot model; no diagram).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drakeft.experiments.dynamic.delay_gains import (
    delay_derated_gains,
    delay_limit,
    delayed_spectral_radius,
)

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
    t = np.linspace(0.0, excitation.period, SAMPLES, endpoint=False)
    g, K1, K2, gamma, boundary = delay_derated_gains(
        model, period, excitation.evaluate_batch(t),
        config.controller.boundary_layer, D, ratio,
    )  # fmt: skip
    cap = stability.MAX_ADAPTATION_GAIN
    margin = stability.ADAPTATION_MARGIN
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
