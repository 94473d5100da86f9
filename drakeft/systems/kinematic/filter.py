"""KinematicFilter: the filters of eq. (9) on the position regressor and x.

Layer: systems. Imports drakeft.online.kinematic and the sibling regressor.
"""

from __future__ import annotations

from pydrake.systems.framework import EventStatus, LeafSystem

from drakeft.online.kinematic import KinematicSampleFilter
from drakeft.systems.kinematic.regressor import PositionRegressorSampler

#: The status the periodic updates return (Drake copies it): made once.
_SUCCEEDED = EventStatus.Succeeded()

__all__ = ["KinematicFilter"]


class KinematicFilter(LeafSystem):
    r"""The first-order filters of eq. (9), discretized so that R_f theta = xdot_f.

    Wraps drakeft.online.kinematic.KinematicSampleFilter over its discrete state.

    One exact zero-order-hold discretization of l1 ydot + y = u, with
    a = exp(-h / l1), filters the sample vector u_k = [vec(W_a,k); x_k]
    (augmented position regressor and measured position):

        u_f,k = a u_f,k-1 + (1 - a) u_k-1,       u_f,0 = u_0,

    i.e. the continuous filter's output at t_k for the held input. The outputs
    pair the latest sample with it:

        R_f,k = (W_k - W_f,k) / l1,
        xdot_f,k = ((x_k - x_f,k) - (x0_k - x0_f,k)) / l1,

    so R_f theta = xdot_f holds to rounding for x = W theta + x0 (see the module
    docstring), and R_f,0 = 0, x_f(0) = x(0) as eq. (9) needs for R_f theta =
    (x - x_f)/l1 to hold from t = 0. (Eq. (9) as printed sets x_f(0) = 0, which
    injects |x(0)|/l1 of spurious velocity; ``zero_initial_position=True``
    reproduces that for comparison.)

    The state is set from the inputs by an initialization event, then updated
    every ``time_step``. The outputs are discrete state groups (no direct
    feedthrough, no Python on output evaluation). A sample with a non-finite
    entry is rejected: the state is held for that step and ``rejected_count``
    is incremented.

    .. pydrake_system::

        name: KinematicFilter
        input_ports:
        - position_regressor
        - measured_position
        output_ports:
        - filtered_regressor
        - filtered_velocity
        - rejected_count

    With a ``chain``, the block evaluates W_a itself (as KinematicRegressor
    does) and its first input is ``estimated_state`` (KinematicRegressor's)
    instead of ``position_regressor``: the same numbers, with one Python port
    evaluation per step less.

    Units: ``position_regressor`` as KinematicRegressor (m),
    ``measured_position`` x (m), ``filtered_regressor`` R_f (3 x h row-major,
    1/s), ``filtered_velocity`` xdot_f (m/s).

    Args:
        num_parameters: h, the number of unknown lengths.
        time_constant: l1 (s), > 0.
        time_step: sample period h (s), > 0.
        zero_initial_position: if True, start x_f at 0 as eq. (9) prints (wrong;
            for comparison only).
        chain: None (default: input ``position_regressor``), or a DHChain or
            JointFrameChain with h unknowns (input ``estimated_state``).
    """

    def __init__(
        self,
        num_parameters: int,
        time_constant: float,
        time_step: float = 1e-3,
        zero_initial_position: bool = False,
        chain=None,
    ):
        super().__init__()
        self._filter = KinematicSampleFilter(
            num_parameters, time_constant, time_step, zero_initial_position
        )
        h = self._filter.num_parameters
        self._h = h
        self._nw = self._filter.regressor_size
        self._nu = self._filter.sample_size
        if chain is None:
            self._sampler = None
            self._estimated_state = None
            self._position_regressor = self.DeclareVectorInputPort(
                "position_regressor", self._nw
            )
        else:
            self._sampler = PositionRegressorSampler(chain)
            if self._sampler.num_parameters != h:
                raise ValueError(
                    f"the chain has {self._sampler.num_parameters} unknowns, "
                    f"num_parameters is {h}"
                )
            self._position_regressor = None
            self._estimated_state = self.DeclareVectorInputPort(
                "estimated_state", self._sampler.state_size
            )
        self._measured_position = self.DeclareVectorInputPort("measured_position", 3)
        # Discrete state groups: 0 R_f, 1 xdot_f, 2 rejected count,
        # 3 internal [u_last (nu); u_f (nu)].
        self._g_Rf = self.DeclareDiscreteState(3 * h)
        self._g_xf = self.DeclareDiscreteState(3)
        self._g_count = self.DeclareDiscreteState(1)
        self._g_internal = self.DeclareDiscreteState(2 * self._nu)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(
            self._filter.time_step, 0.0, self._update
        )
        self._filtered_regressor = self.DeclareStateOutputPort(
            "filtered_regressor", self._g_Rf
        )
        self._filtered_velocity = self.DeclareStateOutputPort(
            "filtered_velocity", self._g_xf
        )
        self._rejected = self.DeclareStateOutputPort("rejected_count", self._g_count)

    @property
    def sample_filter(self) -> KinematicSampleFilter:
        """The Drake-free filter this block runs (drakeft.online.kinematic)."""
        return self._filter

    @property
    def time_step(self) -> float:
        return self._filter.time_step

    @property
    def time_constant(self) -> float:
        return self._filter.time_constant

    @property
    def _zero_x(self) -> bool:
        return self._filter.zero_initial_position

    @_zero_x.setter
    def _zero_x(self, value: bool) -> None:
        self._filter.zero_initial_position = bool(value)

    def get_input_port_position_regressor(self):
        if self._position_regressor is None:
            raise RuntimeError(
                "a KinematicFilter with a chain has no position_regressor input"
            )
        return self._position_regressor

    def get_input_port_estimated_state(self):
        if self._estimated_state is None:
            raise RuntimeError(
                "a KinematicFilter without a chain has no estimated_state input"
            )
        return self._estimated_state

    def _regressor_sample(self, context):
        """vec(W_a) of this step: the input, or the chain at the joint state."""
        if self._sampler is None:
            return self._position_regressor.Eval(context)
        return self._sampler(self._estimated_state.Eval(context))

    def get_input_port_measured_position(self):
        return self._measured_position

    def get_output_port_filtered_regressor(self):
        return self._filtered_regressor

    def get_output_port_filtered_velocity(self):
        return self._filtered_velocity

    def get_output_port_rejected_count(self):
        return self._rejected

    # ---------------------------------------------------------------- events
    def _initialize(self, context, discrete_state):
        finite, internal, Rf, xf = self._filter.initialize(
            self._regressor_sample(context),
            self._measured_position.Eval(context),
        )
        discrete_state.get_mutable_vector(self._g_count).SetAtIndex(
            0, 0.0 if finite else 1.0
        )
        discrete_state.get_mutable_vector(self._g_Rf).SetFromVector(Rf)
        discrete_state.get_mutable_vector(self._g_xf).SetFromVector(xf)
        discrete_state.get_mutable_vector(self._g_internal).SetFromVector(internal)
        return EventStatus.Succeeded()

    def _update(self, context, discrete_state):
        # discrete_state holds the current values on entry: the step writes
        # into it in place (one kernel call, nothing boxed back).
        if not self._filter.update(
            discrete_state.get_mutable_value(self._g_internal),
            self._regressor_sample(context),
            self._measured_position.Eval(context),
            discrete_state.get_mutable_value(self._g_Rf),
            discrete_state.get_mutable_value(self._g_xf),
        ):
            count = discrete_state.get_mutable_value(self._g_count)
            count[0] += 1.0
        return _SUCCEEDED
