"""DynamicRegressor: the inertial regressor with joint terms, in acceleration
and momentum form.

Layer: numerics. The compiled kernels are drakeft.kernels.joint_terms and
drakeft.kernels.momentum.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Context

from drakeft.dynamics.inertial import InertialRegressor
from drakeft.dynamics.joint_model import JOINT_PARAMETER_LABELS, JointModel
from drakeft.kernels.chain import ChainData, chain_data, gravity_negated
from drakeft.kernels.joint_terms import acceleration_core
from drakeft.kernels.momentum import momentum_core
from drakeft.kernels.slotine_li import OK

__all__ = ["DynamicRegressor", "acceleration_kernel"]

#: The compiled acceleration-form kernel with joint terms, for numba callers:
#: ``acceleration_kernel(q, v, vdot, C, W, YW, jm, Y)`` (DynamicRegressor.
#: acceleration_arguments gives C, W, YW, jm); returns 0 or k + 1 as ne_core.
acceleration_kernel = acceleration_core


class DynamicRegressor:
    r"""The inertial regressor with joint terms, in acceleration and momentum form.

    Phi = [Phi_inertial (10 N, see the module docstring); the joint terms of
    ``joint_model`` (blocks of N)]. Two forms, linear in the same Phi:

    - acceleration form (eq. 6 plus the joint terms):
      Y(q, v, vdot) Phi = (M + I_a) vdot + C v + g + f(v) = tau;
    - momentum form: with p = (M(q) + I_a) v the generalized momentum,

          dp/dt = tau + C^T v - g - f(v),
          Y_p(q, v) Phi = p,   Y_c(q, v) Phi = C^T v - g - f(v),

      since M vdot + C v = d/dt(M v) - (Mdot - C) v and Mdot = C + C^T for the
      Christoffel C (Property 2). No acceleration appears.

    Both forms come from the one Newton-Euler kernel (``slotine_li_kernel``):
    Y = ne_core(q, v, v, vdot); Y_p and Y_c together from ONE call of the SAME
    kernel on complex q + i eps v, velocity i v, acceleration -i v/eps, with
    gravity negated (complex-step differentiation, eps = 2^-66: exact to
    rounding, no cancellation): its real part is Mdot v - C v - g = C^T v - g
    (the identity Mdot = C + C^T) and -eps times its imaginary part is M v
    (see momentum_core), without a second recursion.

    Args:
        regressor: an InertialRegressor (its kinematics and scratch are reused).
        joint_model: the joint terms (default: none).
    """

    def __init__(
        self, regressor: InertialRegressor, joint_model: JointModel | None = None
    ):
        if not isinstance(regressor, InertialRegressor):
            raise ValueError(
                "regressor must be an InertialRegressor, got "
                f"{type(regressor).__name__}"
            )
        jm = joint_model if joint_model is not None else JointModel()
        if not isinstance(jm, JointModel):
            raise ValueError(
                f"joint_model must be a JointModel, got {type(jm).__name__}"
            )
        self._inertial = regressor
        self._joint_model = jm
        n = regressor.num_joints
        self._n = n
        self._p = 10 * n + n * len(jm.terms)
        self._jm = jm.flags()
        self._jm.setflags(write=False)
        chain = regressor.chain
        self._chain = chain
        self._C, self._W, self._YW = chain
        self._Cn = gravity_negated(chain.C)  # see momentum_core
        self._data = chain_data(chain)
        names = list(regressor.parameter_names)
        for t in jm.terms:
            names += [
                f"{JOINT_PARAMETER_LABELS[t]}({j})" for j in regressor.joint_names
            ]
        self._names = tuple(names)

    # ---- description -----------------------------------------------------------

    @property
    def inertial(self) -> InertialRegressor:
        return self._inertial

    @property
    def joint_model(self) -> JointModel:
        return self._joint_model

    @property
    def plant(self) -> MultibodyPlant:
        return self._inertial.plant

    @property
    def num_joints(self) -> int:
        return self._n

    @property
    def num_parameters(self) -> int:
        """10 N + N per enabled joint term."""
        return self._p

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """The inertial names, then e.g. "fv(left_s0)", "fc(..)", "fo(..)", "Ia(..)"."""
        return self._names

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self._inertial.joint_names

    def term_indices(self, term: str) -> np.ndarray:
        """Indices in Phi of a joint term's N-block."""
        terms = self._joint_model.terms
        if term not in terms:
            raise ValueError(f"term {term!r} is not in the model {terms}")
        b = 10 * self._n + self._n * terms.index(term)
        return np.arange(b, b + self._n)

    # ---- parameters ------------------------------------------------------------

    def parameters(
        self, plant_context: Context, coulomb=None, offset=None
    ) -> np.ndarray:
        """The true Phi of the plant in ``plant_context``.

        Inertial part as InertialRegressor.parameters; viscous = the joints'
        damping (N m s/rad); armature = the actuators' reflected inertia
        rotor_inertia * gear_ratio^2 (kg m^2; 0 for an unactuated joint). The
        Coulomb and offset terms are not plant properties: pass them (N,)
        (default 0); they act through drakeft.systems.friction.CoulombFriction.
        """
        plant = self.plant
        n = self._n
        values = {}
        joints = self._inertial.joints
        values["viscous"] = np.array([j.GetDamping(plant_context) for j in joints])
        armature = np.zeros(n)
        for a in plant.GetJointActuatorIndices():
            act = plant.get_joint_actuator(a)
            for i, j in enumerate(joints):
                if act.joint().index() == j.index():
                    armature[i] = act.calc_reflected_inertia(plant_context)
        values["armature"] = armature
        for name, x in (("coulomb", coulomb), ("offset", offset)):
            x = np.zeros(n) if x is None else np.asarray(x, dtype=float)
            if x.shape != (n,) or not np.all(np.isfinite(x)):
                raise ValueError(f"{name} must be a finite ({n},) array, got {x!r}")
            values[name] = x
        parts = [self._inertial.parameters(plant_context)]
        parts += [values[t] for t in self._joint_model.terms]
        return np.concatenate(parts)

    # ---- regressors ------------------------------------------------------------

    def regressor(self, q, v, vdot) -> np.ndarray:
        """Y(q, v, vdot) (N x P): Y Phi = (M + I_a) vdot + C v + g + f(v) (N m, N)."""
        r = self._inertial
        q = r.check_vector("q", q)
        v = r.check_vector("v", v)
        vdot = r.check_vector("vdot", vdot)
        out = np.empty((self._n, self._p))
        self._check(
            acceleration_core(q, v, vdot, self._C, self._W, self._YW, self._jm, out),
            ("q", "v", "v", "vdot"),
            (q, v, v, vdot),
        )
        return out

    def momentum(self, q, v) -> tuple[np.ndarray, np.ndarray]:
        """(Y_p, Y_c), each N x P: Y_p Phi = (M + I_a) v (generalized momentum,
        N m s), Y_c Phi = C^T v - g - f(v) (N m), so d/dt(Y_p Phi) = tau + Y_c Phi."""
        r = self._inertial
        q, v = r.check_vector("q", q), r.check_vector("v", v)
        Yp = np.empty((self._n, self._p))
        Yc = np.empty((self._n, self._p))
        self._check(self._momentum_into(q, v, Yp, Yc), ("q", "v"), (q, v))
        return Yp, Yc

    @property
    def data(self) -> ChainData:
        """The shared complex workspace of the compiled momentum kernel."""
        return self._data

    def kernel_arguments(self) -> tuple:
        """(Cn, Wc, YWc, Sc, qc, zc, vc, jm): the constant data (Cn: the
        chain's C with its gravity row negated, see momentum_core), the shared
        complex scratch (:attr:`data`) and the joint-term flags of the compiled
        momentum kernel (see MomentumFilter)."""
        return (self._Cn, *self._data, self._jm)

    def acceleration_arguments(self) -> tuple:
        """(C, W, YW, jm) of the compiled acceleration-form kernel: the
        ChainModel and the joint-term flags."""
        return (*self._chain, self._jm)

    def _momentum_into(self, q, v, Yp, Yc) -> int:
        return momentum_core(q, v, *self.kernel_arguments(), Yp, Yc)

    @staticmethod
    def _check(code, names, values) -> None:
        if code != OK:
            raise ValueError(
                f"{names[code - 1]} must be finite, got {values[code - 1]}"
            )

    def regressor_batch(self, Q, V, Vdot) -> np.ndarray:
        """regressor over K samples: (K, N) arrays in, (K, N, P) out."""
        r = self._inertial
        Q = r.check_batch("Q", Q, None)
        k = Q.shape[0]
        V = r.check_batch("V", V, k)
        Vdot = r.check_batch("Vdot", Vdot, k)
        out = np.empty((k, self._n, self._p))
        args = self.acceleration_arguments()
        for i in range(k):
            code = acceleration_core(Q[i], V[i], Vdot[i], *args, out[i])
            self._check(code, ("Q", "V", "V", "Vdot"), (Q[i], V[i], V[i], Vdot[i]))
        return out

    def momentum_batch(self, Q, V) -> tuple[np.ndarray, np.ndarray]:
        """momentum over K samples: (K, N) arrays in, two (K, N, P) out."""
        r = self._inertial
        Q = r.check_batch("Q", Q, None)
        V = r.check_batch("V", V, Q.shape[0])
        Yp = np.empty((Q.shape[0], self._n, self._p))
        Yc = np.empty_like(Yp)
        for i in range(Q.shape[0]):
            self._check(
                self._momentum_into(Q[i], V[i], Yp[i], Yc[i]), ("Q", "V"), (Q[i], V[i])
            )
        return Yp, Yc

    def sample_states(
        self,
        num_samples: int,
        seed: int = 0,
        velocity_scale=1.0,
        acceleration_scale=1.0,
    ):
        """As InertialRegressor.sample_states."""
        return self._inertial.sample_states(
            num_samples, seed, velocity_scale, acceleration_scale
        )
