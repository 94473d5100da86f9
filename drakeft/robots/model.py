"""RobotModel: one arm as the numerics and the builders need it.

Layer: models. Imports numerics (dynamics) only.
"""

from __future__ import annotations

import logging
import math
from functools import cached_property
from pathlib import Path

import numpy as np
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

from drakeft.dynamics import BaseParameters, InertialRegressor
from drakeft.resources import excitations_dir
from drakeft.robots.config import RobotConfig, RobotError
from drakeft.robots.config_io import (
    check_coulomb_friction,
    check_stribeck,
    config_key,
    one_line,
    robot_config,
)
from drakeft.robots.registry import ROBOTS
from drakeft.robots.urdf import (
    ALIGNMENT_TOLERANCE,
    AXIS_LENGTH_SCALE,
    DrakeWarnings,
    prepare,
)

__all__ = ["RobotModel"]

#: The logger of drakeft.robots (its name kept from the single module).
_log = logging.getLogger("drakeft.robots")


class RobotModel:
    """One arm as the numerics and the builders need it (use :func:`load_robot`).

    Attributes:
        config: the completed RobotConfig (absolute urdf, registry defaults in).
        name: config.name.
        num_joints: N, the moving joints after locking.
        joint_names: the moving joints, base to tip (also the actuator order).
        link_names: the moving bodies, base to tip.
        base_frame: the link welded to the world.
        end_effector: the end-effector frame's name.
        plant: a finalized continuous MultibodyPlant holding only this arm, for
            numerics (shared: do not change its parameters).
        regressor: InertialRegressor(plant).
        base: BaseParameters.from_regressor(regressor) (100 random states, seed 0).
        phi: the true standard parameters (10 N); phi_r: the true base parameters.
        position_lower, position_upper: joint ranges (rad or m; +-inf if none).
        velocity_limit: (rad/s or m/s; inf if none). effort_limit: (N m or N).
        q_ready: the ready pose (see ``default_ready_pose``).
        joint_damping: URDF joint damping (N m s/rad), per joint;
            damping_in_plant: whether the plant keeps it.
        reflected_inertia: rotor inertia * gear ratio^2 (kg m^2) per joint from
            the URDF's drake: tags; rotor_inertia_in_plant: whether kept.
        dropped_meshes: filenames of the meshes that could not be found.
        parser_warnings: what Drake's parser said (not printed).
        notes: one line per way the plant departs from the URDF or from the
            regressor's model, for the user.
    """

    def __init__(self, config: RobotConfig):
        if not (config.urdf and Path(config.urdf).is_absolute()):
            config = robot_config(config)
        self.config = config
        self.name = config.name
        self._prepared = prepare(config)
        prep = self._prepared
        plant = MultibodyPlant(0.0)
        instance, info = self._add(plant, "")
        plant.Finalize()
        self.plant = plant
        self.parser_warnings: tuple[str, ...] = info["warnings"]
        self.joint_damping = info["damping"]
        self.damping_in_plant = config.joint_damping == "keep"
        self.reflected_inertia = info["reflected"]
        self.rotor_inertia_in_plant = config.rotor_inertia == "keep"
        self._added_actuators = info["added"]
        self.regressor = InertialRegressor(self.plant, instance)
        if self.regressor.joint_names != prep.chain:
            raise RobotError(
                f"internal: chain {prep.chain} parsed as {self.regressor.joint_names}"
            )
        self.num_joints = self.regressor.num_joints
        check_coulomb_friction(config.coulomb_friction, self.num_joints)
        check_stribeck(config.stribeck, config.coulomb_friction, self.num_joints)
        self.joint_names = self.regressor.joint_names
        self.link_names = self.regressor.link_names
        self.base_frame = prep.base
        self.end_effector = config.end_effector or prep.tip
        if not self.plant.HasFrameNamed(self.end_effector, instance):
            raise RobotError(
                f"end_effector: the model has no frame {self.end_effector!r}"
            )
        context = self.plant.CreateDefaultContext()
        self.phi = self.regressor.parameters(context)
        self.position_lower = self.regressor.position_lower_limits
        self.position_upper = self.regressor.position_upper_limits
        joints = self.regressor.joints
        self.velocity_limit = np.array([j.velocity_upper_limits()[0] for j in joints])
        acts = [
            self.plant.get_joint_actuator(i)
            for i in self.plant.GetJointActuatorIndices()
        ]
        self.effort_limit = np.array([a.effort_limit() for a in acts])
        self.q_ready = self._ready_pose()
        self._base_cache: dict = {}
        self.dropped_meshes: tuple[str, ...] = tuple(prep.dropped)
        if prep.dropped:
            _log.warning(
                "drakeft: %s: dropped %d mesh(es) that could not be found (first: "
                "%s); dynamics uses only the inertials",
                Path(config.urdf).name,
                len(prep.dropped),
                prep.dropped[0],
            )
        notes = []
        if prep.dropped:
            notes.append(f"{len(prep.dropped)} missing mesh(es) dropped")
        if prep.collision_dropped:
            kinds = sorted({Path(f).suffix for f in prep.collision_dropped})
            notes.append(
                f"{len(prep.collision_dropped)} collision mesh(es) dropped: Drake "
                f"makes collision geometry only from .obj, .vtk, .gltf, not {kinds} "
                "(the visual meshes are kept)"
            )
        if prep.weld_base:
            notes.append(f"base link {prep.base!r} welded to the world")
        if self._added_actuators:
            notes.append(
                f"{self.num_joints} actuators added (the URDF has no transmission "
                "for every kept joint), effort limits from <limit effort>"
            )
        if np.any(self.joint_damping != 0):
            what = "kept in" if self.damping_in_plant else "removed from"
            notes.append(
                f"URDF joint damping {_fmt(self.joint_damping)} N m s/rad {what} the "
                "plant (the regressor has no damping)"
            )
        if np.any(self.reflected_inertia != 0):
            what = "kept in" if self.rotor_inertia_in_plant else "removed from"
            notes.append(
                f"reflected rotor inertia {_fmt(self.reflected_inertia)} kg m^2 {what} "
                "the plant (the regressor has none)"
            )
        if prep.friction:
            notes.append(
                "URDF joint friction ignored by MultibodyPlant (the simulated arm is "
                f"frictionless): {prep.friction}"
            )
        if prep.reductions:
            r = sorted(set(prep.reductions.values()))
            notes.append(
                f"URDF mechanicalReduction {r} ignored by MultibodyPlant (no rotor "
                "inertia modelled)"
            )
        if config.lock:
            notes.append(f"locked: {dict(config.lock)}")
        self.notes: tuple[str, ...] = tuple(notes)

    # ---- plant factory -----------------------------------------------------------

    def add_to(self, plant: MultibodyPlant, prefix: str = "") -> ModelInstanceIndex:
        """Parses the arm into ``plant`` (not finalized): locks applied, base
        welded, one actuator per moving joint in chain order, damping and rotor
        inertia as configured. Returns its ModelInstanceIndex.

        Args:
            plant: a MultibodyPlant that is not finalized (with or without a
                SceneGraph; the kept meshes are registered if it has one).
            prefix: a scope for the model instance's name ("prefix::name"), to add
                the same arm twice.
        """
        return self._add(plant, prefix)[0]

    def _add(self, plant: MultibodyPlant, prefix: str):
        if not isinstance(plant, MultibodyPlant):
            raise RobotError(
                f"add_to expects a MultibodyPlant, got {type(plant).__name__}"
            )
        if plant.is_finalized():
            raise RobotError("add_to: the plant is already finalized")
        prep = self._prepared
        parser = Parser(plant, prefix) if prefix else Parser(plant)
        with DrakeWarnings() as warned:
            try:
                if prep.xml is None:
                    (instance,) = parser.AddModels(self.config.urdf)
                else:
                    (instance,) = parser.AddModelsFromString(prep.xml, "urdf")
            except (RuntimeError, ValueError) as err:
                raise RobotError(
                    f"{Path(self.config.urdf).name}: Drake cannot parse it: "
                    f"{one_line(err)[:300]}"
                ) from None
        if prep.weld_base:
            plant.WeldFrames(
                plant.world_frame(), plant.GetFrameByName(prep.base, instance)
            )
        joints = [plant.GetJointByName(n, instance) for n in prep.chain]
        acts = [
            a
            for a in map(plant.get_joint_actuator, plant.GetJointActuatorIndices())
            if a.model_instance() == instance
        ]
        in_order = len(acts) == len(joints) and all(
            a.joint().index() == j.index() for a, j in zip(acts, joints, strict=True)
        )
        added = False
        if not in_order:
            effort = {a.joint().name(): a.effort_limit() for a in acts}
            for a in acts:
                plant.RemoveJointActuator(a)
            for j in joints:
                plant.AddJointActuator(
                    j.name(), j, effort.get(j.name(), prep.efforts[j.name()])
                )
            added = True
        damping = np.array([j.default_damping() for j in joints])
        if self.config.joint_damping == "remove":
            for j in joints:
                j.set_default_damping(0.0)
        reflected = []
        for a in map(plant.get_joint_actuator, plant.GetJointActuatorIndices()):
            if a.model_instance() != instance:
                continue
            reflected.append(a.default_rotor_inertia() * a.default_gear_ratio() ** 2)
            if self.config.rotor_inertia == "remove":
                a.set_default_rotor_inertia(0.0)
        info = dict(
            warnings=tuple(warned.messages),
            damping=damping,
            reflected=np.array(reflected),
            added=added,
        )
        return instance, info

    def make_plant(self, time_step: float = 0.0) -> MultibodyPlant:
        """A finalized MultibodyPlant holding only this arm."""
        if not (math.isfinite(time_step) and time_step >= 0):
            raise RobotError(f"time_step must be finite and >= 0, got {time_step}")
        plant = MultibodyPlant(time_step)
        self.add_to(plant)
        plant.Finalize()
        return plant

    # ---- base parameters -------------------------------------------------------------

    @cached_property
    def base(self) -> BaseParameters:
        return self.base_parameters()

    @cached_property
    def phi_r(self) -> np.ndarray:
        return self.base.project(self.phi)

    def base_parameters(self, num_samples: int = 100, seed: int = 0) -> BaseParameters:
        """BaseParameters from ``num_samples`` random states (cached per argument)."""
        key = (int(num_samples), int(seed))
        if key not in self._base_cache:
            self._base_cache[key] = BaseParameters.from_regressor(
                self.regressor, num_samples=key[0], seed=key[1]
            )
        return self._base_cache[key]

    @property
    def excitation_file(self) -> Path | None:
        """The shipped excitation of a registered robot with its registry
        defaults (diagrams/excitations/NAME.yaml, designed by ``drakeft
        design-excitation --robot NAME``), else None."""
        entry = ROBOTS.get(self.name)
        if entry is None or config_key(self.config) != config_key(
            robot_config(self.name)
        ):
            return None
        path = excitations_dir() / f"{self.name}.yaml"
        return path if path.is_file() else None

    def default_gains(self, time_step: float, trajectory=None):
        """drakeft.stability.default_gains(self, time_step, trajectory): the FT
        gains of the documented rule (K1 = 2 omega_b diag(M(q_ready)), K2 = 0.08
        K1, epsilon = 0.5 rad/s, Gamma_d from closed_loop_spectral_radius along
        the trajectory samples (Q, V, A) if given)."""
        from drakeft.stability import default_gains

        return default_gains(self, time_step, trajectory)

    # ---- poses ----------------------------------------------------------------------

    def mass_matrix(self, q) -> np.ndarray:
        """M(q) (N x N) of the numerics plant."""
        context = self._context
        self.plant.SetPositions(context, self._check_q(q))
        return self.plant.CalcMassMatrix(context)

    @cached_property
    def _context(self):
        return self.plant.CreateDefaultContext()

    def _check_q(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.num_joints,) or not np.all(np.isfinite(q)):
            raise RobotError(
                f"q must be {self.num_joints} finite values, got {np.array2string(q)}"
            )
        return q

    def axis_distances(self, Q, length: float = AXIS_LENGTH_SCALE) -> np.ndarray:
        """Distances of the revolute joints' axis lines, pairwise, at each row of Q.

        The distance of two axis lines is sqrt(sin^2 angle + (d/length)^2), with
        d the larger distance of one axis' origin (its joint frame's origin) from
        the other line (m): 0 only for collinear axes (parallel offset axes have
        d = the offset), e.g. Panda's joints 1 and 3 at q2 = 0.

        Args:
            Q: (K, N) or (N,) joint positions.
            length: the length scale (m) of d.

        Returns:
            (K, number of pairs) in the order of ``axis_pairs``.
        """
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        context = self._context
        rev = self._revolute
        P = np.empty((len(Q), len(rev), 3))
        U = np.empty((len(Q), len(rev), 3))
        for k, q in enumerate(Q):
            self.plant.SetPositions(context, self._check_q(q))
            for m, (body, X_BF, axis_F) in enumerate(rev):
                X_WB = self.plant.EvalBodyPoseInWorld(context, body)
                P[k, m] = X_WB @ X_BF.translation()
                U[k, m] = X_WB.rotation() @ (X_BF.rotation() @ axis_F)
        i, j = self._pair_index
        u1, u2 = U[:, i], U[:, j]
        s = np.minimum(np.linalg.norm(np.cross(u1, u2), axis=-1), 1.0)
        r = P[:, j] - P[:, i]
        d1 = np.linalg.norm(r - np.sum(r * u1, -1)[..., None] * u1, axis=-1)
        d2 = np.linalg.norm(r - np.sum(r * u2, -1)[..., None] * u2, axis=-1)
        return np.hypot(s, np.maximum(d1, d2) / length)

    @cached_property
    def _revolute(self):
        out = []
        for j in self.regressor.joints:
            if j.type_name() == "revolute":
                F = j.frame_on_parent()
                axis = np.asarray(j.revolute_axis(), dtype=float)
                out.append(
                    (F.body(), F.GetFixedPoseInBodyFrame(), axis / np.linalg.norm(axis))
                )
        return out

    @cached_property
    def _pair_index(self):
        m = len(self._revolute)
        i, j = np.triu_indices(m, 1)
        return i, j

    @property
    def axis_pairs(self) -> list[tuple[str, str]]:
        """The (joint, joint) pairs of ``axis_distances``' columns."""
        names = [j.name() for j in self.regressor.joints if j.type_name() == "revolute"]
        i, j = self._pair_index
        return [(names[a], names[b]) for a, b in zip(i, j, strict=True)]

    def axis_alignments(self, q, tol: float = ALIGNMENT_TOLERANCE) -> list:
        """The pairs of revolute joints whose axes nearly coincide at q: those with
        ``axis_distances`` <= tol, as (joint_i, joint_j, distance). Such a pose
        makes M(q) nearly singular relative to its diagonal (see ``coupling``)."""
        d = self.axis_distances(q)[0]
        return [
            (a, b, float(x))
            for (a, b), x in zip(self.axis_pairs, d, strict=True)
            if x <= tol
        ]

    def coupling(self, q) -> float:
        """lambda_max(M(q)^-1 diag(M(q))) >= 1: how far M is from diagonal.

        With a damping K proportional to diag(M), h lambda_max(M^-1 K) (the
        sampled loop's stability number, < 2 for stability) grows with it; aligned
        axes make it blow up.
        """
        M = self.mass_matrix(q)
        d = 1.0 / np.sqrt(np.diag(M))
        return float(1.0 / np.linalg.eigvalsh(d[:, None] * M * d[None, :])[0])

    def default_ready_pose(self) -> np.ndarray:
        """The default rule, for arms without a registered ready pose.

        The base pose q0 is mid-range for every bounded joint and 0 for unbounded
        ones (and for ranges of 2 pi or more that contain 0). The candidates are
        q0 and q0 + delta p for delta in +-0.3, +-0.6, +-0.9 rad and two sign
        patterns p (+1, -1, +1, ... on every joint; 0, +1, 0, -1, ... on every
        second joint), clipped to the middle 80 % of each range. The rule picks
        the candidate without aligned axes (``axis_alignments``) of least
        ``coupling`` (the sampled loop's sensitivity, which aligned and nearly
        aligned axes make large); ties go to the earlier candidate.
        """
        lo, hi = self.position_lower, self.position_upper
        n = self.num_joints
        bounded = np.isfinite(lo) & np.isfinite(hi)
        mid = np.where(bounded, 0.5 * (lo + hi), 0.0)
        wide = bounded & (hi - lo >= 2 * math.pi) & (lo <= 0) & (hi >= 0)
        q0 = np.where(wide, 0.0, mid)
        inner_lo = np.where(bounded, lo + 0.1 * (hi - lo), -np.inf)
        inner_hi = np.where(bounded, hi - 0.1 * (hi - lo), np.inf)
        k = np.arange(n)
        patterns = (
            np.where(k % 2 == 0, 1.0, -1.0),
            np.where(k % 2 == 1, np.where(k % 4 == 1, 1.0, -1.0), 0.0),
        )
        candidates = [q0] + [
            np.clip(q0 + delta * p, inner_lo, inner_hi)
            for p in patterns
            for delta in (0.3, -0.3, 0.6, -0.6, 0.9, -0.9)
        ]
        best, best_c = q0, np.inf
        for q in candidates:
            if self.axis_alignments(q):
                continue
            c = self.coupling(q)
            if c < best_c:
                best, best_c = q, c
        return best

    def _ready_pose(self) -> np.ndarray:
        ready = self.config.ready
        n = self.num_joints
        if isinstance(ready, dict):
            unknown = sorted(set(ready) - set(self.joint_names))
            if unknown:
                raise RobotError(
                    f"ready: no moving joint {unknown[0]!r} (joints: "
                    f"{', '.join(self.joint_names)})"
                )
            q = self.default_ready_pose()
            for k, name in enumerate(self.joint_names):
                if name in ready:
                    q[k] = ready[name]
        elif len(ready) == 0:
            q = self.default_ready_pose()
        else:
            q = np.asarray(ready, dtype=float)
            if q.shape != (n,):
                raise RobotError(
                    f"ready must have {n} values (joints "
                    f"{', '.join(self.joint_names)}), got {len(ready)}"
                )
        for k, name in enumerate(self.joint_names):
            if not (self.position_lower[k] <= q[k] <= self.position_upper[k]):
                raise RobotError(
                    f"ready: {name} = {q[k]:.6g} is outside its range "
                    f"[{self.position_lower[k]:.6g}, {self.position_upper[k]:.6g}]"
                )
        return q

    def __repr__(self) -> str:
        return (
            f"RobotModel({self.name!r}, {self.num_joints} joints, "
            f"urdf={self.config.urdf!r})"
        )


def _fmt(x: np.ndarray) -> str:
    return np.array2string(np.asarray(x), precision=4, separator=", ")
