"""RobotConfig: which arm, and how to mount it; RobotError.

Layer: models (standard library only). No ``from __future__ import annotations``:
pydrake's yaml_load_typed reads the field types.
"""

import dataclasses

from drakeft.schema import ConfigError

__all__ = [
    "ERD_DIST",
    "ERD_PACKAGE",
    "INSTALL_HINT",
    "RobotConfig",
    "RobotError",
    "StribeckFriction",
]


#: The pip command that installs the optional robot descriptions.
INSTALL_HINT = 'pip install -e ".[robots]"'
ERD_DIST = "example-robot-data"
ERD_PACKAGE = "example-robot-data"  # the package:// name its URDFs use


class RobotError(ConfigError):
    """A bad robot description or config; ``str(error)`` is one line. A
    drakeft.schema.ConfigError (the one config error type), so ``except
    ConfigError`` and ``except ValueError`` both catch it."""

    def __init__(self, message: str):
        super().__init__(None, None, message)


@dataclasses.dataclass
class StribeckFriction:
    """Stick-slip friction above the Coulomb level (``drakeft identify``'s
    Stribeck term, drakeft.identification.stribeck): per joint j,

        tau_f,j = excess_coulomb_j tanh(v_j / coulomb_velocity)
                  exp(-(v_j / velocity)^2),

    opposing the motion as the Coulomb friction does (a plant with it
    receives tau - tau_f, as drakeft.systems.friction.CoulombFriction's).

    Attributes:
        excess_coulomb: f_s per moving joint (N m, base to tip): the friction's
            rise above the Coulomb level at v -> 0 (static minus Coulomb).
        velocity: v_s, the Stribeck velocity (rad/s), > 0.
        coulomb_velocity: v_c of the term's tanh (rad/s), > 0: the smoothing
            the term was identified with.
    """

    excess_coulomb: list[float] = dataclasses.field(default_factory=list)
    velocity: float = 0.0
    coulomb_velocity: float = 0.0


@dataclasses.dataclass
class RobotConfig:
    """Which arm, and how to mount it. Every field has a default.

    Attributes:
        name: a registered name (see :data:`ROBOTS`: "baxter", "panda", "ur3",
            "ur5", "ur10", "kinova", "xarm7"), whose entry fills the fields left
            empty here; or, with ``urdf`` set, a free label (default: the URDF
            file's stem).
        urdf: a URDF file path, absolute or relative to the YAML file that holds
            this config ("" = the registered name's file).
        base: the link welded to the world ("" = the URDF's root link; if the
            URDF itself welds a link to a link named "world", that link).
        end_effector: the end-effector frame ("" = the child link of the last
            moving joint).
        lock: joint name -> value (rad or m) at which that joint is welded
            (gripper fingers, joints you do not want to move).
        ready: the ready pose (rad or m): a list of one value per moving joint
            (base to tip), or (through :func:`load_robot` / :func:`robot_config`)
            a mapping of joint name to value for some joints; [] = the
            registered pose, else the default rule (RobotModel.q_ready).
        joint_damping: "remove" (default) zeroes the URDF joint damping in the
            plant, so that the plant is what the regressor models; "keep" keeps
            it (the plant then has a dissipation the regressor does not see).
        rotor_inertia: "remove" (default) or "keep" the actuators' reflected
            rotor inertia (drake:rotor_inertia * drake:gear_ratio^2), which
            CalcInverseDynamics adds to M's diagonal and the regressor does not.
        coulomb_friction: Coulomb friction f_c per moving joint (N m, base to
            tip, each >= 0); [] (default): none. Drake's URDF has no field for
            it, so it lives here (``drakeft identify`` writes the identified
            values into identified_robot.yaml). The dynamic experiment puts it
            in the plant (a CoulombFriction block, smoothed at
            ``friction.coulomb_velocity``) and in the estimator's model when
            its own ``friction.coulomb`` is empty; an experiment's
            ``friction.coulomb``, when given, replaces it.
        stribeck: a :class:`StribeckFriction` (stick-slip above the Coulomb
            level), or None (default): none. ``drakeft identify`` writes the
            term it identified; the dynamic experiment puts it in the plant
            (the CoulombFriction block) with the robot's coulomb_friction, and
            drops both when the experiment's ``friction.coulomb`` is given. The
            estimator's joint-term model has no column for it (it says so).
    """

    name: str = ""
    urdf: str = ""
    base: str = ""
    end_effector: str = ""
    lock: dict[str, float] = dataclasses.field(default_factory=dict)
    ready: list[float] | dict[str, float] = dataclasses.field(default_factory=list)
    joint_damping: str = "remove"
    rotor_inertia: str = "remove"
    coulomb_friction: list[float] = dataclasses.field(default_factory=list)
    stribeck: StribeckFriction | None = None
