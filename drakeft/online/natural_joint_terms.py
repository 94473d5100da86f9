"""The natural adaptive law's joint terms: friction and armature kept positive.

Layer: online. numpy and math only (no pydrake).

The joint terms of drakeft.dynamics.JointModel that a passive joint has with a
sign (viscous f_v >= 0, Coulomb f_c >= 0, armature I_a >= 0) enter the
Slotine-Li feedforward as

    tau_f = Y_f(qdot_r, qddot_r) theta = f_v qdot_r + f_c phi(qdot_r) + I_a qddot_r,
    phi(v) = tanh(v / v_s)  (sign(v) for v_s = 0),

the model's own smoothing (drakeft.online.controllers.JointTermFeedforward's
columns, evaluated at the reference as there). Each theta_j is a positive
scalar, adapted in the metric of the positive half-line given by the Bregman
divergence of the entropy x log x (the generalized Kullback-Leibler term)

    d(theta || theta_hat) = theta log(theta / theta_hat) - theta + theta_hat  (>= 0),

with the law

    d(log theta_hat_j)/dt = -y_j / gamma_f,  y = Y_f^T s
    (dtheta_hat_j/dt = -(1/gamma_f) theta_hat_j y_j),

so gamma_f d/dt d(theta_j || theta_hat_j) = gamma_f (1 - theta_j / theta_hat_j)
dtheta_hat_j/dt = -y_j (theta_hat_j - theta_j): the cross term of the tracking
error cancels exactly as for each pseudo-inertia P_i (drakeft.online.natural).
Its exact step for y constant over the period (the exponential map of the
half-line, which is also the mirror step of the entropy: log theta_hat is the
mirror coordinate) is the multiplicative update

    theta_hat_j+ = theta_hat_j exp(-c y_j),  c = h / gamma_f,

positive for every c (|c y_j| is capped at ``max_log_step`` as the
pseudo-inertias' eigenvalue change is; a capped step is counted).

Why the entropy and not -log x (the 1 x 1 log-det, whose law
dtheta/dt = -theta^2 y / gamma is the pseudo-inertias' P B P): with -log x,
d(1/theta_hat)/dt = y / gamma reaches 1/theta_hat = 0 in finite time under a
persistent sign of y, and the bound from V on theta_hat is exponential in
V(0)/gamma; on Baxter with friction and armature (diagrams/
natural_friction_baxter.yaml) that law diverged for gamma_f <= 5e-5 (the
armature's estimate escaping, then the sampled loop). The entropy's law is
linear in log theta_hat (no finite escape) and V bounds theta_hat linearly
(gamma_f theta_hat <= V(0) + gamma_f theta). gamma_f is in J per unit of
theta (N m s/rad, N m, kg m^2); the dynamic experiment takes gamma_f =
NATURAL_JOINT_GAIN_RATIO gamma (drakeft.experiments.dynamic.blocks,
docs/natural.md).

With the plant M(q) qddot + C qdot + g + f_v qdot + f_c phi(qdot) + I_a qddot
= tau (I_a on the mass matrix's diagonal), the controller tau = S_r Phi_hat +
Y_f theta_hat - K s gives, with M_a = M + I_a and

    V = s^T M_a s / 2 + gamma sum_i d(P_i || P_hat_i)
        + gamma_f sum_j d(theta_j || theta_hat_j),

dV/dt = -s^T K s - s^T f_v s - sum_j f_c,j (phi(qdot_j) - phi(qdot_r,j)) s_j
<= -s^T K s (phi non-decreasing, f_v, f_c >= 0): V + W <= V(0) with
W = int s^T K s dt, equality without friction in the plant. A theta_j = 0
in the plant is allowed (d = theta_hat_j).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["POSITIVE_TERMS", "NaturalJointTerms", "default_joint_guess"]

#: The joint terms this law adapts (positive ones), in JointModel's order.
POSITIVE_TERMS = ("viscous", "coulomb", "armature")

#: The default initial guess of each term (its unit: N m s/rad, N m, kg m^2).
DEFAULT_GUESS = {"viscous": 0.1, "coulomb": 0.1, "armature": 0.01}

_CODE = {"viscous": 0, "coulomb": 1, "armature": 2}


def default_joint_guess(terms, num_joints: int) -> np.ndarray:
    """The documented default theta_hat(0): DEFAULT_GUESS per term, blocks of N
    in ``terms``' order."""
    return np.concatenate([np.full(int(num_joints), DEFAULT_GUESS[t]) for t in terms])


class NaturalJointTerms:
    r"""The positive joint terms theta (F = N x number of terms) of the
    natural law: ``update`` the multiplicative step on each,
    ``torque`` Y_f(qdot_r, qddot_r) theta (see the module docstring).

    Args:
        terms: a subset of POSITIVE_TERMS, in that order (an "offset" term,
            which has no sign, is rejected).
        num_joints: N.
        coulomb_velocity: v_s of phi (>= 0; 0: sign).
        adaptation_gain: gamma (> 0), one or F.
        initial_estimate: theta_hat(0) (F), every entry > 0.
        step: "exponential" or "mirror" (the same multiplicative step: for the
            entropy the two coincide; accepted so one ``step`` serves both).
        max_log_step: the largest |log| change of one entry in one step (> 0).

    Raises:
        ValueError: one line naming the bad argument.
    """

    def __init__(
        self,
        terms,
        num_joints: int,
        *,
        coulomb_velocity: float,
        adaptation_gain,
        initial_estimate,
        step: str = "exponential",
        max_log_step: float = 10.0,
    ):
        terms = tuple(terms)
        bad = [t for t in terms if t not in POSITIVE_TERMS]
        if bad or not terms:
            raise ValueError(
                f"joint terms must be a non-empty subset of {POSITIVE_TERMS} (the "
                f"natural law keeps them positive), got {terms}"
            )
        if list(terms) != [t for t in POSITIVE_TERMS if t in terms]:
            raise ValueError(f"joint terms must be in the order {POSITIVE_TERMS}")
        n = int(num_joints)
        self.terms = terms
        self.num_joints = n
        self.num_parameters = F = n * len(terms)
        vs = float(coulomb_velocity)
        if not (math.isfinite(vs) and vs >= 0):
            raise ValueError(f"coulomb_velocity must be finite and >= 0, got {vs!r}")
        self._vs = vs
        g = np.asarray(adaptation_gain, dtype=float)
        g = np.full(F, float(g)) if g.ndim == 0 else g.reshape(-1)
        if g.shape != (F,) or not (np.all(np.isfinite(g)) and np.all(g > 0)):
            raise ValueError(
                f"joint-term adaptation_gain must be 1 or {F} finite numbers > 0"
            )
        self.gamma = g
        theta0 = np.asarray(initial_estimate, dtype=float).reshape(-1)
        if theta0.shape != (F,) or not (
            np.all(np.isfinite(theta0)) and np.all(theta0 > 0)
        ):
            raise ValueError(
                f"joint-term initial estimate must be {F} finite numbers > 0, got "
                f"{theta0.tolist()}"
            )
        self.initial_estimate = theta0.copy()
        if step not in ("exponential", "mirror"):
            raise ValueError(f"step must be exponential or mirror, got {step!r}")
        self.max_log_step = float(max_log_step)
        if not (math.isfinite(self.max_log_step) and self.max_log_step > 0):
            raise ValueError(f"max_log_step must be > 0, got {max_log_step!r}")
        self._code = np.repeat([_CODE[t] for t in terms], n)
        self._joint = np.tile(np.arange(n), len(terms))
        self._col = np.zeros(F)
        #: [capped steps] so far (entries whose |c y| exceeded max_log_step).
        self.status = np.zeros(1, dtype=np.int64)

    def columns(self, v_r, a_r) -> np.ndarray:
        """The F nonzero entries of Y_f (entry k on joint ``joint[k]``) at
        (qdot_r, qddot_r), into an internal array (returned)."""
        col, j = self._col, self._joint
        v = np.asarray(v_r, dtype=float)[j]
        a = np.asarray(a_r, dtype=float)[j]
        coul = np.tanh(v / self._vs) if self._vs > 0 else np.sign(v)
        code = self._code
        col[:] = np.where(code == 0, v, np.where(code == 1, coul, a))
        return col

    @property
    def joints(self) -> np.ndarray:
        """The joint of each parameter (F,)."""
        return self._joint

    def update(self, theta, v_r, a_r, s, h: float) -> None:
        """One step in place on theta (F): theta *= exp(-c y), y = Y_f^T s,
        c = h / gamma_f (the exponent capped at max_log_step, counted)."""
        y = self.columns(v_r, a_r) * np.asarray(s, dtype=float)[self._joint]
        x = (h / self.gamma) * y
        big = np.abs(x) > self.max_log_step
        if big.any():
            self.status[0] += int(big.sum())
            x = np.clip(x, -self.max_log_step, self.max_log_step)
        theta *= np.exp(-x)

    def torque(self, theta, v_r, a_r) -> np.ndarray:
        """Y_f(qdot_r, qddot_r) theta (N,)."""
        return np.bincount(
            self._joint,
            weights=self.columns(v_r, a_r) * theta,
            minlength=self.num_joints,
        )

    @staticmethod
    def divergence(theta_true, theta_hat) -> np.ndarray:
        """d(theta || theta_hat) = theta log(theta / theta_hat) - theta +
        theta_hat per entry (theta_true >= 0, theta_hat > 0)."""
        t = np.asarray(theta_true, dtype=float)
        th = np.asarray(theta_hat, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            xlogx = np.where(t > 0, t * np.log(t / th), 0.0)
        return xlogx - t + th
