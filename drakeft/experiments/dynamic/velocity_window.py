"""The velocity window of an estimated velocity, chosen from the encoders and
the reference (issue 20): ``sensors.velocity_window`` left unset (None).

A velocity estimated from the encoders by a symmetric stencil over 2m + 1
samples (``sensors.velocity``: "central" or "savitzky_golay", half-window
d = m h, h the control period) errs by two terms:

- quantization noise: encoder steps r_i are, on a motion that crosses many
  steps per period, a white position error of variance r_i^2 / 12, so the
  velocity's variance is (r_i^2 / 12) sum_j w_j^2 / h^2 (Savitzky-Golay,
  degree 1: r_i^2 h / (8 d^3) for large m; it falls as d^-3);
- truncation bias: the stencil applied to the motion itself,
  b_i(t) = sum_j w_j q_i(t + j h) / h - qdot_i(t) (degree 1: about
  d^2 / 10 times the jerk; it grows as d^4 squared).

Both are errors in the regressor's velocity (a velocity error dv enters the
filtered regressor as M dv / l): the bias is a deterministic function of the
motion, correlated with the regressor, so no number of samples averages it
away; the noise's variance is an error of the same order through the
regressor's curvature in the velocity (E[(v + dv)^2] = v^2 + var dv in the
Coriolis columns, the blurred tanh of the Coulomb columns) and sets the
settled batch floor. The rule minimises their sum, the mean square velocity
error over the joints along the reference (the excitation, one period of
REFERENCE_SAMPLES samples, the bias computed by applying the stencil to the
reference, not by its Taylor term):

    m* = argmin_m  sum_i [ (r_i^2 / 12) sum_j w_j(m)^2 / h^2 + E_t b_i(t; m)^2 ],

over 1 <= m <= MAX_HALF_WINDOW / h (and m >= degree / 2), the window 2 m* h.
For degree 1 this is d*^7 = (75 / 8) h sum r_i^2 / sum E jerk_i^2. The torque
noise is absent from it: it is white, enters the regression linearly and
averages away, so it does not trade against the window (it adds to the floor
whatever the window). The degree is the user's (default 1: the least noise
for a given truncation order). The closed loop's start-up moves faster than
the reference (a larger jerk, a larger bias): the start time leaves it out
(drakeft.experiments.dynamic.auto).

Layer: builders (numpy; the stencil from drakeft.systems.sensors).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "MAX_HALF_WINDOW",
    "WindowChoice",
    "choose_velocity_window",
    "reference_jerk",
]

#: The longest half-window d (s) the rule considers: the estimator reads
#: d + h late, so the last d of a run are not estimated.
MAX_HALF_WINDOW = 0.05
#: Samples of one reference period at which the bias is evaluated.
REFERENCE_SAMPLES = 200

_CACHE: dict = {}


class WindowChoice:
    """The rule's window and its predicted errors (rad/s RMS over the joints
    and the reference)."""

    def __init__(self, m, time_step, noise, bias, jerk):
        self.half_window = int(m)
        self.window = 2.0 * m * time_step
        self.noise = float(noise)
        self.bias = float(bias)
        self.jerk = float(jerk)

    def reason(self, scheme: str, degree: int) -> str:
        return (
            f"estimated velocity ({scheme}, degree {degree}): the window that "
            "minimises the predicted mean square velocity error along the "
            f"reference, quantization noise {self.noise:.2g} rad/s + truncation bias "
            f"{self.bias:.2g} rad/s RMS (encoder steps, the period, the reference's "
            f"RMS jerk {self.jerk:.3g} rad/s^3)"
        )


def _jerk(excitation, t):
    e = 1e-4
    up, down = excitation.evaluate_batch(t + e)[2], excitation.evaluate_batch(t - e)[2]
    return (up - down) / (2 * e)


def reference_jerk(excitation) -> float:
    """The reference's RMS jerk over the joints (rad/s^3), one period."""
    t = np.linspace(0.0, excitation.period, REFERENCE_SAMPLES, endpoint=False)
    return math.sqrt(float(np.mean(np.sum(_jerk(excitation, t) ** 2, axis=1))))


def choose_velocity_window(
    excitation,
    time_step: float,
    encoder_resolution,
    scheme: str,
    degree: int = 1,
    key=None,
) -> WindowChoice:
    """The window of the module docstring for ``excitation`` (a
    FourierExcitation), the control period ``time_step`` (s), the encoder
    steps ``encoder_resolution`` (rad, per joint or one number), the stencil
    ``scheme`` and Savitzky-Golay ``degree``. ``key``: a hashable name of the
    excitation for the cache."""
    from drakeft.systems.sensors.delayed_velocity import derivative_stencil

    n = excitation.num_joints
    r = np.broadcast_to(np.asarray(encoder_resolution, float), (n,))
    h = float(time_step)
    cache_key = None if key is None else (key, h, tuple(r), scheme, degree)
    if cache_key is not None and cache_key in _CACHE:
        return _CACHE[cache_key]
    top = max(1, int(math.floor(MAX_HALF_WINDOW / h + 1e-9)))
    low = max(1, math.ceil(degree / 2)) if scheme == "savitzky_golay" else 1
    top = max(top, low)
    t = np.linspace(0.0, excitation.period, REFERENCE_SAMPLES, endpoint=False)
    j = np.arange(-top, top + 1)
    q = excitation.evaluate_batch((t[:, None] + j[None, :] * h).ravel())[0]
    q = q.reshape(len(t), len(j), n)
    qd = excitation.evaluate_batch(t)[1]
    quant = float(np.sum(r**2)) / 12.0
    best = None
    for m in range(low, top + 1):
        w = derivative_stencil(scheme, m, degree)
        est = np.einsum("j,kjn->kn", w, q[:, top - m : top + m + 1, :]) / h
        bias2 = float(np.mean(np.sum((est - qd) ** 2, axis=1)))
        noise2 = quant * float(np.sum(w**2)) / h**2
        if best is None or noise2 + bias2 < best[0]:
            best = (noise2 + bias2, m, noise2, bias2)
    _, m, noise2, bias2 = best
    jerk = reference_jerk(excitation)
    choice = WindowChoice(m, h, math.sqrt(noise2), math.sqrt(bias2), jerk)
    if cache_key is not None:
        _CACHE[cache_key] = choice
    return choice
