"""Default gains derated for a delay in the control loop: the delay margin
(:func:`delay_limit`, :func:`sensed_delay_limit`), the delayed sampled loop
(:func:`delayed_spectral_radius`) and the derated rule
(:func:`delay_derated_gains`), shared by the drive (drakeft.drive.gains, a
robot driver's loop delay) and by a run whose controller reads the declared
sensors (:func:`sensed_gains`).

The argument (per joint, M and the loop damping K = K1 + K2/epsilon frozen,
inside the boundary layer; h lambda << 1 so the sliding error e is the
velocity error): with a zero-order hold the sampled sliding error is

    e_k+1 = e_k - a e^_k,        a = h K / M (an eigenvalue of h M^-1 K),

where e^_k is what the controller reads at t_k. Read d periods late
(e^_k = e_k-d) the characteristic polynomial is z^(d+1) - z^d + a, stable iff
a < L(d) = 2 sin(pi / (2 (2 d + 1))): L(0) = 2 (the explicit limit the
default rule keeps a factor 5 below), L(1) = 1, L(2) = 0.618, L(3) = 0.445.

What a controller reading sensors reads (drakeft.systems.sensors.add_sensors;
Drake updates every discrete state at t_k from the values before t_k):

- positions: the encoder's, 0 periods late without a SampleDelay, D = s + j + 1
  periods late with ``delay_steps`` s and ``jitter_steps`` j (the sampler's
  output is its state; j taken at its worst);
- velocity true (the robot's): e^_k = e_k-D, the limit L(D);
- any other velocity source (the controller reads the "difference" estimate
  whatever the estimator reads): the VelocityEstimator's state, computed at
  t_k-1 from q_k-1-D - q_k-2-D and low-passed with alpha = exp(-h/tau)
  (tau = ``velocity_time_constant``). With v linear over a held period,
  (q_j - q_j-1)/h = (v_j-1 + v_j)/2, so e^(z) = z^(-D-1) (1 - alpha) (1 + z)
  / (2 (z - alpha)) e(z), and the loop's characteristic polynomial is

      P_a(z) = 2 z^(D+1) (z - 1) (z - alpha) + a (1 - alpha) (1 + z).

  Its limit L_s (the largest a with the roots of P_a inside the unit disc,
  found by bisection on numpy's roots): 0.828 = 2 (sqrt 2 - 1) for D = 0,
  tau = 0, i.e. the plain difference alone costs more than a period
  (L(1) = 1). The paper's Baxter gains (h lambda_max(M^-1 K) = 0.87) exceed it,
  and so does the default rule along the Panda's reference (peak 1.1): both
  diverged with ``controller_sensors``.

The rule (:func:`sensed_gains`): drakeft.stability.default_gains with the
damping step ratio at the ready pose 0.4 L_s / L(0) (the default rule's
margin of 5, kept at the sensed limit), and Gamma_d = min(20, 0.5 x the
boundary) of the sampled FT loop that reads those sensors
(:func:`sensed_spectral_radius`: the loop (*) of drakeft.stability with the
controller reading the velocity estimate above). The note also gives the
equivalent integer delay d_eq = min {d : L(d) <= L_s} (the integer-delay
loop at least as hard for the damping). If the resulting
bandwidth omega_b falls below the sliding surface's lambda (the sliding error
would then decay slower than the position error on the surface: the design
of eq. (27) no longer holds), no default gain serves the declared sensors:
ConfigError naming what to set.

Layer: builders (numpy on the robot model; no diagram).
"""

from __future__ import annotations

import math

import numpy as np

from drakeft.schema import ConfigError

__all__ = [
    "controller_reads_sensors",
    "delay_derated_gains",
    "delay_limit",
    "delayed_spectral_radius",
    "equivalent_delay",
    "sensed_delay_limit",
    "sensed_gains",
    "sensed_loop_polynomial",
    "sensed_spectral_radius",
]

#: Reference samples (one period) along which Gamma_d is checked.
SAMPLES = 100
#: Bisection steps of the sensed limit L_s (relative precision 2^-60).
LIMIT_BISECTIONS = 60


def delay_limit(d: int) -> float:
    """L(d) = 2 sin(pi / (2 (2 d + 1))): the largest a = h K / M for which
    e_k+1 = e_k - a e_k-d is stable (d >= 0 periods of delay)."""
    if d < 0:
        raise ValueError(f"delay must be >= 0 periods, got {d}")
    return 2.0 * math.sin(math.pi / (2 * (2 * d + 1)))


def controller_reads_sensors(config) -> bool:
    """True when the controller of ``config`` reads non-ideal sensors."""
    return bool(config.controller_sensors) and not config.sensors.is_ideal()


def sensor_delay_periods(sensors) -> int:
    """D: periods by which the controller's positions are late (0 without a
    SampleDelay, delay_steps + jitter_steps + 1 with one)."""
    s, j = int(sensors.delay_steps), int(sensors.jitter_steps)
    return s + j + 1 if (s or j) else 0


def sensed_loop_polynomial(a: float, delay: int, alpha: float) -> np.ndarray:
    """Coefficients (highest first) of P_a(z) = 2 z^(D+1) (z - 1) (z - alpha)
    + a (1 - alpha) (1 + z): the sampled damping loop that reads the
    low-passed position difference D periods late (module docstring)."""
    p = np.polymul(np.polymul([2.0] + [0.0] * (delay + 1), [1.0, -1.0]), [1.0, -alpha])
    p[-2:] += a * (1.0 - alpha)
    return p


def sensed_delay_limit(sensors, time_step: float) -> tuple[float, int]:
    """(L_s, D): the largest stable a = h K / M of the damping loop that reads
    the declared ``sensors`` (module docstring), and the position delay D."""
    D = sensor_delay_periods(sensors)
    if sensors.velocity is True:
        return delay_limit(D), D
    tau = float(sensors.velocity_time_constant)
    alpha = math.exp(-time_step / tau) if tau > 0 else 0.0

    def stable(a):
        roots = np.roots(sensed_loop_polynomial(a, D, alpha))
        return float(np.abs(roots).max()) < 1.0

    lo, hi = 0.0, delay_limit(0)  # the undelayed explicit limit bounds L_s
    for _ in range(LIMIT_BISECTIONS):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo, D


def equivalent_delay(limit: float) -> int:
    """d_eq = min {d >= 0 : L(d) <= limit}: the integer delay whose loop is
    at least as hard for the damping as one with the limit ``limit``."""
    if not limit > 0:
        raise ValueError(f"limit must be > 0, got {limit}")
    d = 0
    while delay_limit(d) > limit * (1.0 + 1e-12):
        d += 1
    return d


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


def sensed_spectral_radius(model, K, adaptation_gain, h, Q, V, A, sensors) -> float:
    """Largest spectral radius over the samples of the sampled FT loop whose
    controller reads ``sensors`` (the module docstring's signal path; its
    velocity estimate F, D periods late):

        e_k+1 = e_k + h M^-1 (-(K + h Gamma S S^T) e^_k + S dPhi_k),
        dPhi_k+1 = dPhi_k - h Gamma S^T e^_k,
        e^_k = F_k,  F_k+1 = alpha F_k + (1 - alpha) (e_k-D + e_k-D-1) / 2

    (state [e_k, ..., e_k-D-1, F_k, dPhi_k]; with the robot's velocity
    e^_k = e_k-D, :func:`delayed_spectral_radius` at D)."""
    D = sensor_delay_periods(sensors)
    if sensors.velocity is True:
        return delayed_spectral_radius(model, K, adaptation_gain, h, Q, V, A, D)
    tau = float(sensors.velocity_time_constant)
    alpha = math.exp(-h / tau) if tau > 0 else 0.0
    K = np.asarray(K, float)
    n, G = K.size, float(adaptation_gain)
    r = n * (D + 2)  # the history e_k .. e_k-D-1
    worst = 0.0
    for Minv, S in _frozen(model, Q, V, A):
        p = S.shape[1]
        m = r + n + p
        T = np.zeros((m, m))
        read = slice(r, r + n)  # F_k
        T[:n, :n] = np.eye(n)
        T[:n, read] = -h * Minv * K[None, :] - h * h * G * Minv @ S @ S.T
        T[:n, r + n :] = h * Minv @ S
        for j in range(D + 1):  # shift register e_k-j -> e_k-j-1
            T[n * (j + 1) : n * (j + 2), n * j : n * (j + 1)] = np.eye(n)
        T[read, read] = alpha * np.eye(n)
        for j in (D, D + 1):
            T[read, n * j : n * (j + 1)] += 0.5 * (1.0 - alpha) * np.eye(n)
        T[r + n :, read] = -h * G * S.T
        T[r + n :, r + n :] = np.eye(p)
        worst = max(worst, float(np.abs(np.linalg.eigvals(T)).max()))
    return worst


def delay_derated_gains(model, period, trajectory, boundary_layer, delay, ratio):
    """(ControlGains of default_gains, K1, K2, Gamma_d, boundary): K1, K2 by
    drakeft.stability.default_gains at the damping step ratio ``ratio`` at
    the ready pose, Gamma_d = min(20, 0.5 x the largest Gamma_d for which
    :func:`delayed_spectral_radius` at ``delay`` periods stays at 1 along
    the ``trajectory`` samples (Q, V, A)), bisected on a log scale.
    ``delay``: periods (an int), or a SensorsConfig (the loop of
    :func:`sensed_spectral_radius`)."""
    from drakeft import stability

    g = stability.default_gains(
        model, period, trajectory=None, damping_step_ratio_at_ready=ratio
    )
    K1, K2 = np.asarray(g.K1, float), np.asarray(g.K2, float)
    K = K1 + K2 / boundary_layer
    Q, V, A = trajectory
    cap = stability.MAX_ADAPTATION_GAIN
    margin = stability.ADAPTATION_MARGIN
    D = delay

    if isinstance(D, int):
        radius, loop = delayed_spectral_radius, f"d = {D} periods"
    else:
        radius, loop = sensed_spectral_radius, "reading the declared sensors, periods"

    def stable(G):
        r = radius(model, K, G, period, Q, V, A, D)
        return r <= 1.0 + stability.RADIUS_TOLERANCE

    if stable(cap / margin):
        boundary = cap / margin
    else:
        lo, hi = math.log(1e-6), math.log(cap / margin)
        if not stable(1e-6):
            raise ValueError(
                f"robot {model.name}: the delayed sampled loop ({loop} of "
                f"{period:g} s) is unstable even with Gamma_d = 1e-6; set K1, K2 "
                "and adaptation_gain"
            )
        for _ in range(16):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if stable(math.exp(mid)) else (lo, mid)
        boundary = math.exp(lo)
    gamma = min(cap, margin * boundary)
    return g, K1, K2, float(gamma), boundary


_SENSED_CACHE: dict = {}


def _sensors_key(sensors) -> tuple:
    return (
        repr(sensors.velocity),
        float(sensors.velocity_time_constant),
        int(sensors.delay_steps),
        int(sensors.jitter_steps),
    )


def sensed_gains(config, robot) -> tuple:
    """(K1, K2, Gamma_d, "sensor-rule", note): the delay-aware rule (module
    docstring) for a controller that reads the declared ``config.sensors``.

    Raises:
        ConfigError: the sensors' delay leaves a bandwidth below lambda.
    """
    from drakeft import stability
    from drakeft.excitation import FourierExcitation
    from drakeft.experiments.dynamic.config import AdaptiveFiniteTime, excitation_path
    from drakeft.experiments.robot import robot_key

    c = config.controller
    eps = c.boundary_layer if isinstance(c, AdaptiveFiniteTime) else None
    eps = stability.BOUNDARY_LAYER if eps is None else float(eps)
    h = config.time_step
    path = excitation_path(config)
    key = (
        robot_key(robot.model.config), h, str(path), eps, float(config.lambda_),
        _sensors_key(config.sensors),
    )  # fmt: skip
    if key in _SENSED_CACHE:
        K1, K2, gamma, note = _SENSED_CACHE[key]
        return K1.copy(), K2.copy(), gamma, "sensor-rule", note
    model = robot.model
    limit, D = sensed_delay_limit(config.sensors, h)
    d_eq = equivalent_delay(limit)
    ratio = stability.READY_DAMPING_STEP_RATIO * limit / delay_limit(0)
    M = model.mass_matrix(model.q_ready)
    excitation = FourierExcitation.load(path)
    t = np.linspace(0.0, excitation.period, SAMPLES, endpoint=False)
    g = stability.default_gains(
        model, h, trajectory=None, damping_step_ratio_at_ready=ratio
    )
    omega = float(g.K1[0]) / (2.0 * float(M[0, 0]))
    s = config.sensors
    what = (
        f"velocity {s.velocity!r} (tau {s.velocity_time_constant:g} s), "
        f"delay_steps {s.delay_steps}, jitter_steps {s.jitter_steps}"
    )
    if omega < config.lambda_:
        raise ConfigError(
            None,
            "sensors",
            f"the controller reads sensors ({what}) whose delay limits the "
            f"damping step ratio to {limit:.3g} (positions {D} periods late): the "
            f"default gains would have a bandwidth of {omega:.3g} rad/s, below "
            f"lambda = {config.lambda_:g} 1/s; set K1, controller.K2 and "
            "controller.adaptation_gain, or reduce sensors.delay_steps, "
            "jitter_steps, velocity_time_constant, or controller_sensors: false",
        )
    g, K1, K2, gamma, boundary = delay_derated_gains(
        model, h, excitation.evaluate_batch(t), eps, config.sensors, ratio
    )
    note = (
        f"sensor rule: {g.note.split(', Gamma_d')[0]}; damping step ratio at "
        f"ready {ratio:.3g} = {stability.READY_DAMPING_STEP_RATIO:g} L_s/L(0), "
        f"L_s = {limit:.4g} the limit of the loop reading {what} (positions "
        f"{D} periods late, equivalent delay {d_eq} periods); Gamma_d = "
        f"min({stability.MAX_ADAPTATION_GAIN:g}, {stability.ADAPTATION_MARGIN:g} x "
        f"the boundary {boundary:.4g} of the sampled loop reading those sensors "
        f"on {SAMPLES} samples)"
    )
    _SENSED_CACHE[key] = (K1, K2, gamma, note)
    return K1.copy(), K2.copy(), gamma, "sensor-rule", note
