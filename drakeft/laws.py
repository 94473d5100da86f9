"""Discrete-time steps of the paper's normalized (sign-like) adaptation laws.

Two laws of the paper have a unit-vector right-hand side:

- the kinematic law (12), written with the sign that converges
  (P = T - D theta_hat, theta_tilde = theta_hat - theta):

      theta_hat_dot = Gamma P / ||P||,

- the leakage term of the dynamic adaptation law (29), with the sign that pulls
  Phi_hat toward Q B_c (derived from Appendix B; the printed sign pushes away):

      Phi_hat_dot = -Gamma_d (S_r^T e_s + (Phi_hat - QB) / ||Phi_hat - QB||).

Explicit Euler on such laws never settles: it chatters with a step of
h Gamma. The implicit (backward-Euler) discretization of the set-valued law is
chattering-free (Acary and Brogliato, 2010) and, for both laws, has a closed form
or a scalar root; see each function. All functions are plain numpy, take a scalar
positive gain and a positive time step h (s), and return a new array. Their
numba kernels are in drakeft.kernels.laws (``symmetric_eigh`` is re-exported).

Layer: numerics. Imports drakeft.kernels only.
"""

from __future__ import annotations

import math

import numpy as np

from drakeft.kernels.laws import kinematic_step_implicit_kernel, symmetric_eigh

__all__ = [
    "kinematic_step_explicit",
    "kinematic_step_implicit",
    "leakage_step_explicit",
    "leakage_step_implicit",
    "gradient_step_implicit",
    "symmetric_eigh",
    "ft_sampled_closed_loop_matrix",
]


def _check_gain_step(gain: float, time_step: float, gain_name: str = "gain") -> float:
    gain = float(gain)
    time_step = float(time_step)
    if not (math.isfinite(gain) and gain > 0):
        raise ValueError(f"{gain_name} must be finite and > 0, got {gain}")
    if not (math.isfinite(time_step) and time_step > 0):
        raise ValueError(f"time_step must be finite and > 0, got {time_step}")
    return gain * time_step


def _check_DT(theta, D, T):
    theta = np.asarray(theta, dtype=float)
    D = np.asarray(D, dtype=float)
    T = np.asarray(T, dtype=float)
    n = theta.shape[0] if theta.ndim == 1 else -1
    if theta.ndim != 1 or D.shape != (n, n) or T.shape != (n,):
        raise ValueError(
            f"expected theta (h,), D (h, h), T (h,); got theta {theta.shape}, "
            f"D {D.shape}, T {T.shape}"
        )
    return theta, D, T


def kinematic_step_explicit(theta, D, T, gain: float, time_step: float) -> np.ndarray:
    """One explicit-Euler step of eq. (12) with the converging sign.

        P_k = T - D theta_k,
        theta_{k+1} = theta_k + h Gamma P_k / ||P_k||   (theta_k if P_k = 0).

    It moves exactly h Gamma per step while P != 0, so it chatters around the
    solution with an amplitude of order h Gamma.

    Args:
        theta: current estimate theta_k (h,), m.
        D: auxiliary matrix of eq. (10) (h, h), symmetric positive semi-definite.
        T: auxiliary vector of eq. (10) (h,).
        gain: Gamma (m/s), > 0.
        time_step: h (s), > 0.
    """
    c = _check_gain_step(gain, time_step)
    theta, D, T = _check_DT(theta, D, T)
    P = T - D @ theta
    norm = math.sqrt(float(P @ P))
    if norm == 0.0 or not math.isfinite(norm):
        return theta.copy()
    return theta + (c / norm) * P


def kinematic_step_implicit(theta, D, T, gain: float, time_step: float) -> np.ndarray:
    """One backward-Euler (implicit, chattering-free) step of eq. (12).

    Solves for theta_{k+1} the inclusion

        theta_{k+1} - theta_k in h Gamma Sgn(z),  z = T - D theta_{k+1},

    where Sgn(z) = z/||z|| for z != 0 and the unit ball for z = 0. With
    c = h Gamma, P_k = T - D theta_k and D = V diag(lambda) V^T, p = V^T P_k:

    - if P_k is in range(D) and ||D^+ P_k|| <= c, then z = 0 is reachable and
      theta_{k+1} = theta_k + D^+ P_k (= D^-1 T when D is invertible);
    - otherwise theta_{k+1} = theta_k + c (s I + c D)^-1 P_k, where s = ||z|| > 0
      is the unique root of the scalar secular equation
      sum_i p_i^2 / (s + c lambda_i)^2 = 1 (so the step has norm exactly c).
      It is found by Newton's method on psi(s) = g(s)^(-1/2) - 1, which is
      increasing and concave (as in More-Sorensen), started at a lower bound,
      so the iterates increase monotonically to the root.

    If T = D theta (exact data), then theta_{k+1} - theta = s (s I + c D)^-1
    (theta_k - theta): ||theta_tilde|| is non-increasing at every step.
    A non-finite P_k leaves theta unchanged.

    Args:
        theta: current estimate theta_k (h,), m.
        D: auxiliary matrix of eq. (10) (h, h), symmetric positive semi-definite.
        T: auxiliary vector of eq. (10) (h,).
        gain: Gamma (m/s), > 0.
        time_step: h (s), > 0.

    Returns:
        theta_{k+1} (h,), m.
    """
    c = _check_gain_step(gain, time_step)
    theta, D, T = _check_DT(theta, D, T)
    D = np.ascontiguousarray(0.5 * (D + D.T))
    lam, V = symmetric_eigh(D)
    return kinematic_step_implicit_kernel(theta, D, T, c, lam, V)


def gradient_step_implicit(theta, R, y, gain: float, time_step: float) -> np.ndarray:
    """One backward-Euler step of theta_dot = Gamma_g R^T (y - R theta).

        theta_{k+1} = (I + h Gamma_g R^T R)^-1 (theta_k + h Gamma_g R^T y).

    Unconditionally stable for any gain (the explicit step needs
    h Gamma_g ||R||^2 < 2), so a gain sweep is not limited by the step size.

    Args:
        theta: theta_k (h,).
        R: regressor (m, h), e.g. the filtered regressor R_f.
        y: measurement (m,), e.g. the filtered velocity xdot_f.
        gain: Gamma_g, > 0.
        time_step: h (s), > 0.
    """
    c = _check_gain_step(gain, time_step)
    theta = np.asarray(theta, dtype=float)
    R = np.asarray(R, dtype=float)
    y = np.asarray(y, dtype=float)
    if theta.ndim != 1 or R.shape != (y.shape[0], theta.shape[0]) or y.ndim != 1:
        raise ValueError(
            f"expected theta (h,), R (m, h), y (m,); got theta {theta.shape}, "
            f"R {R.shape}, y {y.shape}"
        )
    A = np.eye(theta.shape[0]) + c * (R.T @ R)
    return np.linalg.solve(A, theta + c * (R.T @ y))


def _check_leakage(phi, drive, target):
    phi = np.asarray(phi, dtype=float)
    drive = np.asarray(drive, dtype=float)
    target = np.asarray(target, dtype=float)
    if phi.ndim != 1 or drive.shape != phi.shape or target.shape != phi.shape:
        raise ValueError(
            f"phi, drive and target must be equal-length vectors; got {phi.shape}, "
            f"{drive.shape}, {target.shape}"
        )
    return phi, drive, target


def leakage_step_explicit(
    phi, drive, target, gain: float, time_step: float
) -> np.ndarray:
    """One explicit-Euler step of the leakage law (29), corrected sign.

        Phi_{k+1} = Phi_k - h Gamma_d (drive + (Phi_k - QB)/||Phi_k - QB||),

    with the normalized term taken as 0 when Phi_k = QB. It chatters around QB
    with a step of h Gamma_d.

    Args:
        phi: Phi_hat_k (n,).
        drive: the gradient term S_r^T e_s (n,) of (29).
        target: Q B_c (n,), the point the leakage pulls toward.
        gain: Gamma_d, > 0.
        time_step: h (s), > 0.
    """
    c = _check_gain_step(gain, time_step, "gain (Gamma_d)")
    phi, drive, target = _check_leakage(phi, drive, target)
    e = phi - target
    norm = math.sqrt(float(e @ e))
    if norm > 0.0:
        return phi - c * drive - (c / norm) * e
    return phi - c * drive


def leakage_step_implicit(
    phi, drive, target, gain: float, time_step: float
) -> np.ndarray:
    """One backward-Euler (chattering-free) step of the leakage law (29).

    Solves Phi_{k+1} = Phi_k - h Gamma_d (drive + Sgn(Phi_{k+1} - QB)) in closed
    form (the gradient term is taken explicitly, the set-valued term implicitly):

        y = Phi_k - h Gamma_d drive,
        Phi_{k+1} = QB + max(0, 1 - h Gamma_d / ||y - QB||) (y - QB).

    Once the gradient term vanishes, Phi_hat reaches QB exactly and stays there.

    Args:
        phi: Phi_hat_k (n,).
        drive: the gradient term S_r^T e_s (n,) of (29).
        target: Q B_c (n,).
        gain: Gamma_d, > 0.
        time_step: h (s), > 0.

    Returns:
        Phi_hat_{k+1} (n,).
    """
    c = _check_gain_step(gain, time_step, "gain (Gamma_d)")
    phi, drive, target = _check_leakage(phi, drive, target)
    e = phi - c * drive - target
    norm = math.sqrt(float(e @ e))
    if norm <= c:
        return target.copy()
    return target + (1.0 - c / norm) * e


def ft_sampled_closed_loop_matrix(
    M,
    S_r,
    damping,
    adaptation_gain: float,
    time_step: float,
    discretization: str = "explicit",
    inertia_model=None,
    inertia_floor: float = 0.5,
    floor_damping=None,
) -> np.ndarray:
    """One-step matrix A of the sampled FT loop (27), (29), frozen at one state.

    With M, S_r frozen, C neglected, the leakage of (29) left out (it is a
    bounded pull toward Q B_c, not a feedback of e_s) and x = [e_s; Phi_hat -
    Phi_r], the loop of one control step is x_k+1 = A x_k. With h = time_step,
    G = adaptation_gain, D = diag(damping) (K1, plus K2/epsilon inside the
    boundary layer):

    - ``"explicit"`` (drakeft.online.controllers; Phi_hat_k+1 first, then tau_k):

          e_k+1 = e_k + h M^-1 (-(D + h G S_r S_r^T) e_k + S_r dPhi_k),
          dPhi_k+1 = dPhi_k - h G S_r^T e_k;

    - ``"sample_rate_aware"`` (drakeft.online.controllers): the damping acts on
      the predicted error e_D = P1 e_k and the gradient term on e_G = P2 e_k,

          P1 = (M_hat + h D)^-1 M_hat,  P2 = (M_hat + h^2 G S_r S_r^T)^-1 M_hat P1,
          e_k+1 = e_k + h M^-1 (-D P1 e_k - h G S_r S_r^T P2 e_k + S_r dPhi_k),
          dPhi_k+1 = dPhi_k - h G S_r^T P2 e_k,

      with M_hat = inertia_model (M if None: a converged target or an exact
      prior; zeros: no inertia knowledge) + inertia_floor h diag(floor_damping)
      (floor_damping = damping if None; the controllers use K1).

    Spectral radius > 1 means the sampled loop diverges; parameter directions
    that S_r does not see have eigenvalue exactly 1. P1 = P2 = I (M_hat ->
    infinity) gives the explicit matrix.

    Args:
        M: mass matrix (N, N), kg m^2.
        S_r: Slotine-Li regressor (N, P) at the state.
        damping: (N,) N m s/rad.
        adaptation_gain: Gamma_d, > 0.
        time_step: h (s), > 0.

    Returns:
        A (N + P, N + P).
    """
    M = np.asarray(M, dtype=float)
    S = np.asarray(S_r, dtype=float)
    n = M.shape[0]
    if M.shape != (n, n) or S.ndim != 2 or S.shape[0] != n:
        raise ValueError(f"expected M (N, N) and S_r (N, P); got {M.shape}, {S.shape}")
    K = np.asarray(damping, dtype=float)
    if K.shape != (n,):
        raise ValueError(f"damping must have {n} entries, got shape {K.shape}")
    c = _check_gain_step(adaptation_gain, time_step, "adaptation_gain")
    h = float(time_step)
    p = S.shape[1]
    SS = S @ S.T
    D = np.diag(K)
    if discretization == "explicit":
        P1 = P2 = np.eye(n)
    elif discretization == "sample_rate_aware":
        floor = K if floor_damping is None else np.asarray(floor_damping, float)
        Mh = M if inertia_model is None else np.asarray(inertia_model, float)
        Mh = Mh + float(inertia_floor) * h * np.diag(floor)
        P1 = np.linalg.solve(Mh + h * D, Mh)
        P2 = np.linalg.solve(Mh + (h * c) * SS, Mh @ P1)
    else:
        raise ValueError(
            "discretization must be 'explicit' or 'sample_rate_aware', got "
            f"{discretization!r}"
        )
    Minv = np.linalg.inv(M)
    A = np.zeros((n + p, n + p))
    A[:n, :n] = np.eye(n) - h * Minv @ (D @ P1 + c * SS @ P2)
    A[:n, n:] = h * Minv @ S
    A[n:, :n] = -c * S.T @ P2
    A[n:, n:] = np.eye(p)
    return A
