"""Robot models: the Baxter left arm (the simulation truth) and DH-chain plants.

Layer: models (bottom). Imports only drakeft.resources (stdlib-only data paths).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from functools import cache
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import (
    BodyIndex,
    FixedOffsetFrame,
    PrismaticJoint,
    RevoluteJoint,
    RotationalInertia,
    SpatialInertia,
    WeldJoint,
)
from pydrake.systems.framework import DiagramBuilder

from drakeft.resources import models_dir

#: Names of the seven actuated joints of the Baxter left arm, base to tip.
BAXTER_JOINTS = (
    "left_s0",
    "left_s1",
    "left_e0",
    "left_e1",
    "left_w0",
    "left_w1",
    "left_w2",
)
#: Model instance name of the arm in the plant.
BAXTER_MODEL_NAME = "baxter_left_arm"
#: Frame names used by the DH description (paper Table II).
DH_FRAME_0 = "dh_frame_0"
END_EFFECTOR = "left_hand"


def baxter_urdf_path() -> Path:
    """Path of the Baxter left-arm URDF (models/baxter_left_arm.urdf)."""
    return models_dir() / "baxter_left_arm.urdf"


def baxter_facts_path() -> Path:
    """Path of the published Baxter numbers the URDF is generated from."""
    return models_dir() / "baxter_left_arm_facts.json"


def add_baxter(builder_or_plant: DiagramBuilder | MultibodyPlant):
    """Adds the Baxter left arm, welded at its mount, to a plant. Does not finalize.

    Args:
        builder_or_plant: a MultibodyPlant, or a DiagramBuilder. For a builder, the
            arm goes into its system named "plant" if there is one, else a new
            continuous-time MultibodyPlant and SceneGraph are added
            (AddMultibodyPlantSceneGraph); get it back with
            ``builder.GetSubsystemByName("plant")``.

    Returns:
        The arm's ModelInstanceIndex.
    """
    if isinstance(builder_or_plant, MultibodyPlant):
        plant = builder_or_plant
    elif isinstance(builder_or_plant, DiagramBuilder):
        if builder_or_plant.HasSubsystemNamed("plant"):
            plant = builder_or_plant.GetSubsystemByName("plant")
        else:
            plant, _ = AddMultibodyPlantSceneGraph(builder_or_plant, time_step=0.0)
    else:
        raise ValueError(
            "add_baxter expects a MultibodyPlant or a DiagramBuilder, got "
            f"{type(builder_or_plant).__name__}"
        )
    if plant.is_finalized():
        raise ValueError("add_baxter: the plant is already finalized")
    (instance,) = Parser(plant).AddModels(str(baxter_urdf_path()))
    return instance


def make_baxter_plant(time_step: float = 0.0) -> MultibodyPlant:
    """A finalized MultibodyPlant holding only the Baxter left arm (for numerics)."""
    if not np.isfinite(time_step) or time_step < 0:
        raise ValueError(f"time_step must be finite and >= 0, got {time_step}")
    plant = MultibodyPlant(time_step)
    add_baxter(plant)
    plant.Finalize()
    return plant


@cache
def baxter_joint_origins() -> dict[str, np.ndarray]:
    """Joint origin translations (parent frame) read from the URDF, by joint name."""
    root = ET.parse(baxter_urdf_path()).getroot()
    out = {}
    for joint in root.findall("joint"):
        origin = joint.find("origin")
        xyz = origin.get("xyz", "0 0 0") if origin is not None else "0 0 0"
        out[joint.get("name")] = np.array([float(s) for s in xyz.split()])
    return out


def serial_chain_joints(plant: MultibodyPlant, model_instance=None) -> list:
    """The moving joints of a fixed-base serial chain, ordered base to tip.

    Accepts welded bodies anywhere (they ride on the body they are welded to).

    Raises:
        ValueError: if the plant is not finalized, has a floating or unsupported
            joint (only revolute, prismatic and weld joints are allowed), or its
            moving joints do not form a single serial chain from the world.
    """
    if not plant.is_finalized():
        raise ValueError("the MultibodyPlant must be finalized")
    bodies = (
        plant.GetBodyIndices(model_instance)
        if model_instance is not None
        else [BodyIndex(i) for i in range(1, plant.num_bodies())]
    )
    free = [
        plant.get_body(b).name()
        for b in bodies
        if plant.get_body(b).is_floating_base_body()
    ]
    if free:
        raise ValueError(f"the model is not fixed-base: floating bodies {free}")
    joints = []
    indices = (
        plant.GetJointIndices(model_instance)
        if model_instance is not None
        else plant.GetJointIndices()
    )
    for index in indices:
        joint = plant.get_joint(index)
        if isinstance(joint, WeldJoint):
            continue
        if not isinstance(joint, RevoluteJoint | PrismaticJoint):
            raise ValueError(
                f"joint '{joint.name()}' is a {joint.type_name()} joint; only revolute "
                "and prismatic joints (and welds) are supported"
            )
        joints.append(joint)
    if not joints:
        raise ValueError("the model has no revolute or prismatic joints")
    if plant.num_positions() != len(joints) and model_instance is None:
        raise ValueError(
            f"the plant has {plant.num_positions()} positions but {len(joints)} "
            "revolute/prismatic joints; it is not a fixed-base serial chain"
        )
    world = plant.world_body()

    def moving_ancestor(body):
        # Walk up through welds to the nearest body moved by a listed joint.
        while body.index() != world.index():
            j = _inboard_joint(plant, body)
            if not isinstance(j, WeldJoint):
                return body
            body = j.parent_body()
        return body

    ordered = []
    for j in joints:
        parent = moving_ancestor(j.parent_body())
        if parent.index() == world.index():
            ordered.append(j)
    if len(ordered) != 1:
        raise ValueError(
            f"not a serial chain: {len(ordered)} joints attach to the world "
            f"({[j.name() for j in ordered]})"
        )
    children = {}
    for j in joints:
        p = moving_ancestor(j.parent_body()).index()
        if p in children:
            raise ValueError(
                f"not a serial chain: body '{plant.get_body(p).name()}' has two "
                f"child joints ('{children[p].name()}', '{j.name()}')"
            )
        children[p] = j
    while len(ordered) < len(joints):
        tip = moving_ancestor(ordered[-1].child_body()).index()
        if tip not in children:
            raise ValueError("not a serial chain: the joints do not form one path")
        ordered.append(children[tip])
    return ordered


def _inboard_joint(plant, body):
    for index in plant.GetJointIndices():
        joint = plant.get_joint(index)
        if joint.child_body().index() == body.index():
            return joint
    raise ValueError(f"body '{body.name()}' has no inboard joint")


def add_dh_chain(
    plant: MultibodyPlant,
    chain,
    masses=None,
    coms=None,
    inertias=None,
    name: str = "dh_chain",
):
    """Adds a revolute chain described by a modified-DH (Craig) table to a plant.

    Body i is DH frame i. Joint i rotates body i about its z axis, with zero angle
    at the chain's theta offset. A frame "dh_frame_0" is the world frame and
    "end_effector" is fixed to the last body at the chain's tool offset.

    Args:
        chain: a drakeft.kinematics.DHChain.
        masses, coms, inertias: per-body mass (kg), COM in body frame (m) and
            rotational inertia about the COM (3x3, kg m^2). Defaults: 1 kg at the
            body origin with 0.01 I.

    Returns:
        The model instance.
    """
    n = chain.num_joints
    instance = plant.AddModelInstance(name)
    parent_frame = plant.world_frame()
    plant.AddFrame(FixedOffsetFrame(DH_FRAME_0, plant.world_frame(), RigidTransform()))
    bodies = []
    for i in range(n):
        m = 1.0 if masses is None else float(masses[i])
        c = np.zeros(3) if coms is None else np.asarray(coms[i], float)
        I_com = 0.01 * np.eye(3) if inertias is None else np.asarray(inertias[i], float)
        I = RotationalInertia(
            I_com[0, 0], I_com[1, 1], I_com[2, 2], I_com[0, 1], I_com[0, 2], I_com[1, 2]
        )
        M_BBo = SpatialInertia.MakeFromCentralInertia(m, c, I)
        body = plant.AddRigidBody(f"{name}_link{i + 1}", instance, M_BBo)
        X_PF = RigidTransform(
            RotationMatrix.MakeXRotation(chain.alpha[i]), [chain.a[i], 0.0, 0.0]
        ) @ RigidTransform(
            RotationMatrix.MakeZRotation(chain.theta_offset[i]), [0.0, 0.0, chain.d[i]]
        )
        F = plant.AddFrame(
            FixedOffsetFrame(f"{name}_joint{i + 1}_parent", parent_frame, X_PF)
        )
        plant.AddJoint(
            RevoluteJoint(f"{name}_joint{i + 1}", F, body.body_frame(), [0.0, 0.0, 1.0])
        )
        parent_frame = body.body_frame()
        bodies.append(body)
    plant.AddFrame(
        FixedOffsetFrame(
            "end_effector", parent_frame, RigidTransform(np.asarray(chain.tool, float))
        )
    )
    return instance
