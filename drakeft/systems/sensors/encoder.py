"""Joint encoders of finite resolution.

Layer: systems.
"""

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drakeft.systems.sensors.checks import check_vector

__all__ = ["EncoderQuantizer"]


class EncoderQuantizer(LeafSystem):
    r"""Joint encoders of finite resolution: rounds each position to a count.

        q_m,i = delta_i floor(q_i / delta_i + 1/2)     (delta_i > 0),
        q_m,i = q_i                                    (delta_i = 0: ideal),

    a mid-tread quantizer: |q_m - q| <= delta/2, and q = 0 reads 0. Stateless,
    direct feedthrough (it models the reading, not the sampling; put a
    SampleDelay before it for that).

    .. pydrake_system::

        name: EncoderQuantizer
        input_ports:
        - position
        output_ports:
        - quantized_position

    Args:
        resolution: delta (N,) in rad (revolute) or m (prismatic) per count,
            >= 0; e.g. 2 pi / 2^17 for a 17-bit encoder.
    """

    def __init__(self, resolution):
        super().__init__()
        res = np.asarray(resolution, dtype=float)
        if res.ndim != 1 or res.size < 1:
            raise ValueError(f"resolution must be a non-empty vector, got {res.shape}")
        res = check_vector("resolution", res, res.size)
        self._resolution = res
        self._active = res > 0
        self._inverse = np.where(
            self._active, 1.0 / np.where(self._active, res, 1.0), 0.0
        )
        n = res.size
        self._position = self.DeclareVectorInputPort("position", n)
        self._quantized = self.DeclareVectorOutputPort(
            "quantized_position", BasicVector(n), self._calc
        )

    @property
    def resolution(self) -> np.ndarray:
        return self._resolution.copy()

    def get_input_port_position(self):
        return self._position

    def get_output_port_quantized_position(self):
        return self._quantized

    def quantize(self, q) -> np.ndarray:
        """The closed form above, for a vector q."""
        q = np.asarray(q, dtype=float)
        counts = np.floor(q * self._inverse + 0.5)
        return np.where(self._active, counts * self._resolution, q)

    def _calc(self, context, output):
        output.SetFromVector(self.quantize(self._position.Eval(context)))
