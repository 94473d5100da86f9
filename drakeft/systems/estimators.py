"""EstimatorSystem: the generic LeafSystem around a Drake-free online estimator.

Layer: systems. The estimator (drakeft.online) holds the numerics; this block only
owns the Context's discrete state and the ports. One block for both uses: the
periodic simulation (``time_step`` h) and the replay of a recorded log, whose
stamps jitter (``time_step=None``: measured steps, drakeft.identification.online).
"""

from __future__ import annotations

import math
import time

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

__all__ = ["EstimatorSystem"]

_PROTOCOL = (
    "num_parameters",
    "num_outputs",
    "state_size",
    "initial_state",
    "step",
    "estimate",
    "excitation",
    "rejected",
)


class EstimatorSystem(LeafSystem):
    r"""Runs an online estimator on the measurement model y = S Phi, every
    ``time_step`` or at measured steps.

    Periodic (``time_step`` h > 0): at every period h it reads S_k
    (``regressor``, N x P row-major) and y_k (``torque``) and calls
    ``estimator.step(state, h, S_k, y_k)`` in place on the estimator's state
    vector, which is this block's discrete state. The estimate
    is copied into a second state group after each step, so
    ``estimated_parameters`` is a state output (no direct feedthrough: the block
    closes loops with a controller without an algebraic loop).

    Measured steps (``time_step=None``): a per-step discrete update, for a
    Simulator advanced from stamp to stamp (a replayed log): each update takes its
    step h from the context's time and the time of the previous update (kept in
    a third state group [t_prev, valid, updates]); the first update only records
    its time. The diagram must hold no other timed events (they would add steps
    between the stamps, where the block would take the held sample for a new one).

    The block is the same for every estimator of the protocol in
    drakeft.online (num_parameters, num_outputs, state_size, initial_state, step,
    estimate, excitation, rejected; optional status, information_matrix,
    information_vector).

    .. pydrake_system::

        name: EstimatorSystem
        input_ports:
        - regressor
        - torque
        output_ports:
        - estimated_parameters
        - excitation
        - status
        - information_matrix (if the estimator provides it)
        - information_vector (if the estimator provides it)

    - ``regressor``: S (N x P, row-major), e.g. AccelerationRegressor's or
      FilteredRegressor's ``regressor``.
    - ``torque``: y (N), in the units of S Phi (N m for a revolute joint).
    - ``estimated_parameters``: the estimate (P), in the units of Phi.
    - ``excitation``: estimator.excitation(state) (e.g. lambda_min of the
      information matrix), computed on evaluation.
    - ``status``: periodic: estimator.status(state) if it has one, else
      [rejected]; measured steps: [rejected, updates]. The first entry is the
      rejected-sample count.

    Args:
        estimator: an estimator object of the protocol above.
        time_step: h (s), > 0: the sampling period of the update; or None for
            measured steps.
        start_time: periodic only: no accumulation before this time (s); the
            state and the estimate stay at their initial values until then
            (0, the default: from t = 0).
    """

    def __init__(self, estimator, time_step: float | None, start_time: float = 0.0):
        super().__init__()
        missing = [a for a in _PROTOCOL if not hasattr(estimator, a)]
        if missing:
            raise ValueError(
                f"estimator {type(estimator).__name__} lacks {', '.join(missing)}"
            )
        if time_step is not None and not (
            isinstance(time_step, int | float)
            and math.isfinite(time_step)
            and time_step > 0
        ):
            raise ValueError(f"time_step must be finite and > 0, got {time_step!r}")
        if not (
            isinstance(start_time, int | float)
            and math.isfinite(start_time)
            and start_time >= 0
        ):
            raise ValueError(f"start_time must be finite and >= 0, got {start_time!r}")
        if start_time > 0 and time_step is None:
            raise ValueError("start_time needs a periodic time_step")
        self._estimator = estimator
        self._h = None if time_step is None else float(time_step)
        self._start = float(start_time)
        n = int(estimator.num_outputs)
        p = int(estimator.num_parameters)
        self._n, self._p = n, p
        x0 = np.asarray(estimator.initial_state(), dtype=float)
        if x0.shape != (int(estimator.state_size),):
            raise ValueError(
                f"initial_state() has shape {x0.shape}, state_size is "
                f"{estimator.state_size}"
            )
        self._regressor = self.DeclareVectorInputPort("regressor", BasicVector(n * p))
        self._torque = self.DeclareVectorInputPort("torque", BasicVector(n))
        self._state_index = self.DeclareDiscreteState(x0)
        self._estimate_index = self.DeclareDiscreteState(
            np.array(estimator.estimate(x0), dtype=float)
        )
        if self._h is None:
            # [t_prev, valid, updates]
            self._clock_index = self.DeclareDiscreteState(3)
            self.DeclarePerStepDiscreteUpdateEvent(self._update_measured)
        else:
            self._clock_index = None
            self.DeclarePeriodicDiscreteUpdateEvent(
                period_sec=self._h, offset_sec=0.0, update=self._update
            )
        xd = {self.xd_ticket()}
        self._estimated_parameters = self.DeclareStateOutputPort(
            "estimated_parameters", self._estimate_index
        )
        self._excitation = self.DeclareVectorOutputPort(
            "excitation",
            BasicVector(1),
            lambda c, o: o.SetAtIndex(0, float(estimator.excitation(self._x(c)))),
            prerequisites_of_calc=xd,
        )
        if self._h is None:
            size = 2

            def calc_status(context, output):
                clock = context.get_discrete_state(self._clock_index).get_value()
                output.SetFromVector([estimator.rejected(self._x(context)), clock[2]])
        elif hasattr(estimator, "status"):
            size = np.asarray(estimator.status(x0)).size

            def calc_status(context, output):
                output.SetFromVector(estimator.status(self._x(context)))
        else:
            size = 1

            def calc_status(context, output):
                output.SetAtIndex(0, float(estimator.rejected(self._x(context))))

        self._status = self.DeclareVectorOutputPort(
            "status", BasicVector(size), calc_status, prerequisites_of_calc=xd
        )
        self._information_matrix = None
        self._information_vector = None
        if hasattr(estimator, "information_matrix"):
            size = np.asarray(estimator.information_matrix(x0)).size
            self._information_matrix = self.DeclareVectorOutputPort(
                "information_matrix",
                BasicVector(size),
                lambda c, o: o.SetFromVector(
                    np.ravel(estimator.information_matrix(self._x(c)))
                ),
                prerequisites_of_calc=xd,
            )
        if hasattr(estimator, "information_vector"):
            size = np.asarray(estimator.information_vector(x0)).size
            self._information_vector = self.DeclareVectorOutputPort(
                "information_vector",
                BasicVector(size),
                lambda c, o: o.SetFromVector(estimator.information_vector(self._x(c))),
                prerequisites_of_calc=xd,
            )
        self.timing = {"update": 0.0, "calls": 0}

    @property
    def estimator(self):
        return self._estimator

    @property
    def num_parameters(self) -> int:
        return self._p

    @property
    def time_step(self) -> float | None:
        """h (s), or None for measured steps."""
        return self._h

    def get_input_port_regressor(self):
        return self._regressor

    def get_input_port_torque(self):
        return self._torque

    def get_output_port_estimated_parameters(self):
        return self._estimated_parameters

    def get_output_port_excitation(self):
        return self._excitation

    def get_output_port_status(self):
        return self._status

    def get_output_port_information_matrix(self):
        if self._information_matrix is None:
            raise ValueError(
                f"{type(self._estimator).__name__} has no information_matrix"
            )
        return self._information_matrix

    def get_output_port_information_vector(self):
        if self._information_vector is None:
            raise ValueError(
                f"{type(self._estimator).__name__} has no information_vector"
            )
        return self._information_vector

    def estimator_state(self, context) -> np.ndarray:
        """The estimator's state vector in ``context`` (a copy)."""
        return self._x(context).copy()

    def _x(self, context) -> np.ndarray:
        return context.get_discrete_state(self._state_index).get_value()

    def _update(self, context, discrete_state):
        if self._start > 0.0 and context.get_time() < self._start - 0.5 * self._h:
            return  # before start_time: no accumulation (the estimate stays)
        t0 = time.perf_counter()
        S = self._regressor.Eval(context).reshape(self._n, self._p)
        y = self._torque.Eval(context)
        x = discrete_state.get_mutable_value(self._state_index)
        self._estimator.step(x, self._h, S, y)
        discrete_state.get_mutable_value(self._estimate_index)[:] = (
            self._estimator.estimate(x)
        )
        self.timing["update"] += time.perf_counter() - t0
        self.timing["calls"] += 1

    def _update_measured(self, context, discrete_state):
        t0 = time.perf_counter()
        clock = discrete_state.get_mutable_value(self._clock_index)
        t = context.get_time()
        if clock[1] > 0.0 and t > clock[0]:
            S = np.ascontiguousarray(
                self._regressor.Eval(context).reshape(self._n, self._p)
            )
            y = np.ascontiguousarray(self._torque.Eval(context))
            x = discrete_state.get_mutable_value(self._state_index)
            if self._estimator.step(x, t - clock[0], S, y):
                clock[2] += 1.0
            discrete_state.get_mutable_value(self._estimate_index)[:] = (
                self._estimator.estimate(x)
            )
        clock[0] = t
        clock[1] = 1.0
        self.timing["update"] += time.perf_counter() - t0
        self.timing["calls"] += 1
