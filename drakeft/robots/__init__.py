"""Robots as data: a RobotConfig (YAML) becomes a cached RobotModel.

A :class:`RobotConfig` names a registered arm (:data:`ROBOTS`) or a URDF file,
the link welded to the world, the end-effector frame, the joints to lock (weld at
a given value, e.g. gripper fingers) and the ready pose. :func:`load_robot`
turns it into a :class:`RobotModel`, cached per config: the plant factory
(``add_to``, ``make_plant``), a finalized continuous numerics ``plant``, its
:class:`~drakeft.dynamics.InertialRegressor`, :class:`~drakeft.dynamics.BaseParameters`,
the true standard and base parameters, and the limits, all in the chain's joint
order (base to tip; the actuators are in the same order).

What loading does to a URDF, so that the plant is exactly what the regressor
models (tau = S(q, v, vdot) Phi = M vdot + C v + g, nothing else):

- every link's ``<inertial>`` must be one of a real body: a negative mass, a zero
  mass with a non-zero inertia, or a rotational inertia that is not positive
  semidefinite or breaks the triangle inequality, is a :class:`RobotError`
  naming the link (Drake would warn and use 1 kg, or keep it);
- locked joints become fixed joints at the locked value (their ``<limit>``,
  ``<dynamics>``, ``<mimic>`` and transmissions go);
- meshes are resolved: ``package://PKG/...`` against the packages drakeft knows
  (example-robot-data) and a folder named PKG (or holding a package.xml naming
  PKG) beside the file or beside one of its parent folders; relative paths
  against the file's folder. A mesh that cannot be found is dropped with its
  visual or collision element, with one warning line per model (dynamics needs
  only the inertials); so is a collision mesh in a format Drake cannot turn into
  collision geometry (.stl, .dae: listed in ``notes``, no warning);
- a URDF without ``<transmission>`` (or whose actuators do not cover the chain
  one to one, in chain order) gets one actuator per kept joint, with the URDF's
  effort limit;
- URDF joint damping (a force element that CalcInverseDynamics leaves out) and
  rotor inertia (``drake:rotor_inertia`` / ``drake:gear_ratio``, which
  CalcInverseDynamics includes) are removed from the plant unless the config
  keeps them; either way the URDF values are kept on the model
  (``joint_damping``, ``reflected_inertia``) and listed in ``notes``. Joint
  friction and ``mechanicalReduction`` are ignored by MultibodyPlant; that is
  listed in ``notes`` too. Drake's own parser warnings are kept in
  ``parser_warnings`` instead of being printed.

Layer: models. Imports numerics (dynamics) only. A package: ``config``
(RobotConfig), ``registry`` (ROBOTS), ``config_io`` (robot_config and the YAML
reader), ``urdf`` (the URDF preparation), ``model`` (RobotModel) and ``load``
(load_robot and its cache).

YAML: ``pydrake.common.yaml.yaml_load_typed`` loads a RobotConfig whose
``ready`` is a list; it cannot load a union of a list and a mapping (nor a
``str | RobotConfig`` field without a tag), so :func:`load_robot` also takes the
raw mapping (e.g. the ``robot:`` entry of an experiment YAML), with ``ready`` a
list or a mapping of joint name to value.
"""

from drakeft.robots.config import (
    INSTALL_HINT,
    RobotConfig,
    RobotError,
    StribeckFriction,
)
from drakeft.robots.config_io import (
    check_coulomb_friction,
    check_stribeck,
    config_key,
    read_robot_yaml,
    robot_config,
    yaml_error_line,
)
from drakeft.robots.load import load_robot
from drakeft.robots.model import RobotModel
from drakeft.robots.registry import ROBOTS, example_robot_data_dir
from drakeft.robots.urdf import (
    ALIGNMENT_TOLERANCE,
    AXIS_LENGTH_SCALE,
    INERTIA_TOLERANCE,
)

__all__ = [
    "ALIGNMENT_TOLERANCE",
    "AXIS_LENGTH_SCALE",
    "INERTIA_TOLERANCE",
    "INSTALL_HINT",
    "ROBOTS",
    "RobotConfig",
    "RobotError",
    "RobotModel",
    "StribeckFriction",
    "check_coulomb_friction",
    "check_stribeck",
    "config_key",
    "example_robot_data_dir",
    "load_robot",
    "read_robot_yaml",
    "robot_config",
    "yaml_error_line",
]
