"""Newton-Euler inertial regressors and their reduction to base parameters.

Layer: numerics. Implements Section II-B and III-B.2 of the paper (eqs. 4-6, 13-16).

Conventions (used everywhere in this module):

- The chain has N moving bodies B_1..B_N, one per revolute or prismatic joint,
  ordered base to tip as :func:`drakeft.models.serial_chain_joints` returns them.
  Bodies welded to a moving body ride on it and are lumped into it (for Baxter,
  ``left_hand`` is lumped into ``left_wrist``); bodies welded to the world are
  ignored. q, v, vdot are the joint positions (rad or m), velocities (rad/s or
  m/s) and accelerations (rad/s^2 or m/s^2) in that order.
- Link i contributes the 10 inertial parameters

      Phi_i = [m, m*cx, m*cy, m*cz, Ixx, Ixy, Ixz, Iyy, Iyz, Izz]

  where m is the mass (kg), c = p_BoBcm_B is the centre of mass measured from the
  body origin Bo and expressed in the body frame B (so m*c is in kg m), and the
  inertia entries (kg m^2) are those of I_BBo_B, the rotational inertia about the
  BODY ORIGIN Bo (not the COM) expressed in B. This is exactly the content of
  Drake's ``RigidBody.CalcSpatialInertiaInBodyFrame`` (M_BBo_B), which is why
  tau = S Phi matches ``MultibodyPlant.CalcInverseDynamics``. Phi stacks the
  Phi_i of the links base to tip (10 N entries).
- tau = S(q, v, vdot) Phi = M(q) vdot + C(q, v) v + g(q), with gravity included
  (eq. 6). Joint friction, joint damping and rotor (reflected) inertia are not
  part of InertialRegressor; DynamicRegressor appends them (JointModel) and gives
  the acceleration-free momentum form, MomentumFilter its filtered, sampled
  version (issue 11).

The recursion is written with spatial vectors in body coordinates (Featherstone's
notation, angular part first) and compiled with numba. Its Slotine-Li form is the
polarization of the Newton-Euler quadratic terms: with V_i = J_i v, V_r,i = J_i v_r,

    A_r,i = X_i A_r,i-1 + s_i vdot_r,i + (V_r,i x s_i v_i + V_i x s_i v_r,i) / 2
    f_i   = I_i A_r,i + (V_r,i x* I_i V_i + V_i x* I_i V_r,i) / 2
    tau_i = s_i^T (f_i + sum of the outboard f_j carried to B_i)

This gives C(q, v) v_r = sum_k Gamma_ijk(q) v_k v_r,j with the Christoffel symbols
of M (the unique C that is bilinear-symmetric, C(q, x) y = C(q, y) x), so
Mdot - 2C is skew-symmetric (Property 2). With v_r = v it is the ordinary
Newton-Euler recursion.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex, PrismaticJoint, RevoluteJoint, WeldJoint
from pydrake.systems.framework import Context

# The Newton-Euler kernel and its constants live in the Drake-free
# drakeft.kernels.slotine_li (so drakeft.online runs without pydrake); re-exported
# here under their old names.
from drakeft.kernels.slotine_li import C_AXIS as _C_AXIS  # noqa: F401
from drakeft.kernels.slotine_li import C_PMB as _C_PMB  # noqa: F401
from drakeft.kernels.slotine_li import C_PPF as _C_PPF  # noqa: F401
from drakeft.kernels.slotine_li import C_RMB as _C_RMB  # noqa: F401
from drakeft.kernels.slotine_li import C_RPF as _C_RPF  # noqa: F401
from drakeft.kernels.slotine_li import C_S as _C_S  # noqa: F401
from drakeft.kernels.slotine_li import C_TYPE as _C_TYPE  # noqa: F401
from drakeft.kernels.slotine_li import C_WIDTH as _C_WIDTH  # noqa: F401
from drakeft.kernels.slotine_li import OK as _OK  # noqa: F401
from drakeft.kernels.slotine_li import PRISMATIC as _PRISMATIC  # noqa: F401
from drakeft.kernels.slotine_li import REVOLUTE as _REVOLUTE  # noqa: F401
from drakeft.kernels.slotine_li import W_AR as _W_AR  # noqa: F401
from drakeft.kernels.slotine_li import W_D as _W_D  # noqa: F401
from drakeft.kernels.slotine_li import W_E as _W_E  # noqa: F401
from drakeft.kernels.slotine_li import W_R as _W_R  # noqa: F401
from drakeft.kernels.slotine_li import W_RFM as _W_RFM  # noqa: F401
from drakeft.kernels.slotine_li import W_RPM as _W_RPM  # noqa: F401
from drakeft.kernels.slotine_li import W_TMP as _W_TMP  # noqa: F401
from drakeft.kernels.slotine_li import W_V as _W_V  # noqa: F401
from drakeft.kernels.slotine_li import W_VR as _W_VR  # noqa: F401
from drakeft.kernels.slotine_li import W_WIDTH as _W_WIDTH  # noqa: F401
from drakeft.kernels.slotine_li import add_cross as _add_cross  # noqa: F401
from drakeft.kernels.slotine_li import all_finite as _all_finite  # noqa: F401
from drakeft.kernels.slotine_li import fill_link_regressor as _fill_link_regressor  # noqa: F401
from drakeft.kernels.slotine_li import motion_transform as _motion_transform  # noqa: F401
from drakeft.kernels.slotine_li import ne_batch as _ne_batch  # noqa: F401
from drakeft.kernels.slotine_li import ne_core as _ne_core  # noqa: F401
from drakeft.kernels.slotine_li import slotine_li_kernel  # noqa: F401
from drakeft.models import serial_chain_joints

#: Order and names of the 10 parameters of one link (see the module docstring).
LINK_PARAMETER_LABELS = (
    "m",
    "m*cx",
    "m*cy",
    "m*cz",
    "Ixx",
    "Ixy",
    "Ixz",
    "Iyy",
    "Iyz",
    "Izz",
)


# --------------------------------------------------------------------------------
# InertialRegressor
# --------------------------------------------------------------------------------


def _moving_ancestor(plant: MultibodyPlant, body, moving_indices: set):
    """The moving body (or the world) that `body` is welded to."""
    world = plant.world_body().index()
    while body.index() != world and body.index() not in moving_indices:
        joints = [
            plant.get_joint(j)
            for j in plant.GetJointIndices()
            if plant.get_joint(j).child_body().index() == body.index()
        ]
        if len(joints) != 1 or not isinstance(joints[0], WeldJoint):
            return None  # moved by a joint outside the chain, or floating
        body = joints[0].parent_body()
    return body


def _reject_complex(name: str, x) -> None:
    """ValueError if x holds complex numbers (numpy would drop the imaginary
    part on a cast to float, with only a warning)."""
    if np.iscomplexobj(x):
        raise ValueError(f"{name} must be real, got a complex array")


def _check_output(name: str, out: np.ndarray) -> np.ndarray:
    """ValueError if a regressor came out non-finite (overflow of huge inputs)."""
    if not math.isfinite(out.sum()):
        raise ValueError(f"{name} is not finite: the inputs are too large (overflow)")
    return out


def check_regressor_and_base(regressor, base_parameters, allow_no_base=True) -> None:
    """ValueError unless ``regressor`` is an InertialRegressor and
    ``base_parameters`` a BaseParameters of its standard parameters (or None,
    meaning all of them, when ``allow_no_base``)."""
    if not isinstance(regressor, InertialRegressor):
        raise ValueError(
            f"regressor must be an InertialRegressor, got {type(regressor).__name__}"
        )
    if base_parameters is None:
        if not allow_no_base:
            raise ValueError("base_parameters must be a BaseParameters, got None")
        return
    if not isinstance(base_parameters, BaseParameters):
        raise ValueError(
            "base_parameters must be a BaseParameters or None, got "
            f"{type(base_parameters).__name__}"
        )
    if base_parameters.num_standard != regressor.num_parameters:
        raise ValueError(
            f"base_parameters reduce {base_parameters.num_standard} standard "
            f"parameters, the regressor has {regressor.num_parameters}"
        )


class InertialRegressor:
    """Newton-Euler regressors of a fixed-base serial MultibodyPlant (eqs. 4-6).

    tau = regressor(q, v, vdot) @ parameters(context) reproduces the plant's
    inverse dynamics including gravity, and slotine_li(q, v, v_r, vdot_r) @ Phi
    = M(q) vdot_r + C(q, v) v_r + g(q) with Mdot - 2C skew-symmetric. See the module
    docstring for the parameter convention (inertia about each body origin, in the
    body frame).

    The kinematics (joint frames, axes, weld offsets) and gravity are read once,
    from the plant's default context, at construction; the inertial parameters are
    what the regressor is linear in and are read per context by ``parameters``.

    Args:
        plant: a finalized MultibodyPlant whose moving joints (of ``model_instance``,
            or of the whole plant) form a fixed-base serial chain of revolute and
            prismatic joints. Bodies welded to the chain's bodies are lumped in.
        model_instance: restrict to this model instance's joints (optional). The
            chain must then hang from the world through welds only.

    Raises:
        ValueError: unfinalized plant, non-serial chain, unsupported joints.
    """

    def __init__(self, plant: MultibodyPlant, model_instance=None):
        if not isinstance(plant, MultibodyPlant):
            raise ValueError(
                "InertialRegressor expects a MultibodyPlant, got "
                f"{type(plant).__name__}"
            )
        joints = serial_chain_joints(plant, model_instance)
        n = len(joints)
        context = plant.CreateDefaultContext()
        self._plant = plant
        self._joints = tuple(joints)
        moving = [j.child_body() for j in joints]
        moving_idx = {b.index() for b in moving}
        # Lump welded bodies into the moving body they hang from.
        groups: list[list] = [[b] for b in moving]
        position = {b.index(): i for i, b in enumerate(moving)}
        for b in range(plant.num_bodies()):
            body = plant.get_body(BodyIndex(b))
            if body.index() in moving_idx or body.index() == plant.world_body().index():
                continue
            anc = _moving_ancestor(plant, body, moving_idx)
            if anc is not None and anc.index() in position:
                groups[position[anc.index()]].append(body)
        self._groups = tuple(tuple(g) for g in groups)

        jtype = np.empty(n, dtype=np.int64)
        axis = np.empty((n, 3))
        R_PF = np.empty((n, 3, 3))
        p_PF = np.empty((n, 3))
        R_MB = np.empty((n, 3, 3))
        p_MB = np.empty((n, 3))
        parent_frame = plant.world_frame()
        for i, joint in enumerate(joints):
            if isinstance(joint, RevoluteJoint):
                jtype[i] = _REVOLUTE
                axis[i] = joint.revolute_axis()
            elif isinstance(joint, PrismaticJoint):
                jtype[i] = _PRISMATIC
                axis[i] = joint.translation_axis()
            else:  # serial_chain_joints already rejects these
                raise ValueError(f"unsupported joint '{joint.name()}'")
            axis[i] /= np.linalg.norm(axis[i])
            X_PF = plant.CalcRelativeTransform(
                context, parent_frame, joint.frame_on_parent()
            )
            X_MB = plant.CalcRelativeTransform(
                context, joint.frame_on_child(), joint.child_body().body_frame()
            )
            R_PF[i] = X_PF.rotation().matrix()
            p_PF[i] = X_PF.translation()
            R_MB[i] = X_MB.rotation().matrix()
            p_MB[i] = X_MB.translation()
            parent_frame = joint.child_body().body_frame()
        g_W = np.asarray(plant.gravity_field().gravity_vector(), float)
        # Motion subspace s_i in B: revolute (axis_B, p_BM x axis_B), prismatic
        # (0, axis_B), with axis_B = R_BM axis and p_BM = -R_BM p_MB.
        s = np.zeros((n, 6))
        for i in range(n):
            axis_B = R_MB[i].T @ axis[i]
            if jtype[i] == _REVOLUTE:
                s[i, :3] = axis_B
                s[i, 3:] = np.cross(-R_MB[i].T @ p_MB[i], axis_B)
            else:
                s[i, 3:] = axis_B
        C = np.zeros((n + 1, _C_WIDTH))
        C[:n, _C_TYPE] = jtype
        C[:n, _C_AXIS : _C_AXIS + 3] = axis
        C[:n, _C_RPF : _C_RPF + 9] = R_PF.reshape(n, 9)
        C[:n, _C_PPF : _C_PPF + 3] = p_PF
        C[:n, _C_RMB : _C_RMB + 9] = R_MB.reshape(n, 9)
        C[:n, _C_PMB : _C_PMB + 3] = p_MB
        C[:n, _C_S : _C_S + 6] = s
        C[n, 3:6] = -g_W  # the world's spatial acceleration (0, -g)
        C.setflags(write=False)
        self._C = C
        self._work = np.zeros((n + 1, _W_WIDTH))
        self._ywork = np.zeros((n, 6, 10))
        self._shape = (n,)
        self._is_revolute = jtype == _REVOLUTE
        self._n = n
        self._lower = np.array([j.position_lower_limits()[0] for j in joints])
        self._upper = np.array([j.position_upper_limits()[0] for j in joints])
        self._position_indices = np.array([j.position_start() for j in joints])
        self._velocity_indices = np.array([j.velocity_start() for j in joints])
        self._link_names = tuple(b.name() for b in moving)
        self._parameter_names = tuple(
            f"{label}({name})"
            for name in self._link_names
            for label in LINK_PARAMETER_LABELS
        )

    # ---- description -----------------------------------------------------------

    @property
    def plant(self) -> MultibodyPlant:
        return self._plant

    @property
    def num_joints(self) -> int:
        """N, the number of moving joints (and of links)."""
        return self._n

    @property
    def num_parameters(self) -> int:
        """10 N."""
        return 10 * self._n

    @property
    def joints(self) -> tuple:
        """The chain's joints, base to tip."""
        return self._joints

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name() for j in self._joints)

    @property
    def link_names(self) -> tuple[str, ...]:
        """Names of the moving bodies B_1..B_N (welded bodies are lumped into them)."""
        return self._link_names

    @property
    def lumped_body_names(self) -> tuple[tuple[str, ...], ...]:
        """Per link, the names of all the bodies lumped into it (itself first)."""
        return tuple(tuple(b.name() for b in g) for g in self._groups)

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """10 N names such as "m(left_wrist)", "m*cx(left_wrist)", "Ixx(left_wrist)"."""
        return self._parameter_names

    @property
    def position_lower_limits(self) -> np.ndarray:
        return self._lower.copy()

    @property
    def position_upper_limits(self) -> np.ndarray:
        return self._upper.copy()

    @property
    def position_indices(self) -> np.ndarray:
        """Index of each chain joint's position in the plant's q."""
        return self._position_indices.copy()

    @property
    def velocity_indices(self) -> np.ndarray:
        """Index of each chain joint's velocity in the plant's v."""
        return self._velocity_indices.copy()

    # ---- parameters ------------------------------------------------------------

    def parameters(self, plant_context: Context) -> np.ndarray:
        """The true Phi (10 N) of the plant in ``plant_context``.

        Per link: [m (kg), m*c (kg m, 3), I_BBo_B (kg m^2: xx, xy, xz, yy, yz, zz)],
        welded bodies included, about the moving body's origin and in its frame.
        """
        plant = self._plant
        plant.ValidateContext(plant_context)
        phi = np.empty(10 * self._n)
        for i, group in enumerate(self._groups):
            B = group[0]
            m = 0.0
            h = np.zeros(3)
            I_o = np.zeros((3, 3))
            for body in group:
                M_bbo_b = body.CalcSpatialInertiaInBodyFrame(plant_context)
                if body.index() != B.index():
                    X_Bb = plant.CalcRelativeTransform(
                        plant_context, B.body_frame(), body.body_frame()
                    )
                    M = M_bbo_b.ReExpress(X_Bb.rotation()).Shift(-X_Bb.translation())
                else:
                    M = M_bbo_b
                mb = M.get_mass()
                m += mb
                h += mb * np.asarray(M.get_com())
                I_o += M.CalcRotationalInertia().CopyToFullMatrix3()
            phi[10 * i : 10 * i + 10] = [
                m, h[0], h[1], h[2],
                I_o[0, 0], I_o[0, 1], I_o[0, 2], I_o[1, 1], I_o[1, 2], I_o[2, 2],
            ]  # fmt: skip
        return phi

    # ---- regressors ------------------------------------------------------------

    def regressor(self, q, v, vdot) -> np.ndarray:
        """S(q, v, vdot) (N x 10N) with S Phi = M vdot + C v + g (eq. 6), in N m or N.

        Args:
            q, v, vdot: joint positions, velocities, accelerations (N,).

        Raises:
            ValueError: wrong shape or non-finite values, naming the argument.
        """
        q = self._vector("q", q)
        v = self._vector("v", v)
        vdot = self._vector("vdot", vdot)
        out = np.empty((self._n, 10 * self._n))
        self._run(("q", "v", "v", "vdot"), q, v, v, vdot, out)
        return _check_output("regressor(q, v, vdot)", out)

    def slotine_li(self, q, v, v_r, vdot_r) -> np.ndarray:
        """S_r (N x 10N) with S_r Phi = M(q) vdot_r + C(q, v) v_r + g(q).

        C is the Christoffel-symbol factorization (so Mdot - 2C is skew-symmetric);
        slotine_li(q, v, v, vdot) == regressor(q, v, vdot).

        Args:
            q, v: joint positions and velocities (N,).
            v_r, vdot_r: reference velocity and acceleration (N,).

        Raises:
            ValueError: wrong shape or non-finite values, naming the argument.
        """
        q = self._vector("q", q)
        v = self._vector("v", v)
        v_r = self._vector("v_r", v_r)
        vdot_r = self._vector("vdot_r", vdot_r)
        out = np.empty((self._n, 10 * self._n))
        self._run(("q", "v", "v_r", "vdot_r"), q, v, v_r, vdot_r, out)
        return _check_output("slotine_li(q, v, v_r, vdot_r)", out)

    def slotine_li_unchecked(self, q, v, v_r, vdot_r, out=None) -> np.ndarray:
        """slotine_li without the shape and type checks: the control loop's path.

        The arguments MUST be C-contiguous float64 arrays of shape (N,), and ``out``
        (optional) a C-contiguous float64 (N, 10N) array to write into; nothing of
        that is checked (a wrong shape reads or writes out of bounds). Non-finite
        values are still rejected (the check is inside the compiled kernel).

        Every call reuses this object's scratch arrays. The kernel holds the GIL,
        so calls from several Python threads are safe, but do not call it from a
        numba-parallel or GIL-free context.
        """
        if out is None:
            out = np.empty((self._n, 10 * self._n))
        self._run(("q", "v", "v_r", "vdot_r"), q, v, v_r, vdot_r, out)
        return out

    def kernel_arguments(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(C, W, YW): the constant chain data and the scratch arrays of
        :func:`slotine_li_kernel`, for numba kernels that call it in their own
        compiled loop (the controllers' one-kernel control step).

        ``slotine_li_kernel(q, v, v_r, vdot_r, C, S, W, YW)`` writes S_r (N x 10N)
        into the C-contiguous float64 array S and returns 0, or k + 1 if argument
        k is not finite; nothing else is checked (see slotine_li_unchecked). W and
        YW are this object's shared scratch space.

        Callers inline it; numba's cache is keyed by every kernel source
        (drakeft._kernel_cache), so an edit to it recompiles them.
        """
        return self._C, self._work, self._ywork

    def regressor_batch(self, Q, V, Vdot) -> np.ndarray:
        """regressor over K samples: (K, N) arrays in, (K, N, 10N) out."""
        Q = self._batch("Q", Q, None)
        k = Q.shape[0]
        V = self._batch("V", V, k)
        Vdot = self._batch("Vdot", Vdot, k)
        out = np.empty((k, self._n, 10 * self._n))
        self._run_batch(("Q", "V", "V", "Vdot"), Q, V, V, Vdot, out)
        return _check_output("regressor_batch(Q, V, Vdot)", out)

    def slotine_li_batch(self, Q, V, Vr, Vdotr) -> np.ndarray:
        """slotine_li over K samples: (K, N) arrays in, (K, N, 10N) out."""
        Q = self._batch("Q", Q, None)
        k = Q.shape[0]
        V = self._batch("V", V, k)
        Vr = self._batch("Vr", Vr, k)
        Vdotr = self._batch("Vdotr", Vdotr, k)
        out = np.empty((k, self._n, 10 * self._n))
        self._run_batch(("Q", "V", "Vr", "Vdotr"), Q, V, Vr, Vdotr, out)
        return _check_output("slotine_li_batch(Q, V, Vr, Vdotr)", out)

    # ---- internals -------------------------------------------------------------

    def _vector(self, name: str, x) -> np.ndarray:
        _reject_complex(name, x)
        try:
            x = np.ascontiguousarray(x, dtype=float)  # no copy if already so
        except (TypeError, ValueError) as err:
            raise ValueError(
                f"{name} must be a numeric array of shape ({self._n},)"
            ) from err
        if x.shape != self._shape:
            raise ValueError(f"{name} must have shape ({self._n},), got {x.shape}")
        return x

    def _batch(self, name: str, x, k: int | None) -> np.ndarray:
        n = self._n
        _reject_complex(name, x)
        try:
            x = np.asarray(x, dtype=float)
        except (TypeError, ValueError) as err:
            raise ValueError(f"{name} must be a numeric (K, {n}) array") from err
        if x.ndim != 2 or x.shape[1] != n or (k is not None and x.shape[0] != k):
            want = f"({'K' if k is None else k}, {n})"
            raise ValueError(f"{name} must have shape {want}, got {x.shape}")
        return np.ascontiguousarray(x)

    def _run(self, names, q, v, v_r, vdot_r, out) -> None:
        code = _ne_core(q, v, v_r, vdot_r, self._C, out, self._work, self._ywork)
        if code != _OK:
            x = (q, v, v_r, vdot_r)[code - 1]
            raise ValueError(f"{names[code - 1]} must be finite, got {x}")

    def _run_batch(self, names, Q, V, Vr, Vdotr, out) -> None:
        code, k = _ne_batch(Q, V, Vr, Vdotr, self._C, out, self._work, self._ywork)
        if code != _OK:
            x = (Q, V, Vr, Vdotr)[code - 1][k]
            bad = (k, int(np.flatnonzero(~np.isfinite(x))[0]))
            raise ValueError(
                f"{names[code - 1]} must be finite; first non-finite entry at {bad}"
            )

    def sample_states(
        self,
        num_samples: int,
        seed: int = 0,
        velocity_scale=1.0,
        acceleration_scale=1.0,
    ):
        """Random (Q, V, Vdot), each (K, N): q uniform within the joint limits
        (revolute joints without finite limits in [-pi, pi], prismatic in [-1, 1] m),
        v and vdot normal with the given standard deviations."""
        if int(num_samples) < 1:
            raise ValueError(f"num_samples must be >= 1, got {num_samples}")
        rng = np.random.default_rng(seed)
        lo = self._lower.copy()
        hi = self._upper.copy()
        default = np.where(self._is_revolute, np.pi, 1.0)
        lo = np.where(np.isfinite(lo), lo, -default)
        hi = np.where(np.isfinite(hi), hi, default)
        k, n = int(num_samples), self._n
        Q = lo + (hi - lo) * rng.random((k, n))
        V = velocity_scale * rng.standard_normal((k, n))
        Vdot = acceleration_scale * rng.standard_normal((k, n))
        return Q, V, Vdot


# --------------------------------------------------------------------------------
# Joint terms (friction, armature) and the momentum form
# --------------------------------------------------------------------------------

#: Complex-step size of the momentum kernel (a power of two: the division is exact).
COMPLEX_STEP = 2.0**-66

# Flags of the joint terms in the kernels' ``jm`` array.
_JM_VISCOUS = 0
_JM_COULOMB = 1
_JM_OFFSET = 2
_JM_ARMATURE = 3
_JM_VS = 4  # smoothing velocity of the Coulomb term (0: sign)


@njit(cache=True, inline="always")
def _coulomb_shape(v, vs):
    """tanh(v / vs) for vs > 0, sign(v) for vs = 0."""
    if vs > 0.0:
        return np.tanh(v / vs)
    if v > 0.0:
        return 1.0
    if v < 0.0:
        return -1.0
    return 0.0


@njit(cache=True, inline="always")
def _joint_columns(v, a, jm, Y, fsign, asign):
    """Columns 10N.. of Y: per enabled term a diagonal N-block, in the order
    viscous (fsign v), Coulomb (fsign phi(v)), offset (fsign), armature (asign a)."""
    n = v.shape[0]
    b = 10 * n
    for i in range(n):
        for c in range(b, Y.shape[1]):
            Y[i, c] = 0.0
    if jm[_JM_VISCOUS] != 0.0:
        for i in range(n):
            Y[i, b + i] = fsign * v[i]
        b += n
    if jm[_JM_COULOMB] != 0.0:
        for i in range(n):
            Y[i, b + i] = fsign * _coulomb_shape(v[i], jm[_JM_VS])
        b += n
    if jm[_JM_OFFSET] != 0.0:
        for i in range(n):
            Y[i, b + i] = fsign
        b += n
    if jm[_JM_ARMATURE] != 0.0:
        for i in range(n):
            Y[i, b + i] = asign * a[i]


@njit(cache=True)
def _acceleration_core(q, v, vdot, C, W, YW, jm, Y):
    """Y (N x P) with Y Phi = (M + I_a) vdot + C v + g + f(v): the inertial columns
    from _ne_core (which writes only columns < 10N), then the joint terms.
    Returns _ne_core's code."""
    code = _ne_core(q, v, v, vdot, C, Y, W, YW)
    if code != _OK:
        return code
    _joint_columns(v, vdot, jm, Y, 1.0, 1.0)
    return _OK


@njit(cache=True)
def _momentum_core(q, v, Cn, Wc, YWc, Sc, qc, zc, vc, jm, Yp, Yc):
    """Y_p, Y_c (N x P) with Y_p Phi = (M + I_a) v and Y_c Phi = C^T v - g - f(v).

    One complex call of the identification kernel, with gravity negated (Cn:
    C with its gravity row negated), at q + i eps v, velocity i v and
    acceleration -i v / eps:

        _ne_core = M(q + i eps v)(-i v/eps) + C(q + i eps v, i v) i v - g(q + i eps v)
                 = [Mdot v - C v - g] - i [M v / eps] + O(eps),

    since M(q + i eps v) = M + i eps Mdot + O(eps^2) and the velocity terms are
    quadratic in the velocity ((i v)(i v) = -v v). With Mdot = C + C^T (C the
    Christoffel factorization), the real part is C^T v - g and -eps times the
    imaginary part is M v, both exact to rounding (eps = 2^-66: no difference
    is taken, and scaling by powers of two is exact). Rigid-body dynamics has
    no velocity x acceleration products, so the huge imaginary acceleration
    reaches the real part only through the O(eps) imaginary part of the joint
    transforms: as Mdot v. One call replaces a real call (C v + g) and a
    complex one (M(q + i eps v) v), 30 % less time (measured on Baxter: Y_c
    equal to the two-call form to 9.5e-16 relative, Y_p to rounding).

    qc, zc, vc are complex (N,) scratch, Wc, YWc, Sc the complex
    scratch of the kernel. Returns 0, 1 (q not finite) or 2 (v not finite).
    """
    n = q.shape[0]
    if not _all_finite(q):
        return 1
    if not _all_finite(v):
        return 2
    eps = COMPLEX_STEP
    inv = 1.0 / eps
    for i in range(n):
        qc[i] = complex(q[i], eps * v[i])
        vc[i] = complex(0.0, v[i])
        zc[i] = complex(0.0, -v[i] * inv)
    _ne_core(qc, vc, vc, zc, Cn, Sc, Wc, YWc)
    for i in range(n):
        for c in range(10 * n):
            Yc[i, c] = Sc[i, c].real
            Yp[i, c] = -eps * Sc[i, c].imag
    _joint_columns(v, v, jm, Yc, -1.0, 0.0)
    _joint_columns(v, v, jm, Yp, 0.0, 1.0)
    return _OK


@njit(cache=True)
def _momentum_filter_step(
    state, q, v, tau, consts, cols, Cn, Wc, YWc, Sc, qc, zc, vc, jm, Yp, Yc
):  # fmt: skip
    """MomentumFilter.step in place on state = [samples, rejected, vec(S_f), tau_f,
    vec(E), vec(F)]; consts = (a, (1 - a)/h, h). Returns 0, or 1/2 (q/v not
    finite), 3 (tau not finite): then the sample is skipped (see MomentumFilter)."""
    n = q.shape[0]
    p = cols.shape[0]
    a = consts[0]
    c = consts[1]
    h = consts[2]
    o_s = 2
    o_t = 2 + n * p
    o_e = o_t + n
    o_f = o_e + n * p
    code = _momentum_core(q, v, Cn, Wc, YWc, Sc, qc, zc, vc, jm, Yp, Yc)
    if code == _OK and not _all_finite(tau):
        code = 3
    if code != _OK:
        state[1] += 1.0
        for k in range(o_s, o_e):
            state[k] *= a  # both sides skip the interval: S_f Phi - tau_f keeps
        state[0] = 0.0  # re-anchor at the next good sample
        return code
    if state[0] == 0.0:  # anchor: E for a trapezoidal first interval
        for i in range(n):
            for j in range(p):
                k = i * p + j
                yc = Yc[i, cols[j]]
                state[o_e + k] = Yp[i, cols[j]] + 0.5 * h * yc
                state[o_f + k] = yc
        state[0] = 1.0
        return _OK
    # D_k = Y_p,k - w Y_c,k: trapezoid (w = h/2) on the first interval after an
    # anchor, Adams-Moulton 3 (w = 5h/12) after.
    w = 0.5 * h if state[0] == 1.0 else 5.0 * h / 12.0
    for i in range(n):
        for j in range(p):
            k = i * p + j
            yp = Yp[i, cols[j]]
            yc = Yc[i, cols[j]]
            state[o_s + k] = a * state[o_s + k] + c * (yp - w * yc - state[o_e + k])
            state[o_e + k] = yp + (2.0 * h / 3.0) * yc - (h / 12.0) * state[o_f + k]
            state[o_f + k] = yc
        state[o_t + i] = a * state[o_t + i] + (1.0 - a) * tau[i]
    state[0] = 2.0
    return _OK


@njit(cache=True)
def _momentum_filter_packed(state, q, v, tau, R, Z, cols):
    """_momentum_filter_step with its constants and scratch packed in one real
    and one complex buffer (numba's per-argument dispatch cost dominates a
    20-argument call; see MomentumFilter._pack for the layout)."""
    n = q.shape[0]
    pa = int(R[0])
    o = 1
    consts = R[o : o + 3]
    o += 3
    jm = R[o : o + 5]
    o += 5
    m = (n + 1) * _C_WIDTH
    Cn = R[o : o + m].reshape((n + 1, _C_WIDTH))
    o += m
    Yp = R[o : o + n * pa].reshape((n, pa))
    o += n * pa
    Yc = R[o : o + n * pa].reshape((n, pa))
    m = (n + 1) * _W_WIDTH
    Wc = Z[:m].reshape((n + 1, _W_WIDTH))
    o = m
    YWc = Z[o : o + 60 * n].reshape((n, 6, 10))
    o += 60 * n
    Sc = Z[o : o + 10 * n * n].reshape((n, 10 * n))
    o += 10 * n * n
    qc = Z[o : o + n]
    zc = Z[o + n : o + 2 * n]
    vc = Z[o + 2 * n : o + 3 * n]
    return _momentum_filter_step(
        state, q, v, tau, consts, cols, Cn, Wc, YWc, Sc, qc, zc, vc, jm, Yp, Yc
    )  # fmt: skip


@njit(cache=True)
def _momentum_filter_state(state, x, tau, R, Z, cols):
    """_momentum_filter_packed on a state vector x = [q; v] (2N)."""
    n = tau.shape[0]
    return _momentum_filter_packed(state, x[:n], x[n:], tau, R, Z, cols)


#: The compiled acceleration-form kernel with joint terms, for numba callers:
#: ``acceleration_kernel(q, v, vdot, C, W, YW, jm, Y)`` (DynamicRegressor.
#: acceleration_arguments gives C, W, YW, jm); returns 0 or k + 1 as _ne_core.
acceleration_kernel = _acceleration_core


class JointModel:
    """Which joint terms the model appends to the inertial regressor.

    Per joint i the torque gains (sign convention: the parameters of a passive,
    dissipative joint are >= 0)

        tau_i += f_v,i v_i + f_c,i phi(v_i) + f_o,i + I_a,i vdot_i,

    phi(v) = tanh(v / coulomb_velocity) (the plant's smooth Coulomb term of
    drakeft.systems.friction.CoulombFriction), or sign(v) for coulomb_velocity = 0.
    I_a is the reflected rotor inertia (kg m^2) that Drake adds to the diagonal of
    the mass matrix (rotor_inertia * gear_ratio^2). Columns come in blocks of N,
    in the order viscous, Coulomb, offset, armature, after the 10 N inertial ones.

    Args:
        viscous, coulomb, offset, armature: include the term.
        coulomb_velocity: v_s (rad/s or m/s), >= 0.
    """

    def __init__(
        self,
        *,
        viscous: bool = False,
        coulomb: bool = False,
        offset: bool = False,
        armature: bool = False,
        coulomb_velocity: float = 0.0,
    ):
        vs = float(coulomb_velocity)
        if not (np.isfinite(vs) and vs >= 0.0):
            raise ValueError(f"coulomb_velocity must be finite and >= 0, got {vs!r}")
        self.viscous = bool(viscous)
        self.coulomb = bool(coulomb)
        self.offset = bool(offset)
        self.armature = bool(armature)
        self.coulomb_velocity = vs

    @property
    def terms(self) -> tuple[str, ...]:
        """Enabled terms among ("viscous", "coulomb", "offset", "armature")."""
        return tuple(
            t for t in ("viscous", "coulomb", "offset", "armature") if getattr(self, t)
        )

    def flags(self) -> np.ndarray:
        return np.array(
            [self.viscous, self.coulomb, self.offset, self.armature, 0.0], float
        ) + np.array([0, 0, 0, 0, self.coulomb_velocity])

    def __repr__(self) -> str:
        return (
            f"JointModel(terms={self.terms}, coulomb_velocity={self.coulomb_velocity})"
        )


#: Parameter-name prefixes of the joint terms.
JOINT_PARAMETER_LABELS = {
    "viscous": "fv",
    "coulomb": "fc",
    "offset": "fo",
    "armature": "Ia",
}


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
    Y = _ne_core(q, v, v, vdot); Y_p and Y_c together from ONE call of the SAME
    kernel on complex q + i eps v, velocity i v, acceleration -i v/eps, with
    gravity negated (complex-step differentiation, eps = 2^-66: exact to
    rounding, no cancellation): its real part is Mdot v - C v - g = C^T v - g
    (the identity Mdot = C + C^T) and -eps times its imaginary part is M v
    (see _momentum_core), without a second recursion.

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
        C, W, YW = regressor.kernel_arguments()
        Cn = C.copy()  # gravity negated: see _momentum_core
        Cn[n, :] = -C[n, :]
        Cn.setflags(write=False)
        self._C, self._Cn, self._W, self._YW = C, Cn, W, YW
        self._Wc = np.zeros(W.shape, dtype=complex)
        self._YWc = np.zeros(YW.shape, dtype=complex)
        self._Sc = np.zeros((n, 10 * n), dtype=complex)
        self._qc = np.zeros(n, dtype=complex)
        self._zc = np.zeros(n, dtype=complex)
        self._vc = np.zeros(n, dtype=complex)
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
        q, v, vdot = r._vector("q", q), r._vector("v", v), r._vector("vdot", vdot)
        out = np.empty((self._n, self._p))
        self._check(
            _acceleration_core(q, v, vdot, self._C, self._W, self._YW, self._jm, out),
            ("q", "v", "v", "vdot"),
            (q, v, v, vdot),
        )
        return out

    def momentum(self, q, v) -> tuple[np.ndarray, np.ndarray]:
        """(Y_p, Y_c), each N x P: Y_p Phi = (M + I_a) v (generalized momentum,
        N m s), Y_c Phi = C^T v - g - f(v) (N m), so d/dt(Y_p Phi) = tau + Y_c Phi."""
        r = self._inertial
        q, v = r._vector("q", q), r._vector("v", v)
        Yp = np.empty((self._n, self._p))
        Yc = np.empty((self._n, self._p))
        self._check(self._momentum_into(q, v, Yp, Yc), ("q", "v"), (q, v))
        return Yp, Yc

    def kernel_arguments(self) -> tuple:
        """(Cn, Wc, YWc, Sc, qc, zc, vc, jm): the constant data (Cn: the
        chain's C with its gravity row negated, see _momentum_core) and shared
        complex scratch of the compiled momentum kernel (see MomentumFilter)."""
        return (
            self._Cn, self._Wc, self._YWc, self._Sc, self._qc, self._zc, self._vc,
            self._jm,
        )  # fmt: skip

    def acceleration_arguments(self) -> tuple:
        """(C, W, YW, jm) of the compiled acceleration-form kernel."""
        return self._C, self._W, self._YW, self._jm

    def _momentum_into(self, q, v, Yp, Yc) -> int:
        return _momentum_core(q, v, *self.kernel_arguments(), Yp, Yc)

    @staticmethod
    def _check(code, names, values) -> None:
        if code != _OK:
            raise ValueError(
                f"{names[code - 1]} must be finite, got {values[code - 1]}"
            )

    def regressor_batch(self, Q, V, Vdot) -> np.ndarray:
        """regressor over K samples: (K, N) arrays in, (K, N, P) out."""
        r = self._inertial
        Q = r._batch("Q", Q, None)
        k = Q.shape[0]
        V = r._batch("V", V, k)
        Vdot = r._batch("Vdot", Vdot, k)
        out = np.empty((k, self._n, self._p))
        args = self.acceleration_arguments()
        for i in range(k):
            code = _acceleration_core(Q[i], V[i], Vdot[i], *args, out[i])
            self._check(code, ("Q", "V", "V", "Vdot"), (Q[i], V[i], V[i], Vdot[i]))
        return out

    def momentum_batch(self, Q, V) -> tuple[np.ndarray, np.ndarray]:
        """momentum over K samples: (K, N) arrays in, two (K, N, P) out."""
        r = self._inertial
        Q = r._batch("Q", Q, None)
        V = r._batch("V", V, Q.shape[0])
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


class MomentumFilter:
    r"""The momentum form filtered by 1/(l s + 1), discretized for ZOH torque.

    Continuous form. Filter dp/dt = tau + Y_c Phi (p = Y_p Phi) through
    1/(l s + 1): with x_f the filtered x, s/(l s + 1) p = (p - p_f)/l, so

        tau_f = S_f Phi,   S_f = (Y_p - Y_p,f)/l - Y_c,f,

    exact from t_0 when p_f(t_0) = p(t_0) and tau_f(t_0) = Y_c,f(t_0) = 0. No
    acceleration appears anywhere.

    Discretization (samples t_k = t_0 + k h; the torque tau_k-1 is held over
    [t_k-1, t_k), as the plant's zero-order-hold actuation). Over one period the
    momentum balance is exact:

        p_k - p_k-1 = h tau_k-1 + int_{t_k-1}^{t_k} Y_c Phi dt.

    With a = exp(-h/l), c = (1 - a)/h and the third-order Adams-Moulton rule
    int ~ h/12 (5 Y_c,k + 8 Y_c,k-1 - Y_c,k-2) on the integral,

        tau_f,k = a tau_f,k-1 + (1 - a) tau_k-1                (exact ZOH filter)
        S_f,k   = a S_f,k-1 + c [(Y_p,k - Y_p,k-1)
                                 - h/12 (5 Y_c,k + 8 Y_c,k-1 - Y_c,k-2)],

    S_f,0 = 0, tau_f,0 = 0 and the trapezoidal rule h/2 (Y_c,1 + Y_c,0) on the
    first interval. tau_f is the continuous filter's output at t_k for the held
    torque; S_f is the same filter (pole a, gain c per unit momentum change)
    applied to the momentum increment: the discrete counterpart of
    (Y_p - Y_p,f)/l - Y_c,f. The residual e_k = S_f,k Phi - tau_f,k obeys
    e_k = a e_k-1 + c d_k with d_k = int Y_c Phi - rule = -h^4/24 d^3/dt^3 (Y_c Phi)
    + O(h^5) (and one h^3/12 term from the first interval, which decays as a^k), so

        |tau_f - S_f Phi| -> h^3/24 |d^3/dt^3 (C^T v - g - f(v))| + O(h^4),

    third order in h and independent of l (measured in tests/test_dynamics.py:
    a smooth Coulomb term, tanh(v/0.05), makes the third derivative large at
    velocity reversals; the trapezoidal rule left 3e-6 there at 1 kHz).

    A sample with a non-finite q, v or tau is skipped: both S_f and tau_f only
    decay by a over the missing interval (the residual recursion is unchanged),
    the next good sample re-anchors (trapezoid again), and the skip is counted.

    State (``state_size``): [samples (0 before the anchor, 1 after it, 2 later),
    rejected, vec(S_f) (N x P row-major), tau_f (N), vec(E), vec(F)] with
    E = Y_p + 2h/3 Y_c - h/12 Y_c,prev and F = Y_c at the previous sample.

    Args:
        regressor: a DynamicRegressor (or an InertialRegressor: no joint terms).
        base_parameters: a BaseParameters of that regressor's Phi to filter the
            base columns only (S_f in base coordinates), or None.
        time_constant: l (s), >= 2 time_step.
        time_step: h (s), > 0: the sampling (control) period.
    """

    def __init__(
        self, regressor, base_parameters=None, *, time_constant: float, time_step: float
    ):
        if isinstance(regressor, InertialRegressor):
            regressor = DynamicRegressor(regressor)
        if not isinstance(regressor, DynamicRegressor):
            raise ValueError(
                "regressor must be a DynamicRegressor or InertialRegressor, got "
                f"{type(regressor).__name__}"
            )
        h = float(time_step)
        if not (np.isfinite(h) and h > 0):
            raise ValueError(f"time_step must be finite and > 0, got {time_step!r}")
        tc = float(time_constant)
        if not (np.isfinite(tc) and tc >= 2.0 * h):
            raise ValueError(
                f"time_constant must be >= 2 time_steps ({2 * h:g} s), got "
                f"{time_constant!r}"
            )
        self._model = regressor
        self._base = base_parameters
        n = regressor.num_joints
        if base_parameters is not None:
            if base_parameters.num_standard != regressor.num_parameters:
                raise ValueError(
                    f"base_parameters has {base_parameters.num_standard} standard "
                    f"parameters, the regressor {regressor.num_parameters}"
                )
            cols = np.asarray(base_parameters.column_indices, dtype=np.intp)
        else:
            cols = np.arange(regressor.num_parameters, dtype=np.intp)
        self._cols = np.ascontiguousarray(cols)
        p = cols.size
        self.num_outputs = n
        self.num_parameters = p
        self.time_constant = tc
        self.time_step = h
        a = np.exp(-h / tc)
        self._consts = np.array([a, (1.0 - a) / h, h])
        self.state_size = 2 + 3 * n * p + n
        self._R, self._Z = self._pack(regressor)

    @property
    def regressor_model(self) -> DynamicRegressor:
        return self._model

    def initial_state(self) -> np.ndarray:
        return np.zeros(self.state_size)

    def step(
        self, state: np.ndarray, q: np.ndarray, v: np.ndarray, tau_previous: np.ndarray
    ) -> int:
        """One sample (q_k, v_k) and the torque held since the previous sample, in
        place on ``state`` (C-contiguous float64 arrays; shapes not checked). The
        torque of the first sample is not used. Returns 0, or a nonzero code
        when the sample was skipped (1: q, 2: v, 3: tau not finite)."""
        return _momentum_filter_packed(
            state, q, v, tau_previous, self._R, self._Z, self._cols
        )

    def step_state(self, state: np.ndarray, x: np.ndarray, tau_previous) -> int:
        """step with x = [q; v] (2N,) in one array (the LeafSystem's path)."""
        return _momentum_filter_state(
            state, x, tau_previous, self._R, self._Z, self._cols
        )

    def _pack(self, model: DynamicRegressor):
        """R = [P_all, consts (3), jm (5), Cn, Y_p, Y_c] (real) and
        Z = [Wc, YWc, Sc, qc, zc, vc] (complex), with this filter's own scratch."""
        Cn, Wc, YWc, *_, jm = model.kernel_arguments()
        n, pa = model.num_joints, model.num_parameters
        R = np.concatenate(
            [[float(pa)], self._consts, jm, Cn.ravel(), np.zeros(2 * n * pa)]
        )
        Z = np.zeros(Wc.size + YWc.size + 10 * n * n + 3 * n, dtype=complex)
        return R, Z

    def regressor(self, state: np.ndarray) -> np.ndarray:
        """S_f (N x P), a view of ``state``."""
        n, p = self.num_outputs, self.num_parameters
        return state[2 : 2 + n * p].reshape(n, p)

    def torque(self, state: np.ndarray) -> np.ndarray:
        """tau_f (N,), a view of ``state``."""
        o = 2 + self.num_outputs * self.num_parameters
        return state[o : o + self.num_outputs]

    def rejected(self, state: np.ndarray) -> int:
        return int(state[1])

    def run(self, Q, V, Tau) -> tuple[np.ndarray, np.ndarray]:
        """Filter K samples from the initial state: Q, V (K, N) and Tau (K, N) with
        Tau[k] held over [t_k, t_k+1) (Tau[-1] unused). Returns S_f (K, N, P) and
        tau_f (K, N) at every sample."""
        r = self._model.inertial
        Q = r._batch("Q", Q, None)
        k = Q.shape[0]
        V = r._batch("V", V, k)
        Tau = r._batch("Tau", Tau, k)
        state = self.initial_state()
        Sf = np.empty((k, self.num_outputs, self.num_parameters))
        tf = np.empty((k, self.num_outputs))
        prev = np.zeros(self.num_outputs)
        for i in range(k):
            code = self.step(state, Q[i], V[i], prev)
            if code != 0:
                raise ValueError(f"sample {i} is not finite (code {code})")
            Sf[i] = self.regressor(state)
            tf[i] = self.torque(state)
            prev = Tau[i]
        return Sf, tf


# --------------------------------------------------------------------------------
# Base parameters (SVD-MR, eqs. 13-16)
# --------------------------------------------------------------------------------

#: Default relative tolerances of BaseParameters (see its docstring).
REGRESSOR_RTOL = 1e-8
INFORMATION_RTOL = 1e-6

UNIDENTIFIABLE = "unidentifiable"
ALONE = "alone"
COMBINED = "combined"


class BaseParameters:
    """The base (identifiable) parameters of a regressor: the SVD-MR of eqs. 13-16.

    Every standard parameter k (a column W_k of the stacked regressor W) is

    - unidentifiable: W_k = 0 (no data ever depends on it);
    - identifiable alone: W_k is independent of all the other columns, i.e. e_k is
      in the row space of W (its row of the null-space basis Y2 of eq. 14 is zero);
    - identifiable in linear combination: the rest.

    Among the "combined" parameters, a greedy pass in the standard order
    (link 1 to N, [m, m*c, I] within a link) keeps a column if it is independent of
    the columns kept before it, and marks it dependent otherwise. The dependent
    columns are W_d = W_c beta for the kept combined columns W_c. Then

        Phi_r = [Phi_a, Phi'_c],   Phi'_c = Phi_c + beta Phi_d,   S_r = [S_a, S_c]

    so S_r Phi_r = S Phi for every (q, v, vdot) (Remark 4). The alone and combined
    base parameters each appear in the standard order. The selection is a function
    of the structure only, hence deterministic and the same for any exciting data.

    Tolerances: columns are first scaled to unit norm (the decisions are then
    independent of units). A column is zero if its norm is <= rtol * the largest
    column norm; a column is dependent if the norm of its residual after projection
    on the kept columns (a sine of an angle) is <= rtol; an entry of beta (in the
    scaled coordinates) is structurally zero if its magnitude is <= rtol. The
    count is checked against the numerical rank of the scaled W (singular values
    > rtol * sigma_max). Defaults: rtol = 1e-8 for regressor data (round-off is
    ~1e-14 and structural zeros of beta come out ~1e-11, while the weakest real
    independent direction is ~0.2 and the smallest real beta entry ~7e-5 on Baxter),
    and 1e-6 for an information matrix U = W^T W (whose square root carries
    round-off of ~1e-8).

    Construct with :meth:`from_regressor` or :meth:`from_information`.
    """

    def __init__(
        self, W: np.ndarray, parameter_names=None, rtol: float = REGRESSOR_RTOL
    ):
        """Reduction from any matrix W (rows x P) whose columns depend on each other
        as the regressor's do (e.g. stacked regressors)."""
        _reject_complex("W", W)
        W = np.asarray(W, dtype=float)
        if W.ndim != 2 or W.shape[0] < 1 or W.shape[1] < 1:
            raise ValueError(f"W must be a non-empty 2-D array, got shape {W.shape}")
        if not np.isfinite(W).all():
            raise ValueError("W must be finite")
        if not (0.0 < rtol < 1.0):
            raise ValueError(f"rtol must be in (0, 1), got {rtol}")
        p = W.shape[1]
        if parameter_names is None:
            parameter_names = [f"phi[{k}]" for k in range(p)]
        parameter_names = tuple(str(s) for s in parameter_names)
        if len(parameter_names) != p:
            raise ValueError(
                f"parameter_names has {len(parameter_names)} names for {p} columns"
            )
        self._standard_names = parameter_names
        self._rtol = float(rtol)

        norms = np.linalg.norm(W, axis=0)
        if norms.max() == 0.0:
            raise ValueError("W is zero: nothing is identifiable")
        nonzero = norms > rtol * norms.max()
        Wn = np.zeros_like(W)
        Wn[:, nonzero] = W[:, nonzero] / norms[nonzero]

        # Greedy independent-column selection in the standard order (CGS2).
        basis = np.zeros((W.shape[0], 0))
        kept, dependent = [], []
        for k in np.flatnonzero(nonzero):
            w = Wn[:, k]
            res = w - basis @ (basis.T @ w)
            res = res - basis @ (basis.T @ res)
            nr = np.linalg.norm(res)
            if nr > rtol:
                basis = np.column_stack([basis, res / nr])
                kept.append(k)
            else:
                dependent.append(k)
        kept = np.array(kept, dtype=int)
        dependent = np.array(dependent, dtype=int)

        sv = np.linalg.svd(Wn[:, nonzero], compute_uv=False)
        rank = int(np.sum(sv > rtol * sv[0]))
        if rank != kept.size:
            raise ValueError(
                f"inconsistent rank: {kept.size} independent columns but numerical "
                f"rank {rank}; excite more (more samples) or change rtol={rtol}"
            )
        self._singular_values = sv

        # beta in scaled coordinates: Wn_d = Wn_kept betan
        if dependent.size:
            betan, *_ = np.linalg.lstsq(Wn[:, kept], Wn[:, dependent], rcond=None)
            resid = np.linalg.norm(Wn[:, kept] @ betan - Wn[:, dependent], axis=0)
            if resid.max() > 1e3 * rtol:
                raise ValueError(
                    f"dependent columns are not combinations of the kept ones "
                    f"(residual {resid.max():.3g}); change rtol={rtol}"
                )
        else:
            betan = np.zeros((kept.size, 0))
        significant = np.abs(betan) > rtol
        in_combination = np.any(significant, axis=1)
        alone = kept[~in_combination]
        combined = kept[in_combination]
        beta_all = betan / norms[kept][:, None] * norms[dependent][None, :]
        order = np.concatenate(
            [np.flatnonzero(~in_combination), np.flatnonzero(in_combination)]
        )
        # Full beta (rows in the order of Phi_r) for the maps; the significant
        # entries only for the classification, the names and .beta.
        self._beta_full = beta_all[order]
        beta = np.where(significant, beta_all, 0.0)[in_combination]

        classification = [UNIDENTIFIABLE] * p
        for k in alone:
            classification[k] = ALONE
        for k in np.concatenate([combined, dependent]).astype(int):
            classification[k] = COMBINED
        self._classification = tuple(classification)
        self._alone = alone
        self._combined = combined
        self._dependent = dependent
        self._unidentifiable = np.flatnonzero(~nonzero)
        self._beta = beta
        self._columns = np.concatenate([alone, combined]).astype(np.intp)
        self._columns_total = p
        self._names = tuple(
            [parameter_names[k] for k in alone]
            + [self._combination_name(r) for r in range(combined.size)]
        )

    def _combination_name(self, r: int) -> str:
        name = self._standard_names[self._combined[r]]
        for c in np.flatnonzero(self._beta[r]):
            b = self._beta[r, c]
            sign = "-" if b < 0 else "+"
            coef = "" if abs(abs(b) - 1.0) < 1e-9 else f"{abs(b):.5g}*"
            name += f" {sign} {coef}{self._standard_names[self._dependent[c]]}"
        return name

    @classmethod
    def from_regressor(
        cls,
        regressor: InertialRegressor,
        num_samples: int = 100,
        seed: int = 0,
        rtol: float = REGRESSOR_RTOL,
    ) -> BaseParameters:
        """From ``regressor`` stacked over random states.

        q is uniform within the joint limits, v and vdot standard normal
        (InertialRegressor.sample_states); num_samples * N rows.

        Raises:
            ValueError: not a regressor of these types, or too few samples:
                when the rank found equals the number of rows, more rows could
                raise it, so the base found may be incomplete (P / N samples
                always rule that out: P rows for the P standard parameters).
        """
        if not isinstance(regressor, InertialRegressor | DynamicRegressor):
            raise ValueError(
                "regressor must be an InertialRegressor or DynamicRegressor, got "
                f"{type(regressor).__name__}"
            )
        if isinstance(num_samples, bool) or not isinstance(
            num_samples, int | np.integer
        ):
            raise ValueError(f"num_samples must be an integer, got {num_samples!r}")
        Q, V, Vdot = regressor.sample_states(num_samples, seed)
        S = regressor.regressor_batch(Q, V, Vdot)
        W = S.reshape(-1, regressor.num_parameters)
        dut = cls(W, regressor.parameter_names, rtol)
        if dut.num_base >= W.shape[0] and W.shape[0] < W.shape[1]:
            raise ValueError(
                f"from_regressor: {num_samples} samples x {regressor.num_joints} "
                f"joints = {W.shape[0]} rows reach rank {dut.num_base}, the row "
                "count: too few samples to find the full rank (use at least "
                f"{-(-regressor.num_parameters // regressor.num_joints)})"
            )
        return dut

    @classmethod
    def from_information(
        cls, U, parameter_names=None, rtol: float = INFORMATION_RTOL
    ) -> BaseParameters:
        """From an information matrix U = sum_k S_k^T S_k (eq. 13) accumulated
        along a trajectory (10N x 10N, symmetric positive semidefinite)."""
        _reject_complex("U", U)
        U = np.asarray(U, dtype=float)
        if U.ndim != 2 or U.shape[0] != U.shape[1]:
            raise ValueError(f"U must be square, got shape {U.shape}")
        if not np.isfinite(U).all():
            raise ValueError("U must be finite")
        U = 0.5 * (U + U.T)
        d = np.diag(U)
        if d.max() <= 0.0 or d.min() < 0.0:
            raise ValueError("U must be positive semidefinite and non-zero")
        # Scale to unit diagonal first so that small columns keep their accuracy,
        # then W = sqrt(Lambda) V^T D has W^T W = U.
        scale = np.sqrt(d)
        live = scale > rtol * scale.max()
        inv = np.where(live, 1.0 / np.where(live, scale, 1.0), 0.0)
        lam, vec = np.linalg.eigh(inv[:, None] * U * inv[None, :])
        if lam[0] < -1e3 * np.finfo(float).eps * lam[-1]:
            raise ValueError(
                f"U must be positive semidefinite (eigenvalue {lam[0]:.3g} of the "
                "unit-diagonal scaling)"
            )
        W = (np.sqrt(np.clip(lam, 0.0, None))[:, None] * vec.T) * scale[None, :]
        return cls(W, parameter_names, rtol)

    # ---- description -----------------------------------------------------------

    @property
    def num_standard(self) -> int:
        return len(self._standard_names)

    @property
    def num_base(self) -> int:
        """Number of base parameters, = rank of the stacked regressor."""
        return self._columns.size

    @property
    def num_alone(self) -> int:
        return self._alone.size

    @property
    def num_combined(self) -> int:
        """Number of base parameters that are linear combinations."""
        return self._combined.size

    @property
    def names(self) -> tuple[str, ...]:
        """Names of Phi_r, e.g. "m*cx(link3) + 0.36442*m(link4)"."""
        return self._names

    @property
    def standard_names(self) -> tuple[str, ...]:
        return self._standard_names

    @property
    def classification(self) -> tuple[str, ...]:
        """Per standard parameter: "unidentifiable", "alone" or "combined"."""
        return self._classification

    @property
    def column_indices(self) -> np.ndarray:
        """Standard-parameter index of each column of S_r (alone, then combined)."""
        return self._columns.copy()

    @property
    def alone_indices(self) -> np.ndarray:
        return self._alone.copy()

    @property
    def combined_indices(self) -> np.ndarray:
        """Standard indices of the combined base parameters' leading terms."""
        return self._combined.copy()

    @property
    def dependent_indices(self) -> np.ndarray:
        """Standard indices regrouped into the combined base parameters."""
        return self._dependent.copy()

    @property
    def unidentifiable_indices(self) -> np.ndarray:
        return self._unidentifiable.copy()

    @property
    def beta(self) -> np.ndarray:
        """(num_combined x num_dependent): Phi'_c = Phi_c + beta Phi_d.

        Entries at or below the tolerance are shown as 0 here and in the names;
        ``project`` keeps them (they are real when a model's joint frames are
        nearly but not exactly orthogonal, as with the URDF's 1.57079632679), so
        that Remark 4 holds to round-off."""
        return self._beta.copy()

    @property
    def singular_values(self) -> np.ndarray:
        """Singular values of the column-scaled nonzero columns of W."""
        return self._singular_values.copy()

    # ---- maps ------------------------------------------------------------------

    def reduce(self, S) -> np.ndarray:
        """S_r: the base columns of S (..., 10N) -> (..., num_base). No checks
        beyond the last dimension; cheap (one gather)."""
        if type(S) is not np.ndarray or S.dtype.kind == "c":
            _reject_complex("S", S)
            S = np.asarray(S, dtype=float)
        if S.ndim < 1 or S.shape[-1] != self._columns_total:
            raise ValueError(
                f"S must have {self._columns_total} columns, got shape {S.shape}"
            )
        return S.take(self._columns, axis=-1)

    def project(self, Phi) -> np.ndarray:
        """Phi_r = [Phi_a, Phi_c + beta Phi_d] from standard parameters (..., 10N)."""
        _reject_complex("Phi", Phi)
        Phi = np.asarray(Phi, dtype=float)
        if Phi.ndim < 1 or Phi.shape[-1] != self.num_standard:
            raise ValueError(
                f"Phi must have {self.num_standard} entries, got shape {Phi.shape}"
            )
        return Phi[..., self._columns] + Phi[..., self._dependent] @ self._beta_full.T
