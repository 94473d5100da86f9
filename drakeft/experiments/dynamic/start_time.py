"""The start time of the accumulation with a velocity estimated from the
encoders (issue 20): ``estimator.start_time`` left unset (None).

The samples of the start-up are biased, not only noisy: the velocity
window's truncation error is about d^2 / 10 times the jerk (degree 1), and
the closed loop's start-up jerk is orders of magnitude above the reference's.
Its cause is the controller's prior: the arm starts on the reference at rest,
and the feedforward Y(q_d, 0, 0) Phi_hat(0) misses the torque
dtau = tau(q_d(0), 0, 0) - Y Phi_hat(0) (with the default Phi_hat(0) = 0,
the whole gravity torque). Linearised at t = 0+ (s = e_dot + lambda e = 0),
M s_dot = -K1 s - dtau gives s_dot = -M^-1 dtau, and the damping loop
answers with the jerk

    J_0 = | M^-1 K1 M^-1 dtau |      (rad/s^3, at t = 0+),

which the tracking error's slowest mode, e^{-lambda t} (the damping modes
M^-1 K1 are hundreds of 1/s), carries off. The transient's samples are
biased no more than the settled ones once its jerk is below the reference's
RMS jerk J_ref (what the window was sized for, drakeft.experiments.dynamic.
velocity_window), i.e. after ln(J_0 / J_ref) / lambda; the window's first
2d of samples hold the at-rest history besides. So

    t_s = 2 d + max(0, ln(J_0 / J_ref)) / lambda,

at most T - T_s (the settled window's start, the previous rule). The cost of
a later start is the controller's: it runs on its own adaptation until the
estimator's estimate arrives, so t_s is the least start that keeps the
start-up out, not the safest.

Layer: builders (numpy only).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["StartTime", "start_up_start_time"]


class StartTime:
    """The rule's start time and the quantities it came from."""

    def __init__(self, value, jerk_0, jerk_ref, lambda_, half_window, cap):
        self.value = float(value)
        self.jerk_0 = float(jerk_0)
        self.jerk_ref = float(jerk_ref)
        self.lambda_ = float(lambda_)
        self.half_window = float(half_window)
        self.cap = float(cap)

    def reason(self) -> str:
        capped = " (capped at T - T_s)" if self.value >= self.cap else ""
        return (
            "estimated velocity: the start-up's samples are biased (the window's "
            "truncation times the closed loop's start-up jerk); the accumulation "
            f"starts at 2d + ln(J_0 / J_ref) / lambda = {self.value:.3g} s{capped}, "
            f"when the start-up jerk J_0 = {self.jerk_0:.3g} rad/s^3 (the prior's "
            f"missing torque through the damping loop) has fallen at lambda = "
            f"{self.lambda_:g} 1/s to the reference's RMS jerk "
            f"{self.jerk_ref:.3g} rad/s^3 (d = {self.half_window:.3g} s)"
        )


def start_up_jerk(mass, damping, missing_torque) -> float:
    """J_0 = |M^-1 K1 M^-1 dtau| (module docstring): ``mass`` M (N x N),
    ``damping`` K1 (N), ``missing_torque`` dtau (N)."""
    M = np.asarray(mass, float)
    acc = np.linalg.solve(M, np.asarray(missing_torque, float))
    return float(np.linalg.norm(np.linalg.solve(M, np.asarray(damping) * acc)))


def start_up_start_time(
    mass, damping, missing_torque, jerk_ref, lambda_, half_window, cap
) -> StartTime:
    """t_s of the module docstring, at most ``cap`` (s)."""
    j0 = start_up_jerk(mass, damping, missing_torque)
    decay = max(0.0, math.log(j0 / jerk_ref)) / lambda_ if j0 > 0 else 0.0
    value = min(cap, 2.0 * half_window + decay)
    return StartTime(value, j0, jerk_ref, lambda_, half_window, cap)
