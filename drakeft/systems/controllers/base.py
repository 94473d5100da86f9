"""The ports, state and periodic update that every joint controller block shares.

Layer: systems. The laws are the plain classes of drakeft.online.controllers;
the package docstring (drakeft.systems.controllers) gives the ports and the
ordering of the update.
"""

from __future__ import annotations

import time

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drakeft.online.controllers.checks import check_initial_parameters, check_scalar

__all__ = ["DiscreteJointController", "RegressorController"]


class DiscreteJointController(LeafSystem):
    """Ports, state and the periodic update shared by all controllers here.

    ``timing`` accumulates the wall time (s) of the updates ("update", "calls")
    and of the regressor calls within them ("regressor"; None where the
    regressor runs inside the update's compiled kernel and is not timed apart).
    """

    def __init__(
        self,
        num_joints: int,
        num_parameters: int,
        time_step: float,
        initial_parameters=None,
        num_extra_state: int = 0,
        initial_extra_state=None,
    ):
        super().__init__()
        self._n = int(num_joints)
        self._p = int(num_parameters)
        if self._n < 1:
            raise ValueError(f"a controller needs >= 1 joint, got {self._n}")
        self._h = check_scalar("time_step", time_step)
        n, p = self._n, self._p
        phi0 = check_initial_parameters(initial_parameters, p)
        self.timing = {"regressor": 0.0, "update": 0.0, "calls": 0}
        self._estimated_state = self.DeclareVectorInputPort(
            "estimated_state", BasicVector(2 * n)
        )
        self._desired_state = self.DeclareVectorInputPort(
            "desired_state", BasicVector(2 * n)
        )
        self._desired_acceleration = self.DeclareVectorInputPort(
            "desired_acceleration", BasicVector(n)
        )
        self._estimator = self.DeclareVectorInputPort(
            "estimator", BasicVector(self._estimator_size())
        )
        self._tau_index = self.DeclareDiscreteState(n)
        self._phi_index = self.DeclareDiscreteState(phi0)
        if initial_extra_state is not None:
            self._extra_index = self.DeclareDiscreteState(
                np.asarray(initial_extra_state, dtype=float)
            )
        else:
            self._extra_index = (
                self.DeclareDiscreteState(num_extra_state) if num_extra_state else None
            )
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=self._h, offset_sec=0.0, update=self._update
        )
        self._actuation = self.DeclareStateOutputPort("actuation", self._tau_index)
        self._estimated_parameters = self.DeclareStateOutputPort(
            "estimated_parameters", self._phi_index
        )

    def _estimator_size(self) -> int:
        return self._p

    @property
    def num_parameters(self) -> int:
        return self._p

    @property
    def time_step(self) -> float:
        return self._h

    def get_input_port_estimated_state(self):
        return self._estimated_state

    def get_input_port_desired_state(self):
        return self._desired_state

    def get_input_port_desired_acceleration(self):
        return self._desired_acceleration

    def get_input_port_estimator(self):
        return self._estimator

    def get_output_port_actuation(self):
        return self._actuation

    def get_output_port_estimated_parameters(self):
        return self._estimated_parameters

    def _update(self, context, discrete_state):
        t0 = time.perf_counter()
        n = self._n
        x = self._estimated_state.Eval(context)
        xd = self._desired_state.Eval(context)
        qdd_d = self._desired_acceleration.Eval(context)
        # discrete_state holds the current values on entry (Drake copies them).
        phi = discrete_state.get_mutable_value(self._phi_index)
        extra = (
            discrete_state.get_mutable_value(self._extra_index)
            if self._extra_index is not None
            else None
        )
        tau, phi_next, extra_next = self._step(
            context, x[:n], x[n:], xd[:n], xd[n:], qdd_d, phi, extra
        )  # slices of 1-D float64 arrays: contiguous
        discrete_state.get_mutable_value(self._tau_index)[:] = tau
        phi[:] = phi_next
        if extra is not None:
            extra[:] = extra_next
        self.timing["update"] += time.perf_counter() - t0
        self.timing["calls"] += 1

    def _step(self, context, q, v, q_d, v_d, qdd_d, phi, extra):
        raise NotImplementedError


class RegressorController(DiscreteJointController):
    """A block around a drakeft.online.controllers.RegressorLaw ``law``:
    tau = -K1 e_s + S_r Phi_hat + tau_r (eq. 27) with the law's adaptation.
    A subclass gives the law's own inputs at t_k (``law_inputs``)."""

    def __init__(self, law, num_extra_state: int = 0, initial_extra_state=None):
        self._law = law
        self._inertial = None  # see declare_inertial_port
        super().__init__(
            law.num_joints,
            law.num_parameters,
            law.time_step,
            law.initial_parameters,
            num_extra_state,
            initial_extra_state,
        )
        law.timing = self.timing  # the law's regressor time goes into ours

    @property
    def law(self):
        """The drakeft.online.controllers law this block runs."""
        return self._law

    def declare_inertial_port(self, law) -> None:
        """For a law on [Phi_r; theta_f] (``law.joint_terms`` not None, the
        composite and Na2015 laws with friction or armature): an output port
        ``inertial_parameters`` with Phi_hat_r alone, which
        get_output_port_estimated_parameters then returns."""
        if law.joint_terms is None:
            return
        slots = law.inertial_positions

        def inertial(context, out):
            phi = context.get_discrete_state(self._phi_index).get_value()
            out.SetFromVector(phi[slots])

        self._inertial = self.DeclareVectorOutputPort(
            "inertial_parameters",
            BasicVector(slots.size),
            inertial,
            prerequisites_of_calc={self.xd_ticket()},
        )

    def get_output_port_estimated_parameters(self):
        """Phi_hat_r (P): the state port ``estimated_parameters`` without
        joint terms, else the port ``inertial_parameters``."""
        if self._inertial is not None:
            return self._inertial
        return self._estimated_parameters

    def get_output_port_full_parameters(self):
        """The law's whole parameter estimate (Phi_e with joint terms)."""
        return self._estimated_parameters

    def errors(self, q, v, q_d, v_d, qdd_d):
        """Returns (e_q, qdot_r, qddot_r, e_s) of eq. (25), corrected sign."""
        return self._law.errors(q, v, q_d, v_d, qdd_d)

    def slotine_li_regressor(self, q, v, v_r, vdot_r) -> np.ndarray:
        """S_r(qddot_r, qdot_r, qdot, q) (N x P) in this controller's parameters."""
        return self._law.slotine_li_regressor(q, v, v_r, vdot_r)

    def law_inputs(self, context) -> tuple:
        """The adaptation's own inputs at t_k (none by default)."""
        return ()

    def _step(self, context, q, v, q_d, v_d, qdd_d, phi, extra):
        tau, phi_next = self._law.step(
            q, v, q_d, v_d, qdd_d, phi, *self.law_inputs(context)
        )
        return tau, phi_next, None
