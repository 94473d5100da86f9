"""A live progress line for long simulations, as a Drake Simulator monitor."""

from __future__ import annotations

import sys
import time
from typing import TextIO

from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus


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
