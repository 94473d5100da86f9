"""The kinematic experiment's measured end-effector position: the sensor
(forward kinematics of the simulated plant) and the paper's 1-dBW noise on it.

Layer: systems.
"""

from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem

from drakeft.systems.sensors.noise import add_additive_noise

__all__ = [
    "NOISE_POWER_1DBW_VARIANCE",
    "EndEffectorPositionSensor",
    "add_position_noise",
]

#: Variance of white Gaussian noise of power 1 dBW: 10^(1/10) (W = unit^2).
NOISE_POWER_1DBW_VARIANCE = 10.0**0.1


class EndEffectorPositionSensor(LeafSystem):
    r"""Measures the position p_0E of an end-effector frame E in a frame 0.

    Forward kinematics of the simulated MultibodyPlant (the truth, not the DH
    model under estimation):

        x = p_0E(q),  from X_0E = X_W0^-1 X_WE.

    The output depends on the ``state`` input only (direct feedthrough).

    .. pydrake_system::

        name: EndEffectorPositionSensor
        input_ports:
        - state
        output_ports:
        - position

    Args:
        plant: a finalized MultibodyPlant (the model to measure; a private context
            of it is used for the kinematics).
        frame_0: name of the measurement frame 0 (e.g. ``"dh_frame_0"``).
        frame_E: name of the end-effector frame E (e.g. ``"left_hand"``).
        model_instance: the arm to measure: ``state`` is then that model
            instance's state (``plant.get_state_output_port(model_instance)``)
            and the frames are looked up in it. None: the whole plant's state
            and frames.
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        frame_0: str,
        frame_E: str,
        model_instance: ModelInstanceIndex | None = None,
    ):
        super().__init__()
        if not plant.is_finalized():
            raise ValueError("EndEffectorPositionSensor needs a finalized plant")
        scope = () if model_instance is None else (model_instance,)
        for name in (frame_0, frame_E):
            if not plant.HasFrameNamed(name, *scope):
                where = "the plant" if not scope else "the model instance"
                raise ValueError(f"{where} has no frame named '{name}'")
        self._plant = plant
        self._plant_context = plant.CreateDefaultContext()
        self._frame_0 = plant.GetFrameByName(frame_0, *scope)
        self._frame_E = plant.GetFrameByName(frame_E, *scope)
        self._instance = model_instance
        nx = plant.num_multibody_states(*scope)
        self._nq = plant.num_positions(*scope)
        self._state = self.DeclareVectorInputPort("state", nx)
        self._position = self.DeclareVectorOutputPort(
            "position", BasicVector(3), self._calc_position
        )

    def get_input_port_state(self):
        return self._state

    def get_output_port_position(self):
        return self._position

    def _calc_position(self, context, output):
        q = self._state.Eval(context)[: self._nq]
        if self._instance is None:
            self._plant.SetPositions(self._plant_context, q)
        else:
            self._plant.SetPositions(self._plant_context, self._instance, q)
        X_0E = self._plant.CalcRelativeTransform(
            self._plant_context, self._frame_0, self._frame_E
        )
        output.SetFromVector(X_0E.translation())


def add_position_noise(
    builder: DiagramBuilder,
    position_port,
    sigma: float,
    sample_period: float,
    variance: float = NOISE_POWER_1DBW_VARIANCE,
):
    """Adds d(t) = sigma w(t) to a position signal (Section V-A, Figs. 8-13).

    w is white Gaussian noise of the given variance (1 dBW by default), drawn by
    a Drake RandomSource every ``sample_period`` seconds and held in between.
    Its seed is the diagram context's random state: call
    ``diagram.SetRandomContext(context, RandomGenerator(seed))`` to fix it.

    Args:
        builder: the DiagramBuilder.
        position_port: the OutputPort of the clean position (m).
        sigma: noise intensity sigma (dimensionless scale on w; m per unit w), > 0.
        sample_period: seconds between noise samples, > 0.
        variance: variance of w (1 dBW -> 10^0.1).

    Returns:
        (noisy_output_port, disturbance_output_port): x + d and d (m).
    """
    return add_additive_noise(
        builder,
        position_port,
        sigma,
        sample_period,
        variance,
        name="position_noise",
    )
