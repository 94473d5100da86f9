"""Drake Simulator monitors: a live progress line, and a divergence stop."""

from __future__ import annotations

import sys
import time
import weakref
from typing import TextIO

import numpy as np
from pydrake.systems.analysis import Simulator, SimulatorStatus
from pydrake.systems.framework import EventStatus

from drakeft.io import deferred_signals, termination_requested

#: simulator -> the ProgressMonitor last attached to it (pydrake's get_monitor
#: returns a new wrapper, not the Python object that was set).
_PROGRESS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


class ProgressMonitor:
    """Prints ``label: t / T s, realtime x, ETA`` on one terminal line.

    Attach it with :meth:`attach`; it is called by the Simulator after every step
    and redraws at most every ``interval`` seconds of wall time. It prints nothing
    when ``stream`` is not a terminal (CI logs, pipes), unless ``force`` is set.

    Args:
        label: name of the run, printed first.
        duration: total simulated time (s).
        stream: where to print (default sys.stderr).
        interval: minimum wall time between redraws (s).
        force: print even if ``stream`` is not a terminal.
    """

    def __init__(
        self,
        label: str,
        duration: float,
        stream: TextIO | None = None,
        interval: float = 0.25,
        force: bool = False,
    ):
        self.label = label
        self.duration = float(duration)
        self.stream = sys.stderr if stream is None else stream
        self.interval = float(interval)
        isatty = getattr(self.stream, "isatty", lambda: False)()
        self.enabled = force or isatty
        self._start_wall = None
        self._start_sim = 0.0
        self._last = -float("inf")
        self.num_calls = 0

    def attach(self, simulator: Simulator) -> ProgressMonitor:
        self._start_wall = time.perf_counter()
        self._start_sim = simulator.get_context().get_time()
        simulator.set_monitor(self)
        _PROGRESS[simulator] = self
        return self

    def line(self, sim_time: float, wall: float) -> str:
        elapsed = sim_time - self._start_sim
        rate = elapsed / wall if wall > 0 else float("inf")
        remaining = max(self.duration - sim_time, 0.0)
        if not (0 < rate < float("inf")):
            head = f"{self.label}: {sim_time:6.2f} / {self.duration:.2f} s sim"
            return head + ", starting"
        eta = remaining / rate
        return (
            f"{self.label}: {sim_time:6.2f} / {self.duration:.2f} s sim, "
            f"{rate:5.2f}x realtime, ETA {eta:5.1f} s"
        )

    def __call__(self, root_context) -> EventStatus:
        self.num_calls += 1
        if not self.enabled:
            return EventStatus.DidNothing()
        now = time.perf_counter()
        if self._start_wall is None:
            self._start_wall = now
        if now - self._last >= self.interval:
            self._last = now
            text = self.line(root_context.get_time(), now - self._start_wall)
            self.stream.write("\r" + text + "\x1b[K")
            self.stream.flush()
        return EventStatus.DidNothing()

    def finish(self) -> None:
        """Ends the progress line (call after AdvanceTo)."""
        if self.enabled and self._start_wall is not None:
            self.stream.write("\n")
            self.stream.flush()


_DID_NOTHING = EventStatus.DidNothing()
_BOUNDARY = SimulatorStatus.ReturnReason.kReachedBoundaryTime


class DivergenceMonitor:
    """Stops a simulation that diverged, as a Drake Simulator monitor.

    Every ``check_period`` simulated seconds (and at the first step) it calls
    each check with the root context; a check returns None when all is well, or
    a one-line reason. The first reason stops the simulation: the monitor
    returns ``EventStatus.ReachedTermination``, so ``AdvanceTo`` returns early
    and the logs so far stay readable, and :attr:`diverged` becomes
    ``{"time": t, "reason": reason}``.

    Attach it with :meth:`attach` after any other monitor (a ProgressMonitor):
    it keeps calling the monitor it finds.

    Args:
        checks: callables(root_context) -> str | None.
        check_period: simulated time between checks (s), >= 0 (0: every step).
    """

    def __init__(self, checks, check_period: float = 0.01):
        if not (check_period >= 0 and check_period < float("inf")):
            raise ValueError(f"check_period must be finite and >= 0: {check_period}")
        self.checks = list(checks)
        self.check_period = float(check_period)
        self.diverged: dict | None = None
        self._next = -float("inf")
        self._inner = None
        self._simulator = None

    def attach(self, simulator: Simulator) -> DivergenceMonitor:
        inner = simulator.get_monitor()
        if self._simulator is not simulator:
            self._inner = inner
        self._simulator = simulator
        simulator.set_monitor(self)
        return self

    def check(self, root_context) -> str | None:
        """Runs every check now; records and returns the first reason, if any."""
        for check in self.checks:
            reason = check(root_context)
            if reason is not None:
                self.diverged = {"time": root_context.get_time(), "reason": reason}
                return reason
        return None

    def __call__(self, root_context) -> EventStatus:
        # Called after every step: the common path is a few attribute reads.
        if termination_requested() is not None:
            # A stop signal whose exception C++ swallowed: end AdvanceTo, and
            # advance_or_diverge raises it.
            return EventStatus.ReachedTermination(None, "stop signal")
        status = _DID_NOTHING if self._inner is None else self._inner(root_context)
        t = root_context.get_time()
        if t >= self._next:
            self._next = t + self.check_period
            reason = self.check(root_context)
            if reason is not None:
                return EventStatus.ReachedTermination(None, f"diverged: {reason}")
        return status


def port_value(port, system):
    """A function of the root context: the value of ``system``'s output ``port``."""

    def value(root_context):
        return port.Eval(system.GetMyContextFromRoot(root_context))

    return value


def finite_check(label: str, evaluate):
    """A check: ``evaluate(root_context)`` holds only finite values."""

    def check(root_context):
        value = np.asarray(evaluate(root_context))
        if not np.all(np.isfinite(value)):
            bad = int(np.flatnonzero(~np.isfinite(value))[0])
            return f"{label} is not finite (entry {bad}: {value[bad]})"
        return None

    return check


def bound_check(label: str, unit: str, evaluate, bound):
    """A check: |evaluate(root_context)| <= bound entrywise (bound: scalar or
    vector); non-finite values fail too. ``label`` names the entries 1-based."""
    bound = np.asarray(bound, dtype=float)

    def check(root_context):
        value = np.abs(np.asarray(evaluate(root_context), dtype=float))
        over = ~(value <= bound)
        if np.any(over):
            i = int(np.flatnonzero(over)[0])
            b = float(np.broadcast_to(bound, value.shape)[i])
            return f"|{label}_{i + 1}| = {value[i]:.3g} {unit} > {b:.3g} {unit}"
        return None

    return check


def advance_or_diverge(
    simulator: Simulator, end_time: float, guard, time_step: float | None = None
) -> None:
    """Initializes and advances ``simulator`` to ``end_time``, stopping early
    when ``guard`` (a :class:`DivergenceMonitor`) finds the run diverged. An
    error thrown by a block while the state is already bad (e.g. a non-finite
    input) counts as divergence too; any other error propagates.

    With ``time_step`` (the period of the diagram's fastest periodic event, s)
    and a guard with ``check_period`` > 0 attached to ``simulator``, the
    simulator advances in chunks of ``check_period`` and the guard checks at
    each chunk's end, instead of being called back after every step (a Python
    call per step: 1.7 us of a 45-us step of the dynamic experiment). The chunk
    ends are the event times ``(k m) * time_step`` with m = check_period /
    time_step rounded, computed as Drake computes periodic event times, so the
    steps and the results are the same as in one AdvanceTo. The guard's inner
    monitor is called after every step, or at the chunk ends if a
    ProgressMonitor was attached to ``simulator`` (then it is taken to be the
    inner monitor).

    Stop signals (Ctrl-C, SIGTERM, SIGHUP, with drakeft.io's handlers) are
    deferred during the simulation: the guard ends it at the next step (or the
    next chunk's end) and :class:`drakeft.io.Terminated` is raised here.
    """
    chunks = (
        time_step is not None
        and guard.check_period > 0
        and guard._simulator is simulator
    )
    progress = None
    if chunks:
        stride = max(1, round(guard.check_period / time_step))
        if guard._inner is not None and _PROGRESS.get(simulator) is not None:
            # It redraws at most every 0.25 s of wall time: the chunk ends
            # are often enough, and spare a Python call per step.
            progress = _PROGRESS[simulator]
            simulator.clear_monitor()
        elif guard._inner is not None:
            simulator.set_monitor(guard._inner)
        else:
            simulator.clear_monitor()
    with deferred_signals():
        try:
            simulator.Initialize()
            if not chunks:
                simulator.AdvanceTo(end_time)
                return
            context = simulator.get_context()
            k = 0
            while context.get_time() < end_time:
                if termination_requested() is not None:
                    return  # deferred_signals raises Terminated
                if guard.check(context) is not None:
                    return
                k += 1
                boundary = min(float(k * stride) * time_step, end_time)
                status = simulator.AdvanceTo(boundary)
                if progress is not None:
                    progress(context)
                if status.reason() != _BOUNDARY:
                    return  # a termination event or the inner monitor ended it
            guard.check(context)
        except (RuntimeError, ValueError) as e:
            if termination_requested() is not None:
                return  # deferred_signals raises Terminated
            if guard.check(simulator.get_context()) is None:
                raise
            guard.diverged["reason"] += f" ({' '.join(str(e).split())[:120]})"
        finally:
            if chunks:
                guard.attach(simulator)
