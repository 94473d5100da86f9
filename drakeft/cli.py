"""The ``drakeft`` command: reproduce the paper, run one experiment, describe the model.

    drakeft reproduce [--out DIR] [--quick] [--meshcat] [--html FILE]
    drakeft run CONFIG.yaml [--out DIR] [--duration S] [--meshcat] [--html FILE]
    drakeft model
"""

from __future__ import annotations

import argparse
import sys

import numpy as np


def _print_model() -> int:
    from drakeft import models
    from drakeft.kinematics import BAXTER_DH, PAPER_TABLE_II_THETA

    plant = models.make_baxter_plant()
    context = plant.CreateDefaultContext()
    print("Baxter left arm  (models/baxter_left_arm.urdf)")
    print(f"  {'joint':<8} {'lower':>8} {'upper':>8} {'vel':>6} {'effort':>7}  rad, rad/s, N m")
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
    for name in ["left_upper_shoulder", "left_lower_shoulder", "left_upper_elbow",
                 "left_lower_elbow", "left_upper_forearm", "left_lower_forearm",
                 "left_wrist", "left_hand"]:
        M = plant.GetBodyByName(name).CalcSpatialInertiaInBodyFrame(context)
        total += M.get_mass()
        print(f"  {name:<20} {M.get_mass():8.5f}  {np.array2string(M.get_com(), precision=5)}")
    print(f"  total moving mass {total:.5f} kg")
    try:
        from drakeft.dynamics import BaseParameters, InertialRegressor
    except ImportError:
        return 0
    regressor = InertialRegressor(plant)
    base = BaseParameters.from_regressor(regressor)
    print(
        f"\nInertial parameters: {regressor.num_parameters} standard -> {base.num_base} "
        f"base ({base.num_alone} alone + {base.num_combined} combinations)"
    )
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="drakeft", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("model", help="print a summary of the Baxter model")
    args = parser.parse_args(argv)
    if args.command == "model":
        return _print_model()
    return 2


if __name__ == "__main__":
    sys.exit(main())
