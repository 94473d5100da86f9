"""Offline batch least squares of the kinematic chains and the measurements
they take (the floor of the online estimators).

Layer: numerics.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "batch_least_squares",
    "batch_ls_final_abs_error",
    "position_measurements",
    "velocity_unidentifiable",
]


def batch_least_squares(W, y) -> np.ndarray:
    """Offline least squares theta = argmin sum_k ||y_k - W_k theta||^2.

    The statistical floor of the online kinematic estimators on the same data:
    for the position form, W_k = W(q_k) and y_k = x_k - x0(q_k) (the
    ``batch_ls_final_abs_error`` of a run is |theta_LS - theta|). Solved by a QR
    factorization of the stacked regressor (lstsq), not the normal equations.

    Args:
        W: regressors (K, m, h) (or the stacked (K m, h)).
        y: measurements (K, m) (or (K m,)).

    Returns:
        theta_LS (h,).
    """
    W = np.asarray(W, dtype=float)
    y = np.asarray(y, dtype=float)
    if W.ndim == 3:
        W = W.reshape(-1, W.shape[-1])
    if W.ndim != 2 or y.size != W.shape[0]:
        raise ValueError(
            f"W must be (K, m, h) or (K m, h) and y (K, m) to match; got W "
            f"{np.shape(W)} and y {y.shape}"
        )
    y = y.reshape(-1)
    finite = np.isfinite(W).all(axis=1) & np.isfinite(y)
    if not finite.any():
        raise ValueError("no finite sample in W and y")
    theta, _, rank, _ = np.linalg.lstsq(W[finite], y[finite], rcond=None)
    if rank < W.shape[1]:
        raise ValueError(
            f"the data do not excite every parameter: rank {rank} < {W.shape[1]}"
        )
    return theta


def batch_ls_final_abs_error(chain, Q, X) -> np.ndarray:
    """|theta_LS - theta| (h,), m: the kinematic runs' ``batch_ls_final_abs_error``.

    theta_LS is :func:`batch_least_squares` on every logged sample of the run
    (the joint positions Q (K, N) the regressor saw and the measured
    end-effector positions X (K, 3) the estimator saw, noise included): the
    statistical floor of any estimator fed the same measurements.

    To log exactly the samples a discrete estimator reads, log its inputs
    through a ``ZeroOrderHold(time_step, size)`` (row k + 1 of that log is what
    the update at t_k read): a logger on the ports themselves shows a discrete
    MultibodyPlant's state one step later than the discrete blocks read it, and
    a RandomSource's noise not (measured with drake 1.51), so q and the noisy x
    would be mispaired. benchmarks/kinematic_position_noise.py does this.
    """
    W, y = position_measurements(chain, Q, X)
    return np.abs(batch_least_squares(W, y) - chain.theta)


def velocity_unidentifiable(
    chain, num_samples: int = 100, seed: int = 0, rtol: float = 1e-8
) -> tuple[str, ...]:
    """Names of the parameters that no velocity measurement can identify.

    The filtered (velocity) form of law (12) sees theta only through
    pdot_0E = R(q, qdot) theta + v0 = d/dt (W(q) theta + x0), i.e. through the
    differences W(q) theta - W(q') theta. Its unidentifiable directions are the
    null space of the stacked W(q_k) - W(q_0) over random q_k (uniform in
    [-pi, pi]): on a JointFrameChain the translations that no joint moves (the
    base translation and, along the first joint's axis, the sum of the first
    offsets). A parameter is named when that null space has a component on it
    larger than ``rtol`` (relative to the largest singular value, as for the
    rank). Baxter's DH lengths: none.

    Args:
        chain: a DHChain or a JointFrameChain.
        num_samples: random joint positions stacked.
        seed: of those samples.
        rtol: singular values below rtol times the largest count as zero.
    """
    rng = np.random.default_rng(seed)
    Q = rng.uniform(-np.pi, np.pi, (num_samples + 1, chain.num_joints))
    W0 = chain.position_regressor(Q[0])[0]
    D = np.vstack([chain.position_regressor(q)[0] - W0 for q in Q[1:]])
    _, sv, Vt = np.linalg.svd(D)
    sv = np.concatenate([sv, np.zeros(Vt.shape[0] - sv.size)])
    null = Vt[sv <= rtol * sv[0]]
    if null.size == 0:
        return ()
    weight = np.linalg.norm(null, axis=0)
    names = chain.parameter_names
    return tuple(names[k] for k in np.flatnonzero(weight > math.sqrt(rtol)))


def position_measurements(chain, Q, X) -> tuple[np.ndarray, np.ndarray]:
    """Stacks W(q_k) (K, 3, h) and y_k = x_k - x0(q_k) (K, 3) of a logged run.

    Args:
        chain: a DHChain or a JointFrameChain.
        Q: joint positions (K, N), rad or m.
        X: measured end-effector positions (K, 3), m, in the chain's frame 0.
    """
    Q = np.asarray(Q, dtype=float)
    X = np.asarray(X, dtype=float)
    if Q.ndim != 2 or Q.shape[1] != chain.num_joints or X.shape != (Q.shape[0], 3):
        raise ValueError(
            f"Q must be (K, {chain.num_joints}) and X (K, 3); got {Q.shape}, {X.shape}"
        )
    K = Q.shape[0]
    W = np.empty((K, 3, chain.num_parameters))
    y = np.empty((K, 3))
    for k in range(K):
        W[k], x0 = chain.position_regressor(np.ascontiguousarray(Q[k]))
        y[k] = X[k] - x0
    return W, y
