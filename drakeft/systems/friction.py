"""Joint friction and armature on the plant side (issue 11, item 3).

Viscous friction is Drake's joint damping and armature is Drake's JointActuator
rotor inertia and gear ratio (``set_joint_terms``, before Finalize); the Coulomb
term (and an optional constant offset) is the ``CoulombFriction`` block on the
actuation path. drakeft.dynamics.JointModel / DynamicRegressor model the same
terms, with the same smoothing.

Layer: systems.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import BasicVector, LeafSystem

__all__ = ["CoulombFriction", "set_joint_terms"]


def _vector(name: str, value, n: int, allow_none: bool = True) -> np.ndarray | None:
    if value is None and allow_none:
        return None
    x = np.asarray(value, dtype=float)
    if x.ndim == 0:
        x = np.full(n, float(x))
    if x.shape != (n,) or not np.all(np.isfinite(x)) or np.any(x < 0):
        raise ValueError(f"{name} must be {n} finite values >= 0, got {value!r}")
    return x


def set_joint_terms(
    plant: MultibodyPlant,
    joint_names,
    *,
    viscous=None,
    armature=None,
    gear_ratio=None,
) -> None:
    """Sets joint damping and actuator rotor inertia on an unfinalized plant.

    Drake applies the damping d as the joint force -d v (a force element, so
    CalcInverseDynamics needs CalcForceElementsContribution), and adds the
    reflected inertia rotor_inertia * gear_ratio^2 of each JointActuator to the
    diagonal of the mass matrix.

    Args:
        plant: the MultibodyPlant, not finalized.
        joint_names: the N joint names (e.g. RobotModel.joint_names).
        viscous: damping per joint (N m s/rad or N s/m), N values or one, >= 0.
        armature: reflected inertia I_a per joint (kg m^2 or kg), >= 0: the
            actuator's rotor inertia is set to I_a / gear_ratio^2.
        gear_ratio: per joint (default 1), > 0.

    Raises:
        ValueError: finalized plant, unknown joint, joint without an actuator
            (with ``armature``), bad values.
    """
    if plant.is_finalized():
        raise ValueError("set_joint_terms needs an unfinalized plant")
    names = tuple(joint_names)
    n = len(names)
    d = _vector("viscous", viscous, n)
    ia = _vector("armature", armature, n)
    g = _vector("gear_ratio", gear_ratio, n)
    if g is not None and np.any(g == 0):
        raise ValueError(f"gear_ratio must be > 0, got {gear_ratio!r}")
    joints = []
    for name in names:
        if not plant.HasJointNamed(name):
            raise ValueError(f"the plant has no joint named {name!r}")
        joints.append(plant.GetJointByName(name))
    if d is not None:
        for joint, di in zip(joints, d, strict=True):
            joint.set_default_damping(float(di))
    if ia is not None:
        ratio = np.ones(n) if g is None else g
        actuators = {
            plant.get_joint_actuator(a).joint().index(): plant.get_joint_actuator(a)
            for a in plant.GetJointActuatorIndices()
        }
        for joint, ii, gi in zip(joints, ia, ratio, strict=True):
            act = actuators.get(joint.index())
            if act is None:
                raise ValueError(f"joint {joint.name()!r} has no actuator")
            act.set_default_gear_ratio(float(gi))
            act.set_default_rotor_inertia(float(ii) / float(gi) ** 2)


class CoulombFriction(LeafSystem):
    r"""Subtracts smooth Coulomb friction (and a constant offset) from a torque.

        tau_out = tau_in - f_c tanh(v / v_s) - f_o,

    elementwise per joint: the actuation the plant receives when the motor
    delivers tau_in through a joint with Coulomb friction f_c. tanh(v / v_s) is
    the smoothing (v_s = ``coulomb_velocity``): it is sign(v) outside |v| > 3 v_s
    to 0.5 %, and its slope f_c/v_s at v = 0 is a damping the plant's
    integrator must resolve (explicit RK2 at step h on a joint of inertia m
    needs h f_c / (v_s m) < 2). drakeft.dynamics.JointModel uses the same tanh,
    so the model matches the plant exactly.

    .. pydrake_system::

        name: CoulombFriction
        input_ports:
        - actuation
        - estimated_state
        output_ports:
        - actuation

    - input ``actuation``: tau_in (N), N m.
    - ``estimated_state``: the plant's state [q; v] (num_positions + num_velocities).
    - output ``actuation``: tau_out (N), to the plant's actuation input.

    Args:
        coulomb: f_c per joint (N m), >= 0.
        coulomb_velocity: v_s (rad/s), > 0.
        offset: f_o per joint (N m) (default 0).
        num_positions: size of q in ``estimated_state`` (default N).
        velocity_indices: index in v of each actuated joint (default 0..N-1).
        stribeck: optional stick-slip term above the Coulomb level, an object
            with ``excess_coulomb`` (f_s per joint, N m), ``velocity`` (v_st,
            rad/s, > 0) and ``coulomb_velocity`` (v_cs, rad/s, > 0), e.g. a
            drakeft.robots.StribeckFriction: the block then also subtracts
            f_s tanh(v / v_cs) exp(-(v / v_st)^2) (None: the output is the
            expression above, to the bit).
    """

    def __init__(
        self,
        coulomb,
        coulomb_velocity: float,
        *,
        offset=None,
        num_positions: int | None = None,
        num_velocities: int | None = None,
        velocity_indices=None,
        stribeck=None,
    ):
        super().__init__()
        fc = np.asarray(coulomb, dtype=float).ravel()
        n = fc.size
        if n < 1 or not np.all(np.isfinite(fc)) or np.any(fc < 0):
            raise ValueError(f"coulomb must be finite values >= 0, got {coulomb!r}")
        vs = float(coulomb_velocity)
        if not (math.isfinite(vs) and vs > 0):
            raise ValueError(
                f"coulomb_velocity must be finite and > 0, got {coulomb_velocity!r}"
            )
        fo = np.zeros(n) if offset is None else np.asarray(offset, float).ravel()
        if fo.shape != (n,) or not np.all(np.isfinite(fo)):
            raise ValueError(f"offset must be {n} finite values, got {offset!r}")
        nq = n if num_positions is None else int(num_positions)
        nv = n if num_velocities is None else int(num_velocities)
        idx = np.arange(n) if velocity_indices is None else np.asarray(velocity_indices)
        if idx.shape != (n,) or np.any(idx < 0) or np.any(idx >= nv):
            raise ValueError(
                f"velocity_indices must be {n} indices in [0, {nv}), got "
                f"{velocity_indices!r}"
            )
        self._fc, self._vs, self._fo = fc, vs, fo
        self._stribeck = None
        if stribeck is not None:
            fs = np.asarray(stribeck.excess_coulomb, dtype=float).ravel()
            v_st, v_cs = float(stribeck.velocity), float(stribeck.coulomb_velocity)
            if fs.shape != (n,) or not np.all(np.isfinite(fs)):
                raise ValueError(
                    f"stribeck.excess_coulomb must be {n} finite values, got {fs!r}"
                )
            for name, x in (("velocity", v_st), ("coulomb_velocity", v_cs)):
                if not (math.isfinite(x) and x > 0):
                    raise ValueError(
                        f"stribeck.{name} must be finite and > 0, got {x!r}"
                    )
            self._stribeck = (fs, v_st, v_cs)
        self._vidx = nq + idx.astype(np.intp)
        self._actuation_in = self.DeclareVectorInputPort("actuation", BasicVector(n))
        self._state = self.DeclareVectorInputPort("estimated_state", nq + nv)
        self._actuation_out = self.DeclareVectorOutputPort(
            "actuation", BasicVector(n), self._calc
        )

    @property
    def coulomb(self) -> np.ndarray:
        return self._fc.copy()

    @property
    def coulomb_velocity(self) -> float:
        return self._vs

    @property
    def offset(self) -> np.ndarray:
        return self._fo.copy()

    def get_input_port_actuation(self):
        return self._actuation_in

    def get_input_port_estimated_state(self):
        return self._state

    def get_output_port_actuation(self):
        return self._actuation_out

    @property
    def stribeck(self) -> tuple | None:
        """(f_s, v_st, v_cs) of the stick-slip term, or None."""
        if self._stribeck is None:
            return None
        fs, v_st, v_cs = self._stribeck
        return fs.copy(), v_st, v_cs

    def friction(self, v) -> np.ndarray:
        """f_c tanh(v / v_s) + f_o (+ the stick-slip term) for the joint
        velocities v (N,)."""
        v = np.asarray(v, float)
        return self._fc * np.tanh(v / self._vs) + self._fo + self._stick(v)

    def _stick(self, v) -> np.ndarray | float:
        if self._stribeck is None:
            return 0.0
        fs, v_st, v_cs = self._stribeck
        return fs * np.tanh(v / v_cs) * np.exp(-((v / v_st) ** 2))

    def _calc(self, context, output):
        tau = self._actuation_in.Eval(context)
        v = self._state.Eval(context)[self._vidx]
        if self._stribeck is None:
            output.SetFromVector(tau - self._fc * np.tanh(v / self._vs) - self._fo)
        else:
            output.SetFromVector(
                tau - self._fc * np.tanh(v / self._vs) - self._fo - self._stick(v)
            )
