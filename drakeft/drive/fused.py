"""The drive's steppers: the drive diagram advanced by Drake's Simulator
(:class:`DiagramStepper`, ``--path diagram``) or the same blocks' plain laws
called directly on preallocated buffers (:class:`FusedStepper`, ``--path
fused``, the default where it covers the config).

Both take the status inputs in place (``x`` = [q; v], ``tau``, ``xd`` =
[q_d; v_d], ``ad``), then ``advance_to(t)``; ``actuation()`` and
``estimate()`` are the diagram's outputs of those names.

The fused stepper runs the laws the diagram's LeafSystems wrap (one
implementation each): the FT controller's compiled step
(``drakeft.kernels.ft_control.ft_control_step`` with its law's kernel
constants), the FilteredRegressor's MomentumFilter and the EstimatorSystem's
drakeft.online estimator. It keeps Drake's event semantics exactly, so its
command stream and estimates are bitwise the diagram's:

- each block's periodic update (offset 0) fires at offset + k period, k the
  smallest with a time after the current one (LeafSystem's rule), all at
  t = 0 (Simulator.Initialize);
- ``advance_to(T)`` handles the updates due at the current time, then jumps to
  the next update time or T, whichever is first, and stops at T with the
  updates due at T pending (handled by the next call), as Simulator.AdvanceTo;
- the updates of one instant read the pre-update state: the controller runs
  first (it reads the estimator's estimate), then the estimator (it reads the
  filter's S_f, tau_f), then the filter, each in place.

Covered: the drive diagram of an AdaptiveFiniteTime controller with the split
estimator chain (FilteredRegressor -> EstimatorSystem), and with estimated
joint terms (friction, armature) their JointTermFeedforward, the Adder of the
two torques and the target's 0/1 selection (MatrixGain; as an index: D u is
u's entries exactly). Anything else raises :class:`NotFused`, whose
message names what (the drive then runs the diagram and says so).

Layer: builders.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.primitives import Adder, MatrixGain, PassThrough

from drakeft.drive.diagram import new_simulator
from drakeft.kernels.ft_control import ft_control_step
from drakeft.systems.controllers.adaptive_ft import (
    LEAKAGE_SIGN,
    AdaptiveFiniteTimeController,
)
from drakeft.systems.controllers.joint_terms import JointTermFeedforward
from drakeft.systems.estimators import EstimatorSystem
from drakeft.systems.regressors import FilteredRegressor

__all__ = ["PATHS", "DiagramStepper", "FusedStepper", "NotFused", "make_stepper"]

#: The drive's paths: "fused" (default; the diagram where not covered), "diagram".
PATHS = ("fused", "diagram")


class NotFused(ValueError):
    """A drive diagram the fused stepper does not cover (the reason)."""


class DiagramStepper:
    """The drive diagram on Drake's Simulator (the reference path)."""

    name = "diagram"

    def __init__(self, diagram, num_joints: int, has_estimate: bool):
        n = num_joints
        self.simulator, self.context, fixed = new_simulator(diagram, n)
        self._fixed = tuple(
            fixed[name]
            for name in (
                "estimated_state",
                "measured_torque",
                "desired_state",
                "desired_acceleration",
            )
        )
        self.x, self.tau = np.empty(2 * n), np.empty(n)
        self.xd, self.ad = np.empty(2 * n), np.empty(n)
        self._actuation = diagram.GetOutputPort("actuation")
        self._estimate = diagram.GetOutputPort("estimate") if has_estimate else None
        self._estimator_estimate = (
            diagram.GetOutputPort("estimator_estimate") if has_estimate else None
        )

    def advance_to(self, t: float) -> None:
        f = self._fixed
        f[0].SetFromVector(self.x)
        f[1].SetFromVector(self.tau)
        f[2].SetFromVector(self.xd)
        f[3].SetFromVector(self.ad)
        self.simulator.AdvanceTo(t)

    @property
    def time(self) -> float:
        return self.context.get_time()

    def actuation(self) -> np.ndarray:
        return self._actuation.Eval(self.context)

    def estimate(self) -> np.ndarray:
        return self._estimate.Eval(self.context)

    def estimator_estimate(self) -> np.ndarray:
        return self._estimator_estimate.Eval(self.context)


def _next_sample(t: float, period: float) -> float:
    """LeafSystem's next periodic update time (offset 0) after t."""
    if t < 0.0:
        return 0.0
    k = math.ceil(t / period)
    next_t = k * period
    if next_t <= t:
        next_t = (k + 1) * period
    return next_t


def _kind(system) -> str | None:
    """The role of a drive diagram's block the fused stepper runs, or None."""
    if isinstance(system, PassThrough):
        return "input"
    if isinstance(system, Adder):
        return "adder" if system.num_input_ports() == 2 else None
    for kind, cls in (
        ("controller", AdaptiveFiniteTimeController),
        ("feedforward", JointTermFeedforward),
        ("filter", FilteredRegressor),
        ("estimator", EstimatorSystem),
        ("selection", MatrixGain),
    ):
        if isinstance(system, cls):
            return kind
    return None


def _state(system, context, group: int) -> np.ndarray:
    """A copy of ``system``'s discrete state group in the root ``context``."""
    sub = system.GetMyContextFromRoot(context)
    return np.array(sub.get_discrete_state(group).get_value(), dtype=float)


class FusedStepper:
    """The drive diagram's blocks as their plain laws (see the module).

    Args:
        diagram: a drive diagram (drakeft.drive.diagram.build_drive_diagram).
        num_joints: N.

    Raises:
        NotFused: a block (or a wiring) not covered.
    """

    name = "fused"

    def __init__(self, diagram, num_joints: int):
        n = num_joints
        found = {}
        for system in diagram.GetSystems():
            kind = _kind(system)
            if kind is None or kind in found:
                raise NotFused(
                    f"block {system.get_name()!r} ({type(system).__name__}) is not "
                    "covered"
                )
            if kind != "input":
                found[kind] = system
        controller = found.get("controller")
        filt, est = found.get("filter"), found.get("estimator")
        feedforward, selection = found.get("feedforward"), found.get("selection")
        if controller is None:
            raise NotFused("the controller is not AdaptiveFiniteTime")
        if filt is None or est is None:
            raise NotFused("the estimator chain is not FilteredRegressor -> estimator")
        if (feedforward is None) != ("adder" not in found):
            raise NotFused("a feedforward without its sum")
        if est.time_step is None:
            raise NotFused("the estimator steps at measured times")
        context = diagram.CreateDefaultContext()
        self.x, self.tau = np.zeros(2 * n), np.zeros(n)
        self.xd, self.ad = np.zeros(2 * n), np.zeros(n)
        law = controller.law
        self._law = law
        self._constants = law.kernel_constants(controller.time_step, LEAKAGE_SIGN)
        # The controller's state groups: 0 tau, 1 Phi_hat (DiscreteJointController).
        self._tau_c = _state(controller, context, 0)
        self._phi = _state(controller, context, 1)
        f = filt.filter
        self._filter_step = f.step_state
        self._filter_state = _state(filt, context, 0)
        p = f.num_parameters
        o = 2 + n * p
        # S_f and tau_f are views of the filter's state (read before its
        # update, as Drake's pre-update state).
        self._S = self._filter_state[2:o].reshape(n, p)
        self._y = self._filter_state[o : o + n]
        self._estimator = est.estimator
        self._h_est = est.time_step
        # EstimatorSystem's groups: 0 the estimator's state, 1 the estimate.
        self._est_state = _state(est, context, 0)
        self._est = _state(est, context, 1)
        # The controller's target: the estimate, or its joint-term selection
        # (MatrixGain D: a 0/1 matrix with one 1 per row, so D u is u's
        # entries exactly, as an index).
        self._select = None
        if selection is not None:
            D = np.asarray(selection.D(), float)
            ones = D == 1.0
            if not (np.all(ones | (D == 0.0)) and np.all(ones.sum(axis=1) == 1)):
                raise NotFused("the target selection is not a 0/1 selection")
            self._select = np.argmax(ones, axis=1)
            self._target = self._est[self._select]
        else:
            self._target = self._est
        if self._target.size != law.num_parameters:
            raise NotFused("the estimate is not the controller's target")
        self._ff = None
        if feedforward is not None:
            self._ff = feedforward.law
            self._tau_ff = _state(feedforward, context, 0)
            self._command = np.empty(n)
        self._n = n
        self._periods = [controller.time_step, filt.time_step, est.time_step]
        if feedforward is not None:
            self._periods.append(feedforward.time_step)
        self._t = 0.0
        self._pending = [True] * len(self._periods)  # all fire at t = 0

    def _update(self, due) -> None:
        # Pre-update reads: the controller and the feedforward (they read the
        # estimate), the estimator (it reads the filter's state), the filter.
        x, xd, ad = self.x, self.xd, self.ad
        if due[0]:
            code = ft_control_step(
                x, xd, ad, self._target, *self._constants, self._phi, self._tau_c
            )
            if code:
                if code > 0:
                    self._law.raise_not_finite(code, x, xd, ad)
                self._law.floor_fallbacks += 1
        if len(due) > 3 and due[3]:
            n = self._n
            self._tau_ff[:] = self._ff.torque(
                x[:n], x[n:], xd[:n], xd[n:], ad, self._est
            )
        if due[2]:
            state = self._est_state
            self._estimator.step(state, self._h_est, self._S, self._y)
            self._est[:] = self._estimator.estimate(state)
            if self._select is not None:
                np.take(self._est, self._select, out=self._target)
        if due[1]:
            self._filter_step(self._filter_state, x, self.tau)

    def advance_to(self, t_final: float) -> None:
        """Simulator.AdvanceTo(t_final) (see the module)."""
        periods = self._periods
        while True:
            if any(self._pending):
                self._update(self._pending)
            t = self._t
            times = [_next_sample(t, h) for h in periods]
            t_next = min(times)
            if t_next <= t_final:
                self._t = t_next
                self._pending = [s == t_next for s in times]
            else:
                self._t = t_final
                self._pending = [False] * len(periods)
            if self._t >= t_final:
                return

    @property
    def time(self) -> float:
        return self._t

    def actuation(self) -> np.ndarray:
        """The command: the controller's torque (+ the feedforward's, in
        the Adder's order)."""
        if self._ff is None:
            return self._tau_c
        return np.add(self._tau_c, self._tau_ff, out=self._command)

    def estimate(self) -> np.ndarray:
        """The controller's parameter target (the diagram's ``estimate``)."""
        return self._target

    def estimator_estimate(self) -> np.ndarray:
        """The estimator's own estimate (``estimator_estimate``)."""
        return self._est


def make_stepper(built, path: str):
    """(stepper, note): the stepper of ``path`` for a DriveDiagram; ``note``
    is the one line saying why a fused path fell back to the diagram, or None.
    """
    if path not in PATHS:
        raise ValueError(f"path {path!r}: use one of {PATHS}")
    if path == "fused":
        try:
            return FusedStepper(built.diagram, built.num_joints), None
        except NotFused as e:
            note = f"path: diagram (the fused path does not cover this config: {e})"
    else:
        note = None
    return DiagramStepper(built.diagram, built.num_joints, built.has_estimate), note
