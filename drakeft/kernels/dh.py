"""The compiled kinematic regressors: the modified-DH chain and the joint-frame
chain (drakeft.kinematics.DHChain, JointFrameChain).

Layer: kernels (numpy, numba and math only).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["PRISMATIC", "REVOLUTE", "dh_kernel", "frame_chain_kernel"]

#: Joint types of frame_chain_kernel's ``types``.
REVOLUTE = 0
PRISMATIC = 1


@njit(cache=True)
def dh_kernel(alpha, theta_offset, lengths, tool, unknown, known, q, qdot, velocity):
    """One pass over the chain: W (3 x h), x0 (3,), and if velocity, R (3 x h), v0.

    Scalar loops compiled by numba (the numpy version cost ~330 us per call).
    Columns of the full length regressor: a_{i-1} -> R_{0,i-1} e_x,
    d_i -> R_{0,i} e_z; their time derivatives are w_{i-1} x (.) and w_i x (.).
    """
    n = alpha.shape[0]
    WL = np.zeros((3, 2 * n))
    RL = np.zeros((3, 2 * n))
    R = np.eye(3)
    w = np.zeros(3)
    for i in range(n):
        # a_{i-1} column: x axis of frame i-1 (R before this row's rotation).
        for r in range(3):
            WL[r, i] = R[r, 0]
        if velocity:
            RL[0, i] = w[1] * R[2, 0] - w[2] * R[1, 0]
            RL[1, i] = w[2] * R[0, 0] - w[0] * R[2, 0]
            RL[2, i] = w[0] * R[1, 0] - w[1] * R[0, 0]
        ca = math.cos(alpha[i])
        sa = math.sin(alpha[i])
        th = q[i] + theta_offset[i]
        ct = math.cos(th)
        st = math.sin(th)
        # R <- R Rx(alpha) Rz(theta); Rx Rz = [[ct,-st,0],[ca st, ca ct,-sa],
        # [sa st, sa ct, ca]].
        for r in range(3):
            r0 = R[r, 0]
            r1 = R[r, 1]
            r2 = R[r, 2]
            R[r, 0] = r0 * ct + r1 * ca * st + r2 * sa * st
            R[r, 1] = -r0 * st + r1 * ca * ct + r2 * sa * ct
            R[r, 2] = -r1 * sa + r2 * ca
        for r in range(3):
            WL[r, n + i] = R[r, 2]
        if velocity:
            for r in range(3):
                w[r] += qdot[i] * R[r, 2]
            RL[0, n + i] = w[1] * R[2, 2] - w[2] * R[1, 2]
            RL[1, n + i] = w[2] * R[0, 2] - w[0] * R[2, 2]
            RL[2, n + i] = w[0] * R[1, 2] - w[1] * R[0, 2]
    h = unknown.shape[0]
    W = np.empty((3, h))
    Rv = np.zeros((3, h))
    for j in range(h):
        for r in range(3):
            W[r, j] = WL[r, unknown[j]]
            Rv[r, j] = RL[r, unknown[j]]
    pt = np.zeros(3)
    for r in range(3):
        pt[r] = R[r, 0] * tool[0] + R[r, 1] * tool[1] + R[r, 2] * tool[2]
    x0 = pt.copy()
    v0 = np.zeros(3)
    if velocity:
        v0[0] = w[1] * pt[2] - w[2] * pt[1]
        v0[1] = w[2] * pt[0] - w[0] * pt[2]
        v0[2] = w[0] * pt[1] - w[1] * pt[0]
    for j in range(known.shape[0]):
        k = known[j]
        for r in range(3):
            x0[r] += WL[r, k] * lengths[k]
            v0[r] += RL[r, k] * lengths[k]
    return W, x0, Rv, v0


@njit(cache=True)
def frame_chain_kernel(types, axes, R_fixed, columns, q, qdot, velocity):
    """One pass over a joint-frame chain: W (3 x h), x0 (3,), R (3 x h), v0 (3,).

    Block k (3 columns) of the full regressor is R_{0,k}, the orientation of the
    frame in which translation t_k is expressed (k = 0: the base frame, so the
    identity; k = i >= 1: M_i, the child frame of joint i). The time derivative of
    R_{0,k} e_c is w_k x (R_{0,k} e_c), with w_k the angular velocity of M_k in 0.
    Prismatic joints add the known R_{0,F_i} a_i q_i to x0 (and its derivative
    w_{i-1} x (R_{0,F_i} a_i q_i) + R_{0,F_i} a_i qdot_i to v0).
    """
    n = types.shape[0]
    WL = np.zeros((3, 3 * (n + 1)))
    RL = np.zeros((3, 3 * (n + 1)))
    x0 = np.zeros(3)
    v0 = np.zeros(3)
    R = np.eye(3)
    w = np.zeros(3)
    for r in range(3):
        WL[r, r] = 1.0
    F = np.empty((3, 3))
    for i in range(n):
        # R_{0,F_i} = R_{0,M_{i-1}} R_{M_{i-1},F_i} (R_{0,F_1} = R_{0,F_1} fixed).
        for r in range(3):
            for c in range(3):
                F[r, c] = (
                    R[r, 0] * R_fixed[i, 0, c]
                    + R[r, 1] * R_fixed[i, 1, c]
                    + R[r, 2] * R_fixed[i, 2, c]
                )
        # The joint axis in 0 (the same in F_i and M_i).
        ax0 = F[0, 0] * axes[i, 0] + F[0, 1] * axes[i, 1] + F[0, 2] * axes[i, 2]
        ax1 = F[1, 0] * axes[i, 0] + F[1, 1] * axes[i, 1] + F[1, 2] * axes[i, 2]
        ax2 = F[2, 0] * axes[i, 0] + F[2, 1] * axes[i, 1] + F[2, 2] * axes[i, 2]
        if types[i] == REVOLUTE:
            # R_{0,M_i} = R(ax0, q_i) R_{0,F_i} (Rodrigues in frame 0).
            c = math.cos(q[i])
            s = math.sin(q[i])
            t = 1.0 - c
            K = np.empty((3, 3))
            K[0, 0] = c + t * ax0 * ax0
            K[0, 1] = t * ax0 * ax1 - s * ax2
            K[0, 2] = t * ax0 * ax2 + s * ax1
            K[1, 0] = t * ax1 * ax0 + s * ax2
            K[1, 1] = c + t * ax1 * ax1
            K[1, 2] = t * ax1 * ax2 - s * ax0
            K[2, 0] = t * ax2 * ax0 - s * ax1
            K[2, 1] = t * ax2 * ax1 + s * ax0
            K[2, 2] = c + t * ax2 * ax2
            for r in range(3):
                for cc in range(3):
                    R[r, cc] = (
                        K[r, 0] * F[0, cc] + K[r, 1] * F[1, cc] + K[r, 2] * F[2, cc]
                    )
            if velocity:
                w[0] += qdot[i] * ax0
                w[1] += qdot[i] * ax1
                w[2] += qdot[i] * ax2
        else:
            p0 = ax0 * q[i]
            p1 = ax1 * q[i]
            p2 = ax2 * q[i]
            x0[0] += p0
            x0[1] += p1
            x0[2] += p2
            if velocity:
                # F_i turns with w_{i-1} (w is not yet updated: prismatic).
                v0[0] += w[1] * p2 - w[2] * p1 + ax0 * qdot[i]
                v0[1] += w[2] * p0 - w[0] * p2 + ax1 * qdot[i]
                v0[2] += w[0] * p1 - w[1] * p0 + ax2 * qdot[i]
            for r in range(3):
                for cc in range(3):
                    R[r, cc] = F[r, cc]
        # Block i + 1: t_{i+1} (= p_{M_i F_{i+1}}, or the tool p_{M_N E}) in M_i.
        for cc in range(3):
            k = 3 * (i + 1) + cc
            for r in range(3):
                WL[r, k] = R[r, cc]
            if velocity:
                RL[0, k] = w[1] * R[2, cc] - w[2] * R[1, cc]
                RL[1, k] = w[2] * R[0, cc] - w[0] * R[2, cc]
                RL[2, k] = w[0] * R[1, cc] - w[1] * R[0, cc]
    h = columns.shape[0]
    W = np.empty((3, h))
    Rv = np.empty((3, h))
    for j in range(h):
        for r in range(3):
            W[r, j] = WL[r, columns[j]]
            Rv[r, j] = RL[r, columns[j]]
    return W, x0, Rv, v0
