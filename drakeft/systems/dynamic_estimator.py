"""The finite-time dynamic-parameter estimator of Section III-B (eqs. 13, 17-23).

The fused fast path of the paper reproduction: the acceleration-form regressor and
the update of drakeft.online.FiniteTimeEstimator (the same kernels) in one compiled
call. The generic pieces are drakeft.systems.regressors.AccelerationRegressor and
drakeft.systems.estimators.EstimatorSystem.
"""

from __future__ import annotations

import math
import numbers
import time
from typing import NamedTuple

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drakeft.dynamics import check_regressor_and_base
from drakeft.kernels.dynamic_estimator import estimator_sample
from drakeft.online.estimators import information_step

__all__ = ["DynamicFiniteTimeEstimator", "EstimatorSampleData", "information_step"]


class EstimatorSampleData(NamedTuple):
    """The constant and workspace arguments of the estimator's compiled update,
    in its order (a tuple: the update takes ``*data``)."""

    #: (e^{-delta h}, h, eta, min_reciprocal_condition).
    consts: np.ndarray
    #: The regressor columns estimated (base columns, or all 10 N).
    cols: np.ndarray
    #: The ChainModel of the regressor (drakeft.kernels.chain).
    C: np.ndarray
    W: np.ndarray
    YW: np.ndarray
    #: S(q, v, vdot), all 10 N columns (N, 10 N).
    S_full: np.ndarray
    #: Its columns ``cols`` (N, P).
    S: np.ndarray
    #: Cholesky factor (P, P).
    L: np.ndarray
    #: (U_c + e^{-delta t} eta I)^-1 B_c (P,).
    solution: np.ndarray


class DynamicFiniteTimeEstimator(LeafSystem):
    r"""Accumulates the filtered information of eq. (13) and outputs Q B_c (eq. 23).

    At every period h (the control period) it samples the regressor
    S_k = S_r(q_k, qdot_k, qddot_k) (the base regressor, or the full one when no
    base parameters are given) and the applied torque tau_k, and updates

        U_c,k+1 = e^{-delta h} U_c,k + h S_k^T S_k,       (13)
        B_c,k+1 = e^{-delta h} B_c,k + h S_k^T tau_k,

    the rectangle-rule discretization of U_c = int e^{-delta (t - r)} S_r^T S_r dr
    and B_c = int e^{-delta (t - r)} S_r^T tau dr. With exact data
    B_c = U_c Phi_r at every step (the discretization keeps the identity).
    Q is never integrated from the Riccati equation (17); its closed form (18)-(19)
    is used instead: the information matrix

        P_k = e^{-delta t_k} Q0 + U_c,k,   Q0 = eta I,

    is factored by Cholesky and Q B_c = P^{-1} B_c is obtained by two
    triangular solves. By (22)-(23), Q B_c = (I - F) Phi_r -> Phi_r as
    e^{-delta t} eta / lambda_min(U_c) -> 0.

    When P is not numerically positive definite (the Cholesky factorization
    fails, its diagonal ratio squared falls below ``min_reciprocal_condition``,
    or an input is not finite) the estimate is held at its last value and the
    hold is counted in the ``status`` output; it never becomes NaN or Inf.

    Data: the block must see the torque the plant actually receives (after
    saturation) and the acceleration that torque produces. In simulation that
    is the plant's ``generalized_acceleration`` output, which is exact. A real
    arm has no acceleration sensor: it would need the filtered form of (13)
    (both S and tau passed through the same stable filter) or a numerically
    differentiated, filtered velocity.

    .. pydrake_system::

        name: DynamicFiniteTimeEstimator
        input_ports:
        - estimated_state
        - generalized_acceleration
        - actuation
        output_ports:
        - estimated_parameters
        - excitation
        - information_matrix
        - information_vector
        - status

    - ``estimated_state``: [q; qdot] (rad, rad/s).
    - ``generalized_acceleration``: qddot (rad/s^2) produced by ``actuation``.
    - ``actuation``: applied joint torque tau (N m).
    - ``estimated_parameters``: Q B_c (the parameter units of the regressor).
    - ``excitation``: lambda_min(U_c) (computed on demand, from state).
    - ``information_matrix``: U_c, flattened row-major (P x P).
    - ``information_vector``: B_c.
    - ``status``: [number of held updates, e^{-delta t}].

    Args:
        regressor: a drakeft.dynamics.InertialRegressor (its compiled kernel is
            called inside the update, see ``kernel_arguments``).
        base_parameters: a drakeft.dynamics.BaseParameters (its ``reduce`` and
            ``num_base`` are used), or None to estimate the full parameter vector.
        forgetting: delta (1/s), > 0.
        initial_information: eta of Q0 = eta I (same units as U_c), > 0.
        time_step: h (s), > 0, the update period.
        min_reciprocal_condition: hold threshold on (min diag L / max diag L)^2.
    """

    def __init__(
        self,
        regressor,
        base_parameters=None,
        *,
        forgetting: float = 2.0,
        initial_information: float = 1.0,
        time_step: float = 1e-3,
        min_reciprocal_condition: float = 1e-15,
    ):
        super().__init__()
        for name, value in (
            ("forgetting", forgetting),
            ("initial_information", initial_information),
            ("time_step", time_step),
            ("min_reciprocal_condition", min_reciprocal_condition),
        ):
            if not (
                isinstance(value, numbers.Real)
                and not isinstance(value, bool | np.bool_)
                and math.isfinite(value)
                and value > 0
            ):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        check_regressor_and_base(regressor, base_parameters)
        self._regressor = regressor
        self._base = base_parameters
        n = int(regressor.num_joints)
        p = int(base_parameters.num_base) if base_parameters is not None else 10 * n
        self._n, self._p = n, p
        self._h = float(time_step)
        self._decay_step = math.exp(-float(forgetting) * self._h)
        self._eta = float(initial_information)
        self._rcond_min = float(min_reciprocal_condition)
        self._columns = (
            np.asarray(base_parameters.column_indices, dtype=np.intp)
            if base_parameters is not None
            else None
        )
        cols = self._columns if self._columns is not None else np.arange(10 * n)
        chain = regressor.chain  # the ChainModel (C, W, YW)
        consts = [self._decay_step, self._h, self._eta, self._rcond_min]
        self._kernel_data = EstimatorSampleData(
            consts=np.asarray(consts),
            cols=np.ascontiguousarray(cols, dtype=np.intp),
            C=chain.C,
            W=chain.W,
            YW=chain.YW,
            S_full=np.empty((n, 10 * n)),
            S=np.empty((n, p)),
            L=np.zeros((p, p)),
            solution=np.zeros(p),
        )
        self._info_size = p * p + p + 2
        info = np.zeros(self._info_size)
        info[-1] = 1.0
        z = np.zeros(2 * n)  # compile (or load from numba's cache) for these types
        estimator_sample(
            z, z[:n].copy(), z[:n].copy(), *self._kernel_data, info, np.zeros(p)
        )
        # "regressor": None, it runs inside the update's kernel (not timed apart).
        self.timing = {"regressor": None, "update": 0.0, "calls": 0}

        self._state = self.DeclareVectorInputPort("estimated_state", BasicVector(2 * n))
        self._acceleration = self.DeclareVectorInputPort(
            "generalized_acceleration", BasicVector(n)
        )
        self._actuation = self.DeclareVectorInputPort("actuation", BasicVector(n))

        # One group [vec(U_c); B_c; held updates; e^{-delta t}] (one read and one
        # write per update), and Q B_c in its own group for a state output port.
        self._info_index = self.DeclareDiscreteState(
            np.concatenate([np.zeros(p * p + p), [0.0, 1.0]])
        )
        self._QB_index = self.DeclareDiscreteState(p)
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=self._h, offset_sec=0.0, update=self._update
        )
        self._estimate = self.DeclareStateOutputPort(
            "estimated_parameters", self._QB_index
        )
        self._excitation = self.DeclareVectorOutputPort(
            "excitation",
            BasicVector(1),
            self._calc_excitation,
            prerequisites_of_calc={self.xd_ticket()},
        )
        xd = {self.xd_ticket()}
        self._information_matrix = self.DeclareVectorOutputPort(
            "information_matrix",
            BasicVector(p * p),
            lambda c, o: o.SetFromVector(self._info(c)[: p * p]),
            prerequisites_of_calc=xd,
        )
        self._information_vector = self.DeclareVectorOutputPort(
            "information_vector",
            BasicVector(p),
            lambda c, o: o.SetFromVector(self._info(c)[p * p : p * p + p]),
            prerequisites_of_calc=xd,
        )
        self._status = self.DeclareVectorOutputPort(
            "status",
            BasicVector(2),
            lambda c, o: o.SetFromVector(self._info(c)[p * p + p :]),
            prerequisites_of_calc=xd,
        )

    @property
    def num_parameters(self) -> int:
        return self._p

    def get_input_port_estimated_state(self):
        return self._state

    def get_input_port_generalized_acceleration(self):
        return self._acceleration

    def get_input_port_actuation(self):
        return self._actuation

    def get_output_port_estimated_parameters(self):
        return self._estimate

    def get_output_port_excitation(self):
        return self._excitation

    def get_output_port_information_matrix(self):
        return self._information_matrix

    def get_output_port_information_vector(self):
        return self._information_vector

    def get_output_port_status(self):
        return self._status

    def regressor_matrix(self, q, v, vdot) -> np.ndarray:
        """S_r(q, v, vdot) as used by this block (base or full)."""
        S = self._regressor.regressor(q, v, vdot)
        return self._base.reduce(S) if self._base is not None else S

    def _update(self, context, discrete_state):
        # One kernel (estimator_sample) on the state groups in place: Drake
        # initializes discrete_state to the current values. Each input is read once.
        t0 = time.perf_counter()
        estimator_sample(
            self._state.Eval(context),
            self._acceleration.Eval(context),
            self._actuation.Eval(context),
            *self._kernel_data,
            discrete_state.get_mutable_value(self._info_index),
            discrete_state.get_mutable_value(self._QB_index),
        )
        timing = self.timing
        timing["update"] += time.perf_counter() - t0
        timing["calls"] += 1

    def _info(self, context):
        return context.get_discrete_state(self._info_index).get_value()

    def _calc_excitation(self, context, output):
        p = self._p
        U = self._info(context)[: p * p].reshape(p, p)
        if not np.all(np.isfinite(U)):
            output.SetFromVector([0.0])
            return
        output.SetFromVector([float(np.linalg.eigvalsh(0.5 * (U + U.T))[0])])
