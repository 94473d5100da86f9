"""Stability numerics of the sampled adaptive loop, and default gains for any arm.

Layer: numerics. Imports nothing from drakeft's systems or experiments; takes a
MultibodyPlant (or a :class:`drakeft.robots.RobotModel`, which holds one), an
:class:`~drakeft.dynamics.InertialRegressor`, a
:class:`~drakeft.dynamics.BaseParameters`, gains, the control period and a
trajectory given as samples (Q, V, A), each (K, N).

The controller of eq. (27) applies tau = Y_r Phi_hat - K1 e_s - tau_r with
e_s = qdot - qdot_r (rad/s), held over each control period h (zero-order hold).
Inside the boundary layer (|e_s| < epsilon) the robust term tau_r = K2 e_s/eps
is a damping too, so the loop's damping is K = K1 + K2/epsilon (N m s/rad).
Frozen at one sample (M, S_r constant, C neglected), one control step is

    e_k+1    = e_k + h M^-1 (-K e_k + S_r dPhi_k+1),
    dPhi_k+1 = dPhi_k - h Gamma_d S_r^T e_k,                              (*)

(Phi_hat first, then tau with it: the controllers' ordering). Two numbers
bound it:

- the damping step ratio h lambda_max(M^-1 K): the explicit damping alone is
  stable below 2 (``damping_step_ratio``);
- the adaptation step ratio h^2 Gamma_d lambda_max(S_r^T M^-1 S_r): the
  squared sampled frequency of the e <-> dPhi oscillation (``adaptation_step_ratio``).

``closed_loop_spectral_radius`` is the largest |eigenvalue| of (*) over the
samples. Parameter directions S_r cannot see have eigenvalue exactly 1, so the
loop is stable when the radius is 1 up to round-off, and diverges above.

:func:`default_gains` is the rule that gives gains for any arm from its model
and the control period (see there).
"""

import dataclasses
import math

import numpy as np
from pydrake.multibody.plant import MultibodyPlant

__all__ = [
    "ControlGains",
    "adaptation_step_ratio",
    "closed_loop_spectral_radius",
    "damping_step_ratio",
    "damping_step_ratio_batch",
    "default_gains",
    "mass_matrices",
    "loop_damping",
    "stable_adaptation_gain",
]


@dataclasses.dataclass
class ControlGains:
    """Gains of the FT controller (27), (29), in the joint order of the model.

    Attributes:
        K1: damping on e_s (N m s/rad), N entries.
        K2: robust-term gains (N m), N entries.
        adaptation_gain: Gamma_d of (29).
        boundary_layer: epsilon (rad/s) of the boundary-layer robust term, or 0
            for none (then K2 adds no damping to the sampled loop).
        lambda_: lambda of (25) (1/s).
        note: how they were obtained.
    """

    K1: list[float] = dataclasses.field(default_factory=list)
    K2: list[float] = dataclasses.field(default_factory=list)
    adaptation_gain: float = 20.0
    boundary_layer: float = 0.5
    lambda_: float = 5.0
    note: str = ""


def _plant_of(plant_or_model) -> MultibodyPlant:
    plant = getattr(plant_or_model, "plant", plant_or_model)
    if not isinstance(plant, MultibodyPlant) or not plant.is_finalized():
        raise ValueError(
            "expected a finalized MultibodyPlant or a RobotModel, got "
            f"{type(plant_or_model).__name__}"
        )
    return plant


def _samples(Q, V=None, A=None):
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    V = np.zeros_like(Q) if V is None else np.atleast_2d(np.asarray(V, dtype=float))
    A = np.zeros_like(Q) if A is None else np.atleast_2d(np.asarray(A, dtype=float))
    if Q.shape != V.shape or Q.shape != A.shape:
        raise ValueError(
            f"Q, V, A must have the same shape (K, N), got {Q.shape}, {V.shape}, "
            f"{A.shape}"
        )
    if not (np.isfinite(Q).all() and np.isfinite(V).all() and np.isfinite(A).all()):
        raise ValueError("the trajectory samples must be finite")
    return Q, V, A


def _check_time_step(time_step: float) -> float:
    if not (math.isfinite(time_step) and time_step > 0):
        raise ValueError(f"time_step must be finite and > 0, got {time_step}")
    return float(time_step)


def _gains_vector(name: str, x, n: int, allow_zero: bool) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.shape != (n,):
        raise ValueError(f"{name} must have {n} entries, got shape {x.shape}")
    if not np.isfinite(x).all() or np.any(x < 0) or (not allow_zero and np.any(x == 0)):
        raise ValueError(f"{name} must be finite and {'>=' if allow_zero else '>'} 0")
    return x


def loop_damping(gains: ControlGains) -> np.ndarray:
    """K = K1 + K2/epsilon (N m s/rad): the damping of the sampled loop inside
    the boundary layer (K1 alone without one)."""
    K1 = np.asarray(gains.K1, dtype=float)
    K2 = np.asarray(gains.K2, dtype=float)
    if gains.boundary_layer > 0:
        return K1 + K2 / gains.boundary_layer
    return K1


def damping_step_ratio(plant_or_model, gains, positions, time_step: float):
    """h lambda_max(M(q)^-1 diag(gains)) at each row of ``positions`` (K, N).

    For a sampled damping -K qdot with zero-order hold this is the per-step
    contraction factor's distance from 1; the explicit loop is stable only below 2.

    Args:
        plant_or_model: a finalized MultibodyPlant holding only the arm, or a
            RobotModel.
        gains: K (N m s/rad), N entries (e.g. ``loop_damping(gains)``).
        positions: (K, N) joint positions (rad).
        time_step: h (s).
    """
    plant = _plant_of(plant_or_model)
    h = _check_time_step(time_step)
    Q = np.atleast_2d(np.asarray(positions, dtype=float))
    n = plant.num_velocities()
    k_half = np.sqrt(_gains_vector("gains", gains, n, allow_zero=True))
    context = plant.CreateDefaultContext()
    out = np.empty(len(Q))
    for i, q in enumerate(Q):
        plant.SetPositions(context, q)
        Minv = np.linalg.inv(plant.CalcMassMatrix(context))
        A = k_half[:, None] * Minv * k_half[None, :]
        out[i] = h * np.linalg.eigvalsh(0.5 * (A + A.T))[-1]
    return out


def _frozen(plant, regressor, base, Q, V, A):
    """Yields (M^-1, S_r) at each sample (S_r the Slotine-Li regressor with
    v_r = v, the base columns if base is given)."""
    context = plant.CreateDefaultContext()
    S_all = regressor.slotine_li_batch(Q, V, V, A)
    for q, S in zip(Q, S_all, strict=True):
        plant.SetPositions(context, q)
        Minv = np.linalg.inv(plant.CalcMassMatrix(context))
        yield Minv, (base.reduce(S) if base is not None else S)


def adaptation_step_ratio(
    plant_or_model, regressor, base, adaptation_gain: float, time_step: float, Q, V, A
) -> np.ndarray:
    """h^2 Gamma_d lambda_max(S_r^T M^-1 S_r) at each sample: the squared sampled
    frequency (rad per step)^2 of the e_s <-> Phi_hat loop of (*)."""
    plant = _plant_of(plant_or_model)
    h = _check_time_step(time_step)
    Q, V, A = _samples(Q, V, A)
    out = np.empty(len(Q))
    for i, (Minv, S) in enumerate(_frozen(plant, regressor, base, Q, V, A)):
        L = np.linalg.cholesky(0.5 * (Minv + Minv.T))
        G = L.T @ S
        out[i] = h * h * adaptation_gain * np.linalg.eigvalsh(G @ G.T)[-1]
    return out


def closed_loop_spectral_radius(
    plant_or_model,
    regressor,
    base,
    gains: ControlGains,
    time_step: float,
    Q,
    V,
    A,
    return_all: bool = False,
):
    """Largest spectral radius of the sampled FT closed loop (*) over samples.

    Args:
        plant_or_model: a finalized MultibodyPlant holding only the arm, or a
            RobotModel.
        regressor: the arm's InertialRegressor.
        base: its BaseParameters (None: all 10 N parameters, the "no MR" loop).
        gains: ControlGains (K = loop_damping(gains), Gamma_d).
        time_step: control period h (s).
        Q, V, A: (K, N) samples of q_d, qdot_d, qddot_d along the trajectory.
        return_all: also return the radius per sample.

    Returns:
        max radius (> 1 means the sampled adaptive loop diverges), and the per-
        sample radii if ``return_all``.
    """
    plant = _plant_of(plant_or_model)
    h = _check_time_step(time_step)
    Q, V, A = _samples(Q, V, A)
    n = plant.num_velocities()
    K = _gains_vector("K1 + K2/epsilon", loop_damping(gains), n, allow_zero=False)
    G = float(gains.adaptation_gain)
    if not (math.isfinite(G) and G >= 0):
        raise ValueError(f"adaptation_gain must be finite and >= 0, got {G}")
    radii = np.empty(len(Q))
    for i, (Minv, S) in enumerate(_frozen(plant, regressor, base, Q, V, A)):
        p = S.shape[1]
        M = np.zeros((n + p, n + p))
        M[:n, :n] = np.eye(n) - h * Minv * K[None, :] - h * h * G * Minv @ S @ S.T
        M[:n, n:] = h * Minv @ S
        M[n:, :n] = -h * G * S.T
        M[n:, n:] = np.eye(p)
        radii[i] = np.abs(np.linalg.eigvals(M)).max()
    worst = float(radii.max())
    return (worst, radii) if return_all else worst


#: Constants of the default-gains rule (see default_gains).
READY_DAMPING_STEP_RATIO = 0.4
ROBUST_FRACTION = 0.08
BOUNDARY_LAYER = 0.5
MAX_ADAPTATION_GAIN = 20.0
ADAPTATION_MARGIN = 0.5
#: |eigenvalue| above 1 + this is unstable (the unobservable directions give
#: exactly 1, up to round-off ~1e-15).
RADIUS_TOLERANCE = 1e-9
LAMBDA = 5.0


def stable_adaptation_gain(
    plant_or_model,
    gains: ControlGains,
    time_step: float,
    Q,
    V,
    A,
    upper: float = 2 * MAX_ADAPTATION_GAIN,
    lower: float = 1e-6,
    iterations: int = 24,
    base=None,
    regressor=None,
) -> float:
    """The largest Gamma_d <= ``upper`` for which the sampled loop (*) with
    ``gains``' damping is stable (radius <= 1 + RADIUS_TOLERANCE) at every sample,
    by bisection on log Gamma_d (relative accuracy (upper/lower)^(2^-iterations)).

    Uses ``plant_or_model.regressor`` and ``.base`` unless given.

    Raises:
        ValueError: the loop is unstable even at ``lower`` (the damping itself is
            too large for the time step somewhere along the trajectory).
    """
    regressor = regressor or plant_or_model.regressor
    base = base or plant_or_model.base

    def stable(G):
        g = dataclasses.replace(gains, adaptation_gain=G)
        r = closed_loop_spectral_radius(
            plant_or_model, regressor, base, g, time_step, Q, V, A
        )
        return r <= 1.0 + RADIUS_TOLERANCE

    if stable(upper):
        return float(upper)
    if not stable(lower):
        K = loop_damping(gains)
        ratio = damping_step_ratio(plant_or_model, K, Q, time_step).max()
        where = f"the sampled loop is unstable at h = {time_step:g} s even with "
        where += f"Gamma_d = {lower:g}"
        if ratio >= 2:
            raise ValueError(
                f"{where}: the damping step ratio h lambda_max(M^-1 K) reaches "
                f"{ratio:.3g} along the trajectory (must stay below 2; lower K1 or "
                "the time step)"
            )
        adaptation = adaptation_step_ratio(
            plant_or_model, regressor, base, lower, time_step, Q, V, A
        ).max()
        raise ValueError(
            f"{where}: the damping is stable (h lambda_max(M^-1 K) = {ratio:.3g}, "
            "below 2), but the adaptation step ratio h^2 Gamma_d lambda_max(S_r^T "
            f"M^-1 S_r) reaches {adaptation:.3g} along the trajectory; lower the "
            "time step"
        )
    lo, hi = math.log(lower), math.log(upper)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if stable(math.exp(mid)):
            lo = mid
        else:
            hi = mid
    return float(math.exp(lo))


def default_gains(
    model,
    time_step: float,
    trajectory=None,
    *,
    damping_step_ratio_at_ready: float = READY_DAMPING_STEP_RATIO,
    robust_fraction: float = ROBUST_FRACTION,
    boundary_layer: float = BOUNDARY_LAYER,
    max_adaptation_gain: float = MAX_ADAPTATION_GAIN,
    margin: float = ADAPTATION_MARGIN,
    lambda_: float = LAMBDA,
) -> ControlGains:
    """The default FT gains of an arm, from its model and the control period.

    The rule (every constant is an argument):

    - K1 = 2 omega_b diag(M(q_ready)): a damping that gives every joint, seen
      alone at the ready pose, the bandwidth omega_b (rad/s) with e_s decaying as
      exp(-2 omega_b t) for M diagonal;
    - K2 = robust_fraction K1 (0.08: the ratio of the paper's Baxter gains,
      0.075 to 0.12), with the boundary layer epsilon = 0.5 rad/s (the paper
      experiment's), so the loop damping is K = (1 + 0.08/0.5) K1 = 1.16 K1;
    - omega_b is the largest bandwidth with h lambda_max(M(q_ready)^-1 K) =
      ``damping_step_ratio_at_ready`` (0.5, a factor 4 below the explicit limit
      of 2, to leave room for the poses the trajectory reaches, where M^-1
      changes; ``closed_loop_spectral_radius`` checks them):
      omega_b = 0.5 / (2 h 1.16 lambda_max(M_r^-1 diag M_r));
    - Gamma_d = min(20, 0.5 Gamma_max) with Gamma_max the largest Gamma_d for
      which ``closed_loop_spectral_radius`` stays at 1 along the trajectory
      samples, if given (``stable_adaptation_gain``: a margin of 2 on the
      adaptation gain), else 20 (the paper's value). For scale: the paper's
      Baxter loop at 2 kHz has h^2 Gamma_d lambda_max(S_r^T M^-1 S_r) = 3.0 and
      is stable (radius 1) only thanks to its damping;
    - lambda = 5 1/s.

    Args:
        model: a RobotModel (uses plant, q_ready, regressor, base).
        time_step: control period h (s).
        trajectory: optional (Q, V, A) samples of the reference, each (K, N).

    Returns:
        ControlGains (with a note that says how they were computed).
    """
    h = _check_time_step(time_step)
    if not (0 < damping_step_ratio_at_ready < 2):
        raise ValueError(
            "damping_step_ratio_at_ready must be in (0, 2), got "
            f"{damping_step_ratio_at_ready}"
        )
    if robust_fraction < 0 or boundary_layer <= 0 or max_adaptation_gain < 0:
        raise ValueError(
            "robust_fraction >= 0, boundary_layer > 0, max_adaptation_gain >= 0 "
            f"required, got {robust_fraction}, {boundary_layer}, {max_adaptation_gain}"
        )
    M = model.mass_matrix(model.q_ready)
    d = np.diag(M).copy()
    scale = 1.0 + robust_fraction / boundary_layer
    # lambda_max(M^-1 diag M) = 1 / lambda_min(D^-1/2 M D^-1/2)
    s = 1.0 / np.sqrt(d)
    coupling = 1.0 / np.linalg.eigvalsh(s[:, None] * M * s[None, :])[0]
    omega = damping_step_ratio_at_ready / (2.0 * h * scale * coupling)
    K1 = 2.0 * omega * d
    K2 = robust_fraction * K1
    gamma = max_adaptation_gain
    note = (
        f"default_gains: omega_b = {omega:.4g} rad/s (h = {h:g} s, coupling "
        f"lambda_max(M^-1 diag M) = {coupling:.4g} at q_ready), K2 = "
        f"{robust_fraction:g} K1, epsilon = {boundary_layer:g} rad/s"
    )
    if trajectory is not None:
        Q, V, A = _samples(*trajectory)
        gains = ControlGains(K1.tolist(), K2.tolist(), 0.0, boundary_layer)
        boundary = stable_adaptation_gain(
            model, gains, h, Q, V, A, upper=max_adaptation_gain / margin
        )
        gamma = min(max_adaptation_gain, margin * boundary)
        note += (
            f", Gamma_d = min({max_adaptation_gain:g}, {margin:g} x the stability "
            f"boundary {boundary:.4g} of closed_loop_spectral_radius on "
            f"{len(Q)} samples)"
        )
    else:
        note += f", Gamma_d = {gamma:g} (no trajectory given)"
    return ControlGains(
        K1=K1.tolist(),
        K2=K2.tolist(),
        adaptation_gain=float(gamma),
        boundary_layer=float(boundary_layer),
        lambda_=float(lambda_),
        note=note,
    )


def mass_matrices(regressor, phi, Q) -> np.ndarray:
    """M(q) at each row of Q (K, N) -> (K, N, N), from the regressor alone:
    column j is S(q, 0, e_j) Phi - S(q, 0, 0) Phi (one batched numba call)."""
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    k, n = Q.shape
    E = np.vstack([np.zeros((1, n)), np.eye(n)])  # (n + 1, n)
    QQ = np.repeat(Q, n + 1, axis=0)
    AA = np.tile(E, (k, 1))
    tau = (regressor.regressor_batch(QQ, np.zeros_like(QQ), AA) @ phi).reshape(
        k, n + 1, n
    )
    return np.transpose(tau[:, 1:, :] - tau[:, :1, :], (0, 2, 1))


def damping_step_ratio_batch(M: np.ndarray, gains, time_step: float) -> np.ndarray:
    """h lambda_max(M_k^-1 diag(gains)) for a stack of mass matrices (K, N, N):
    h / lambda_min(K^-1/2 M K^-1/2), without inverting M."""
    h = _check_time_step(time_step)
    n = M.shape[-1]
    s = 1.0 / np.sqrt(_gains_vector("gains", gains, n, allow_zero=False))
    B = s[None, :, None] * M * s[None, None, :]
    return h / np.linalg.eigvalsh(0.5 * (B + np.swapaxes(B, 1, 2)))[:, 0]
