"""A periodic Fourier-series excitation trajectory as a Drake source system."""

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import AffineSystem, MatrixGain, Multiplexer, Sine

from drakeft.excitation import FourierExcitation

__all__ = ["FourierTrajectorySource"]


class FourierTrajectorySource(Diagram):
    r"""Outputs a band-limited periodic joint reference q_d(t) and its derivatives.

    The reference is the Swevers-type Fourier series of
    `drakeft.excitation.FourierExcitation` (the paper's [15], Section V-B):

        q_d,i(t) = q_i0 + sum_l a_il/(omega_f l) sin(omega_f l t)
                        + b_il/(omega_f l) sin(omega_f l t - pi/2),

    with qdot_d and qddot_d its exact derivatives. It is built from Drake
    primitives only (no Python at run time): a ``Sine`` block with the 2 L
    basis waves sin(omega_f l t) and sin(omega_f l t - pi/2) and their two
    derivatives, and constant gains A = [a_il, b_il] / (omega_f l):

        [q_d; qdot_d] = blkdiag(A, A) [y; ydot] + [q0; 0],  qddot_d = A yddot.

    .. pydrake_system::

        name: FourierTrajectorySource
        output_ports:
        - desired_state
        - desired_acceleration

    ``desired_state`` is [q_d; qdot_d] (rad, rad/s), ``desired_acceleration`` is
    qddot_d (rad/s^2).

    Args:
        excitation: the trajectory coefficients (N joints, L harmonics).
    """

    def __init__(self, excitation: FourierExcitation):
        super().__init__()
        if not isinstance(excitation, FourierExcitation):
            raise ValueError(
                f"excitation must be a FourierExcitation, got {type(excitation)}"
            )
        self._excitation = excitation
        n, num = excitation.a.shape
        w = excitation.base_frequency * excitation.harmonics
        freqs = np.concatenate([w, w])
        phases = np.concatenate([np.zeros(num), np.full(num, -np.pi / 2)])
        A = np.hstack([excitation.a / w, excitation.b / w])  # (N, 2L)

        builder = DiagramBuilder()
        sine = builder.AddNamedSystem(
            "basis", Sine(np.ones(2 * num), freqs, phases, True)
        )
        mux = builder.AddNamedSystem("stack", Multiplexer([2 * num, 2 * num]))
        Z = np.zeros_like(A)
        state = builder.AddNamedSystem(
            "state_gain",
            AffineSystem(
                D=np.block([[A, Z], [Z, A]]),
                y0=np.concatenate([excitation.offset, np.zeros(n)]),
            ),
        )
        accel = builder.AddNamedSystem("acceleration_gain", MatrixGain(A))
        builder.Connect(sine.get_output_port(0), mux.get_input_port(0))
        builder.Connect(sine.get_output_port(1), mux.get_input_port(1))
        builder.Connect(mux.get_output_port(0), state.get_input_port())
        builder.Connect(sine.get_output_port(2), accel.get_input_port())
        self._desired_state_index = builder.ExportOutput(
            state.get_output_port(), "desired_state"
        )
        self._desired_acceleration_index = builder.ExportOutput(
            accel.get_output_port(), "desired_acceleration"
        )
        builder.BuildInto(self)

    @property
    def excitation(self) -> FourierExcitation:
        return self._excitation

    def get_output_port_desired_state(self):
        return self.get_output_port(self._desired_state_index)

    def get_output_port_desired_acceleration(self):
        return self.get_output_port(self._desired_acceleration_index)
