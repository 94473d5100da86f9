"""advance_or_diverge in chunks (issue 14): the same steps as one AdvanceTo."""

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import LeafSystem

from drakeft.progress import DivergenceMonitor, advance_or_diverge, bound_check


class _Sampled(LeafSystem):
    """x' = a x + u with a discrete u updated every h from x: a sampled loop
    whose state depends on every step boundary (a split step changes it)."""

    def __init__(self, a: float, h: float):
        super().__init__()
        self._a = a
        self._x = self.DeclareContinuousState(1)
        self._u = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(h, 0.0, self._update)
        self.DeclareStateOutputPort("x", self._x)

    def _update(self, context, discrete_state):
        x = context.get_continuous_state_vector()[0]
        discrete_state.get_mutable_vector().SetFromVector([-0.3 * x + 0.1])

    def DoCalcTimeDerivatives(self, context, derivatives):
        x = context.get_continuous_state_vector()[0]
        u = context.get_discrete_state_vector()[0]
        derivatives.get_mutable_vector().SetFromVector([self._a * x + u])


def _simulate(a, h, end, chunked, check_period=0.05):
    system = _Sampled(a, h)
    simulator = Simulator(system)
    simulator.get_mutable_context().SetContinuousState([1.0])
    integrator = simulator.get_mutable_integrator()
    integrator.set_fixed_step_mode(True)
    integrator.set_maximum_step_size(h)
    port = system.get_output_port()
    dut = DivergenceMonitor(
        [bound_check("x", "m", lambda c: port.Eval(c), 1e3)], check_period
    )
    dut.attach(simulator)
    advance_or_diverge(simulator, end, dut, h if chunked else None)
    context = simulator.get_context()
    return context.get_time(), context.get_continuous_state_vector()[0], dut


def test_chunks_take_the_same_steps_as_one_advance():
    # 0.0005 s steps: k * 0.05 is not always (100 k) * 0.0005 in floating
    # point; the chunk ends must be the event times themselves.
    t_one, x_one, _ = _simulate(-0.7, 5e-4, 3.0, chunked=False)
    t_chunk, x_chunk, dut = _simulate(-0.7, 5e-4, 3.0, chunked=True)
    assert t_chunk == t_one
    assert x_chunk == x_one  # bitwise
    assert dut.diverged is None


def test_chunks_stop_a_diverged_run_within_one_check_period():
    # x' = x + u grows as ~e^t: |x| passes 1e3 near t = ln(1e3) = 6.9 s.
    t_one, _, one = _simulate(1.0, 1e-3, 20.0, chunked=False, check_period=0.0)
    t, x, dut = _simulate(1.0, 1e-3, 20.0, chunked=True, check_period=0.05)
    assert dut.diverged is not None and one.diverged is not None
    assert dut.diverged["reason"].startswith("|x_1| = ")
    assert one.diverged["time"] <= dut.diverged["time"] <= one.diverged["time"] + 0.05
    assert t == pytest.approx(dut.diverged["time"])
    assert math.isfinite(x) and abs(x) > 1e3


def test_the_monitor_is_attached_again_after_the_chunks():
    system = _Sampled(-0.7, 1e-3)
    simulator = Simulator(system)
    dut = DivergenceMonitor([lambda c: None], 0.05)
    dut.attach(simulator)
    advance_or_diverge(simulator, 0.2, dut, 1e-3)
    # AdvanceTo after the chunked run still calls the guard (per step).
    calls = []
    dut.checks.append(lambda c: calls.append(c.get_time()))
    simulator.AdvanceTo(0.5)
    assert len(calls) >= 5
    assert np.all(np.diff(calls) > 0)


def test_a_progress_monitor_is_called_at_the_chunk_ends():
    import io

    from drakeft.progress import ProgressMonitor

    system = _Sampled(-0.7, 1e-3)
    simulator = Simulator(system)
    stream = io.StringIO()
    progress = ProgressMonitor("run", 1.0, stream=stream, interval=0.0, force=True)
    progress.attach(simulator)
    dut = DivergenceMonitor([lambda c: None], 0.05)
    dut.attach(simulator)
    advance_or_diverge(simulator, 1.0, dut, 1e-3)
    assert progress.num_calls == 20  # one per 50-ms chunk, not one per step
    assert "run:   1.00 / 1.00 s sim" in stream.getvalue()
