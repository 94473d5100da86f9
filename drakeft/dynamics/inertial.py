"""InertialRegressor: the Newton-Euler regressors of a serial MultibodyPlant.

Layer: numerics (reads the chain from a MultibodyPlant once; the compiled
recursion is drakeft.kernels.slotine_li on the drakeft.kernels.chain.ChainModel
built here). Conventions: the drakeft.dynamics package docstring.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex, PrismaticJoint, RevoluteJoint, WeldJoint
from pydrake.systems.framework import Context

from drakeft.dynamics.arrays import check_output, reject_complex
from drakeft.kernels.chain import ChainModel, chain_model
from drakeft.kernels.slotine_li import OK, PRISMATIC, REVOLUTE, ne_batch, ne_core
from drakeft.models import serial_chain_joints

__all__ = ["LINK_PARAMETER_LABELS", "InertialRegressor"]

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
                jtype[i] = REVOLUTE
                axis[i] = joint.revolute_axis()
            elif isinstance(joint, PrismaticJoint):
                jtype[i] = PRISMATIC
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
        chain = chain_model(jtype, axis, R_PF, p_PF, R_MB, p_MB, g_W)
        self._chain = chain
        self._C, self._work, self._ywork = chain
        self._shape = (n,)
        self._is_revolute = jtype == REVOLUTE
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
        q = self.check_vector("q", q)
        v = self.check_vector("v", v)
        vdot = self.check_vector("vdot", vdot)
        out = np.empty((self._n, 10 * self._n))
        self._run(("q", "v", "v", "vdot"), q, v, v, vdot, out)
        return check_output("regressor(q, v, vdot)", out)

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
        q = self.check_vector("q", q)
        v = self.check_vector("v", v)
        v_r = self.check_vector("v_r", v_r)
        vdot_r = self.check_vector("vdot_r", vdot_r)
        out = np.empty((self._n, 10 * self._n))
        self._run(("q", "v", "v_r", "vdot_r"), q, v, v_r, vdot_r, out)
        return check_output("slotine_li(q, v, v_r, vdot_r)", out)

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

    @property
    def chain(self) -> ChainModel:
        """The ChainModel (C, W, YW) of :func:`slotine_li_kernel`: the constant
        chain table and this object's shared scratch, for numba kernels that call
        it in their own compiled loop (the controllers' one-kernel control step).

        ``slotine_li_kernel(q, v, v_r, vdot_r, C, S, W, YW)`` writes S_r (N x 10N)
        into the C-contiguous float64 array S and returns 0, or k + 1 if argument
        k is not finite; nothing else is checked (see slotine_li_unchecked). W and
        YW are this object's shared scratch space.

        Callers inline it; numba's cache is keyed by every kernel source
        (drakeft._kernel_cache), so an edit to it recompiles them.
        """
        return self._chain

    def kernel_arguments(self) -> ChainModel:
        """The ChainModel (C, W, YW), a tuple: see :attr:`chain`."""
        return self._chain

    def regressor_batch(self, Q, V, Vdot) -> np.ndarray:
        """regressor over K samples: (K, N) arrays in, (K, N, 10N) out."""
        Q = self.check_batch("Q", Q, None)
        k = Q.shape[0]
        V = self.check_batch("V", V, k)
        Vdot = self.check_batch("Vdot", Vdot, k)
        out = np.empty((k, self._n, 10 * self._n))
        self._run_batch(("Q", "V", "V", "Vdot"), Q, V, V, Vdot, out)
        return check_output("regressor_batch(Q, V, Vdot)", out)

    def slotine_li_batch(self, Q, V, Vr, Vdotr) -> np.ndarray:
        """slotine_li over K samples: (K, N) arrays in, (K, N, 10N) out."""
        Q = self.check_batch("Q", Q, None)
        k = Q.shape[0]
        V = self.check_batch("V", V, k)
        Vr = self.check_batch("Vr", Vr, k)
        Vdotr = self.check_batch("Vdotr", Vdotr, k)
        out = np.empty((k, self._n, 10 * self._n))
        self._run_batch(("Q", "V", "Vr", "Vdotr"), Q, V, Vr, Vdotr, out)
        return check_output("slotine_li_batch(Q, V, Vr, Vdotr)", out)

    # ---- internals -------------------------------------------------------------

    def check_vector(self, name: str, x) -> np.ndarray:
        """x as a C-contiguous float (N,) array (no copy if it is one already).

        Raises:
            ValueError: complex, non-numeric or not of shape (N,), naming ``name``.
        """
        reject_complex(name, x)
        try:
            x = np.ascontiguousarray(x, dtype=float)  # no copy if already so
        except (TypeError, ValueError) as err:
            raise ValueError(
                f"{name} must be a numeric array of shape ({self._n},)"
            ) from err
        if x.shape != self._shape:
            raise ValueError(f"{name} must have shape ({self._n},), got {x.shape}")
        return x

    def check_batch(self, name: str, x, k: int | None) -> np.ndarray:
        """x as a C-contiguous float (K, N) array, with K = k unless k is None.

        Raises:
            ValueError: complex, non-numeric or of another shape, naming ``name``.
        """
        n = self._n
        reject_complex(name, x)
        try:
            x = np.asarray(x, dtype=float)
        except (TypeError, ValueError) as err:
            raise ValueError(f"{name} must be a numeric (K, {n}) array") from err
        if x.ndim != 2 or x.shape[1] != n or (k is not None and x.shape[0] != k):
            want = f"({'K' if k is None else k}, {n})"
            raise ValueError(f"{name} must have shape {want}, got {x.shape}")
        return np.ascontiguousarray(x)

    def _run(self, names, q, v, v_r, vdot_r, out) -> None:
        code = ne_core(q, v, v_r, vdot_r, self._C, out, self._work, self._ywork)
        if code != OK:
            x = (q, v, v_r, vdot_r)[code - 1]
            raise ValueError(f"{names[code - 1]} must be finite, got {x}")

    def _run_batch(self, names, Q, V, Vr, Vdotr, out) -> None:
        code, k = ne_batch(Q, V, Vr, Vdotr, self._C, out, self._work, self._ywork)
        if code != OK:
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
