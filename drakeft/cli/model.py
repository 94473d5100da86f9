"""``drakeft model``: the summary of a robot model (the paper's Baxter, with its
DH table, or any registered robot, RobotConfig YAML or URDF).
"""

from __future__ import annotations

import sys

import numpy as np


def print_model(robot: str | None = None) -> int:
    """Prints the Baxter summary (with the paper's DH table), or that of ``robot``
    (a registered name, a RobotConfig YAML or a URDF file)."""
    if robot is not None:
        from drakeft.robots import RobotError

        try:
            return _print_robot(robot)
        except RobotError as e:
            print(f"drakeft: bad robot: {e}", file=sys.stderr)
            return 2
    from drakeft import models
    from drakeft.kinematics import BAXTER_DH, PAPER_TABLE_II_THETA
    from drakeft.robots import load_robot

    robot = load_robot("baxter")
    plant = robot.plant
    context = plant.CreateDefaultContext()
    print("Baxter left arm  (models/baxter_left_arm.urdf)")
    print(
        f"  {'joint':<8} {'lower':>8} {'upper':>8} {'vel':>6} {'effort':>7}"
        "  rad, rad/s, N m"
    )
    for k, name in enumerate(models.BAXTER_JOINTS):
        j = plant.GetJointByName(name)
        act = plant.get_joint_actuator(plant.GetJointActuatorIndices()[k])
        print(
            f"  {name:<8} {j.position_lower_limits()[0]:8.4f} "
            f"{j.position_upper_limits()[0]:8.4f} {j.velocity_upper_limits()[0]:6.2f} "
            f"{act.effort_limit():7.1f}"
        )
    print("\nDH table (modified DH, paper Table II), DH frame 0 = dh_frame_0")
    print(f"  {'i':>2} {'alpha_{i-1}':>11} {'a_{i-1}':>9} {'d_i':>9} {'offset':>8}")
    c = BAXTER_DH
    for i in range(c.num_joints):
        print(
            f"  {i + 1:>2} {c.alpha[i]:11.5f} {c.a[i]:9.6f} {c.d[i]:9.6f} "
            f"{c.theta_offset[i]:8.5f}"
        )
    print("  unknown lengths theta (model vs paper):")
    for name, mine, paper in zip(
        c.parameter_names, c.theta, PAPER_TABLE_II_THETA, strict=True
    ):
        print(f"    {name:<3} {mine:9.6f} m   paper {paper:9.5f} m")
    q = np.zeros(7)
    print(f"  FK at q = 0: p_0E = {np.array2string(c.position(q), precision=6)} m")
    print("\nLinks (mass kg, COM in body frame m)")
    total = 0.0
    for name in [
        "left_upper_shoulder",
        "left_lower_shoulder",
        "left_upper_elbow",
        "left_lower_elbow",
        "left_upper_forearm",
        "left_lower_forearm",
        "left_wrist",
        "left_hand",
    ]:
        M = plant.GetBodyByName(name).CalcSpatialInertiaInBodyFrame(context)
        total += M.get_mass()
        print(
            f"  {name:<20} {M.get_mass():8.5f}  "
            f"{np.array2string(M.get_com(), precision=5)}"
        )
    print(f"  total moving mass {total:.5f} kg")
    regressor, base = robot.regressor, robot.base
    print(
        f"\nInertial parameters: {regressor.num_parameters} standard -> "
        f"{base.num_base} "
        f"base ({base.num_alone} alone + {base.num_combined} combinations)"
    )
    return 0


def _print_robot(spec: str) -> int:
    from drakeft.robots import ROBOTS, load_robot

    model = load_robot(spec)
    entry = ROBOTS.get(spec)
    print(f"{model.name}: {entry.description if entry else model.config.urdf}")
    print(f"  urdf {model.config.urdf}")
    print(
        f"  base {model.base_frame} (welded to the world), end effector "
        f"{model.end_effector}, {model.num_joints} joints"
    )
    width = max(len(n) for n in model.joint_names)
    print(
        f"  {'joint':<{width}} {'type':<9} {'lower':>8} {'upper':>8} {'vel':>6} "
        f"{'effort':>7} {'ready':>8}  rad, rad/s, N m (m, m/s, N if prismatic)"
    )
    for k, joint in enumerate(model.regressor.joints):
        print(
            f"  {joint.name():<{width}} {joint.type_name():<9} "
            f"{model.position_lower[k]:8.4f} {model.position_upper[k]:8.4f} "
            f"{model.velocity_limit[k]:6.3g} {model.effort_limit[k]:7.1f} "
            f"{model.q_ready[k]:8.4f}"
        )
    print("\nLinks (mass kg, COM in body frame m; welded bodies lumped in)")
    width = max(len(n) for n in model.link_names)
    total = 0.0
    for k, (name, lumped) in enumerate(
        zip(model.link_names, model.regressor.lumped_body_names, strict=True)
    ):
        m = model.phi[10 * k]
        com = model.phi[10 * k + 1 : 10 * k + 4] / m if m > 0 else np.zeros(3)
        total += m
        extra = f"  (+ {', '.join(lumped[1:])})" if len(lumped) > 1 else ""
        print(f"  {name:<{width}} {m:9.5f}  {np.array2string(com, precision=5)}{extra}")
    print(f"  total moving mass {total:.5f} kg")
    base = model.base
    print(
        f"\nInertial parameters: {model.regressor.num_parameters} standard -> "
        f"{base.num_base} base ({base.num_alone} alone + {base.num_combined} "
        f"combinations); {base.unidentifiable_indices.size} unidentifiable, "
        f"{base.dependent_indices.size} regrouped"
    )
    if model.notes:
        print("\nNotes (how the plant departs from the URDF):")
        for note in model.notes:
            print(f"  - {note}")
    return 0
