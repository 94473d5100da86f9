"""Stop signals: SIGINT, SIGTERM and SIGHUP raise :class:`Terminated` (a
KeyboardInterrupt), or are recorded while a simulation runs
(:func:`deferred_signals`).
"""

from __future__ import annotations

import contextlib
import signal


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP arrived: unwinds like Ctrl-C (a KeyboardInterrupt)."""

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(signal.Signals(signum).name)


#: The signal that asked this process to stop, once one arrived.
_requested: int | None = None
#: > 0 while a simulation runs (see deferred_signals).
_deferring = 0


def _on_signal(signum, frame):
    global _requested
    _requested = signum
    if _deferring == 0:
        raise Terminated(signum)


def install_signal_handlers() -> dict:
    """SIGINT, SIGTERM and SIGHUP raise :class:`Terminated` (a KeyboardInterrupt)
    in the main thread, so that the ``except``/``finally`` blocks that clean up
    after Ctrl-C run for all three. Inside :func:`deferred_signals` the signal
    is only recorded. Call from the main thread.

    Returns:
        The previous handlers, for :func:`restore_signal_handlers`.
    """
    global _requested
    _requested = None
    return {
        sig: signal.signal(sig, _on_signal)
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
    }


def restore_signal_handlers(previous: dict) -> None:
    """Puts back the handlers that install_signal_handlers replaced."""
    for sig, handler in previous.items():
        signal.signal(sig, handler)


@contextlib.contextmanager
def deferred_signals():
    """Records stop signals instead of raising them, then raises on exit.

    A simulation calls back into Python from C++ (LeafSystems, monitors, numba
    kernels); an exception raised by a signal handler at such a point can be
    swallowed (pybind11 clears errors while it tries overloads) or corrupt the
    C++ side (measured: a double free, a numba SystemError). So a simulation
    runs inside this block, and its monitor ends the step once a signal was
    recorded (:func:`termination_requested`); the Terminated is raised here.
    """
    global _deferring
    _deferring += 1
    try:
        yield
    finally:
        _deferring -= 1
    raise_if_terminated()


def termination_requested() -> int | None:
    """The signal number that asked this process to stop, or None."""
    return _requested


def raise_if_terminated() -> None:
    """Raises :class:`Terminated` if a stop signal arrived."""
    if _requested is not None:
        raise Terminated(_requested)
