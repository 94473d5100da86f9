"""The natural adaptive law as a whole-arm controller block (sampled).

Layer: systems. The numerics are drakeft.online.natural.NaturalSlotineLi (the
exponential-map or mirror step on the links' pseudo-inertias); this block
holds its state and gives it the ports of every other controller here.
"""

from __future__ import annotations

import numpy as np

from drakeft.kernels.natural import pseudo_inertia_check
from drakeft.online.natural import NaturalSlotineLi
from drakeft.systems.controllers.base import DiscreteJointController

__all__ = ["NaturalAdaptiveController", "smallest_eigenvalue"]

# Extra discrete state after the 16 N pseudo-inertia entries.
_W, _MIN_EIG, _BAD_STEPS, _HELD = range(4)


def smallest_eigenvalue(P) -> float:
    """min_i lambda_min(P_i) of P (N, 4, 4), by Jacobi rotations
    (drakeft.kernels.natural.pseudo_inertia_check)."""
    P = np.ascontiguousarray(P, dtype=float)
    return float(pseudo_inertia_check(P, np.zeros((4, 4, 4)))[0])


class NaturalAdaptiveController(DiscreteJointController):
    r"""Slotine-Li control with the natural adaptive law (Lee, Kwon and Park,
    IROS 2018), updated periodically at the control period h:

        s = qdot - qdot_r,  B_i = dual(S_r,i^T s),
        P_i+ = P_i^1/2 expm(-(h/gamma) P_i^1/2 B_i P_i^1/2) P_i^1/2
               (or the mirror step P_i+^-1 = P_i^-1 + (h/gamma) B_i),
        tau = S_r(q, qdot, qdot_r, qddot_r) Phi(P+) - K s

    (drakeft.online.natural.NaturalSlotineLi). The state is discrete (Drake's
    error-controlled integrator never touches it): every P_i,k is positive
    definite, i.e. every estimate is physically consistent, for any h/gamma.

    Discrete state: the torque; ``estimated_parameters`` = Phi_hat in the
    controller's parameter coordinates (base.project(Phi(P)) with a base,
    else the 10 N standard ones), which the experiment's metrics read; and
    [vec P (16 N); W; lambda_min; bad; held] with W = sum_k h s_k^T K s_k (J),
    the energy the damping dissipated (for V(t_k) + W_k <= V(0)), lambda_min
    the smallest pseudo-inertia eigenvalue seen at any step (including
    P(0); Jacobi eigenvalues, ``smallest_eigenvalue``), ``bad`` the steps
    at which a P_i was not positive definite (an eigenvalue <= 0 or no
    Cholesky factor) and
    ``held`` the links the step held (both 0 in every run so far).

    .. pydrake_system::

        name: NaturalAdaptiveController
        input_ports:
        - estimated_state
        - desired_state
        - desired_acceleration
        - estimator
        output_ports:
        - actuation
        - estimated_parameters
        - standard_parameters
        - natural_status
        - joint_term_estimates (with joint_terms only)

    The ``estimator`` input is present for port compatibility and unused (an
    estimator configured beside this controller runs and is logged).

    Args:
        regressor: drakeft.dynamics.InertialRegressor of the arm.
        base_parameters: drakeft.dynamics.BaseParameters for the
            ``estimated_parameters`` output, or None (10 N standard ones).
        K1: the damping K (N m s/rad), one or N, > 0.
        lambda_: (1/s), > 0.
        adaptation_gain: gamma (> 0).
        time_step: h (s), > 0.
        initial_parameters: Phi_hat(0), 10 N standard parameters, physically
            consistent per link (ValueError naming the link otherwise).
        step: "exponential" (default) or "mirror".
        max_log_step: see drakeft.online.natural.NaturalAdaptiveLaw.
        joint_terms: a drakeft.online.natural_joint_terms.NaturalJointTerms
            (the positive friction and armature terms, adapted by the
            multiplicative step of the entropy metric, docs/natural.md), or
            None: inertial only
            (the block is then exactly the one without this argument). With
            it the extra state has [theta_hat (F); min theta_hat] after the
            status, a non-positive theta_hat counts as a bad step, and the
            ``joint_term_estimates`` output gives theta_hat.
        joint_term_names: F labels of theta_hat for run_metrics (e.g.
            "fv(joint)"), default "theta[k]".
    """

    def __init__(
        self,
        regressor,
        base_parameters=None,
        *,
        K1,
        lambda_: float,
        adaptation_gain,
        time_step: float,
        initial_parameters,
        step: str = "exponential",
        max_log_step: float = 10.0,
        joint_terms=None,
        joint_term_names=None,
    ):
        self._numerics = ctl = NaturalSlotineLi(
            regressor,
            K=K1,
            lambda_=lambda_,
            adaptation_gain=adaptation_gain,
            time_step=time_step,
            initial_parameters=initial_parameters,
            step=step,
            max_log_step=max_log_step,
            joint_terms=joint_terms,
        )
        n = ctl.num_joints
        F = 0 if joint_terms is None else joint_terms.num_parameters
        self._F = F
        if F:
            theta0 = joint_terms.initial_estimate
            self._theta = theta0.copy()
            self._joint_term_names = tuple(
                joint_term_names
                if joint_term_names is not None
                else (f"theta[{k}]" for k in range(F))
            )
            tail = [np.concatenate([theta0, [theta0.min()]])]
        else:
            tail = []
        self._base = base_parameters
        #: What Phi_hat(0) is (the experiment's builder says: prior, default).
        self.initial_guess = "given"
        P0 = ctl.initial_pseudo_inertias
        self._P = np.ascontiguousarray(P0.copy())
        self._work = np.zeros((4, 4, 4))
        self._npd = 16 * n
        status0 = [0.0, smallest_eigenvalue(P0), 0.0, 0.0]
        phi0 = self._coordinates(ctl.law.parameters(P0))
        super().__init__(
            n,
            phi0.size,
            ctl.time_step,
            phi0,
            initial_extra_state=np.concatenate([P0.reshape(-1), status0, *tail]),
        )
        self._standard = self.DeclareVectorOutputPort(
            "standard_parameters",
            10 * n,
            self._calc_standard,
            prerequisites_of_calc={self.xd_ticket()},
        )
        self._status = self.DeclareVectorOutputPort(
            "natural_status",
            4,
            lambda c, out: out.SetFromVector(self._extra(c)[self._npd : self._npd + 4]),
            prerequisites_of_calc={self.xd_ticket()},
        )
        if F:
            a = self._npd + 4
            self._joint_out = self.DeclareVectorOutputPort(
                "joint_term_estimates",
                F,
                lambda c, out: out.SetFromVector(self._extra(c)[a : a + F]),
                prerequisites_of_calc={self.xd_ticket()},
            )

    @property
    def numerics(self) -> NaturalSlotineLi:
        """The drakeft.online controller this block runs."""
        return self._numerics

    def get_output_port_standard_parameters(self):
        """Phi(P_hat): the 10 N standard parameters, physically consistent."""
        return self._standard

    def get_output_port_joint_term_estimates(self):
        """theta_hat (F): the joint terms' estimates (only with joint_terms)."""
        if not self._F:
            raise RuntimeError("this controller has no joint terms")
        return self._joint_out

    @property
    def joint_term_names(self) -> tuple:
        """The labels of theta_hat (() without joint terms)."""
        return self._joint_term_names if self._F else ()

    def get_output_port_natural_status(self):
        """[W (J), smallest pseudo-inertia eigenvalue seen, non-positive-
        definite steps, held links]."""
        return self._status

    def pseudo_inertias(self, context) -> np.ndarray:
        """P_hat (N, 4, 4) in ``context``."""
        return self._extra(context)[: self._npd].reshape(self._n, 4, 4).copy()

    def run_metrics(self, context) -> dict:
        """The metrics the dynamic experiment adds for this controller."""
        extra = self._extra(context)
        w, lam, bad, held = extra[self._npd : self._npd + 4]
        out = {
            "physically_consistent_every_step": bool(bad == 0 and held == 0),
            "min_pseudo_inertia_eigenvalue": float(lam),
            "non_positive_definite_steps": int(bad),
            "natural_held_links": int(held),
            "natural_dissipated_energy_J": float(w),
            "natural_step": self._numerics.law.step_kind,
            "natural_initial_guess": self.initial_guess,
            "natural_step_status": self._numerics.law.status.tolist(),
        }
        if self._F:
            a = self._npd + 4
            theta = extra[a : a + self._F]
            out["natural_joint_terms"] = dict(
                zip(self._joint_term_names, theta.tolist(), strict=True)
            )
            out["natural_min_joint_term"] = float(extra[a + self._F])
            out["natural_joint_term_status"] = (
                self._numerics.joint_terms.status.tolist()
            )
        return out

    def _extra(self, context) -> np.ndarray:
        return context.get_discrete_state(self._extra_index).get_value()

    def _coordinates(self, phi: np.ndarray) -> np.ndarray:
        return phi if self._base is None else self._base.project(phi)

    def _calc_standard(self, context, out) -> None:
        P = self._extra(context)[: self._npd].reshape(self._n, 4, 4)
        out.SetFromVector(self._numerics.law.parameters(P))

    def _step(self, context, q, v, q_d, v_d, qdd_d, phi, extra):
        ctl, P, npd = self._numerics, self._P, self._npd
        P.reshape(-1)[:] = extra[:npd]
        if self._F:
            a = npd + 4
            theta = self._theta
            theta[:] = extra[a : a + self._F]
            tau, s, held = ctl.step(q, v, q_d, v_d, qdd_d, P, theta)
        else:
            tau, s, held = ctl.step(q, v, q_d, v_d, qdd_d, P)
        lam, no_factor = pseudo_inertia_check(P, self._work)
        nxt = extra.copy()
        if self._F:
            nxt[a : a + self._F] = theta
            low = float(theta.min())
            nxt[a + self._F] = min(nxt[a + self._F], low)
            no_factor += int(not low > 0.0)
        nxt[:npd] = P.reshape(-1)
        nxt[npd + _W] += ctl.time_step * float(s @ (ctl.K * s))
        nxt[npd + _MIN_EIG] = min(nxt[npd + _MIN_EIG], lam)
        nxt[npd + _BAD_STEPS] += float(no_factor > 0 or not lam > 0.0)
        nxt[npd + _HELD] += held
        return tau, self._coordinates(ctl.parameters), nxt
