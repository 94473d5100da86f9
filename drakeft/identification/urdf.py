"""identified.urdf: the robot's URDF with identified inertias and friction.

Layer: numerics (XML only). For every moving link of the chain, the link's own
parameters (Phi_i minus the URDF values of the bodies welded to it, which are
left as they are) become its ``<inertial>``: mass m, origin at the centre of mass
c = h/m in the link frame (rpy 0), and the inertia about the centre of mass,
I_cm = I_o - m ((c.c) 1 - c c^T). Each chain joint gets
``<dynamics damping="fv"/>`` (Drake reads the damping as a force element) and a
``<transmission>`` whose actuator has ``drake:rotor_inertia`` = the armature and
``drake:gear_ratio`` = 1 (Drake's reflected inertia, rotor_inertia gear_ratio^2).
Coulomb friction (and a Stribeck term) is not URDF physics in Drake (it warns
that it ignores the joint ``friction`` attribute), so it is not written here:
it is in identification.json and identified_robot.yaml. Relative mesh paths become
absolute so the file loads from any folder; ``package://`` URIs are kept.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from drakeft.identification.model import IdentificationModel
from drakeft.identification.physical import is_physically_consistent

__all__ = ["write_identified_urdf", "link_inertial"]


#: The namespace of Drake's URDF extensions (drake:rotor_inertia, ...).
DRAKE_NS = "http://drake.mit.edu"
ET.register_namespace("drake", DRAKE_NS)


def link_inertial(phi) -> tuple[float, np.ndarray, np.ndarray]:
    """(m, c, I_cm) of one body's [m, h, I_o] (kg, m, kg m^2)."""
    phi = np.asarray(phi, dtype=float)
    m = float(phi[0])
    c = phi[1:4] / m
    xx, xy, xz, yy, yz, zz = phi[4:10]
    I_o = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    I_cm = I_o - m * (np.dot(c, c) * np.eye(3) - np.outer(c, c))
    return m, c, I_cm


def _fmt(x: float) -> str:
    return repr(float(x))


def write_identified_urdf(
    model: IdentificationModel, theta, path: str | Path, comment: str = ""
) -> None:
    """Writes the robot's URDF with ``theta``'s inertias (see the module docstring).

    Raises:
        ValueError: if theta is not physically consistent (nothing is written).
    """
    theta = np.asarray(theta, dtype=float)
    ok, worst = is_physically_consistent(model, theta)
    if not ok:
        raise ValueError(
            f"refusing to write a URDF with non-physical inertias (smallest "
            f"pseudo-inertia eigenvalue {worst:.3g})"
        )
    src = Path(model.robot.config.urdf)
    tree = ET.parse(src)
    root = tree.getroot()
    links = {e.get("name"): e for e in root.findall("link")}
    joints = {e.get("name"): e for e in root.findall("joint")}
    parts = model.split(theta)
    own = parts["phi"] - model.children_nominal
    for i, name in enumerate(model.regressor.link_names):
        link = links[name]
        for old in link.findall("inertial"):
            link.remove(old)
        m, c, I = link_inertial(own[i])
        inertial = ET.Element("inertial")
        ET.SubElement(
            inertial,
            "origin",
            xyz=" ".join(_fmt(x) for x in c),
            rpy="0 0 0",
        )
        ET.SubElement(inertial, "mass", value=_fmt(m))
        ET.SubElement(
            inertial,
            "inertia",
            ixx=_fmt(I[0, 0]),
            ixy=_fmt(I[0, 1]),
            ixz=_fmt(I[0, 2]),
            iyy=_fmt(I[1, 1]),
            iyz=_fmt(I[1, 2]),
            izz=_fmt(I[2, 2]),
        )
        inertial.tail = "\n    "
        link.insert(0, inertial)
    if model.friction:
        for i, name in enumerate(model.joint_names):
            joint = joints[name]
            for old in joint.findall("dynamics"):
                joint.remove(old)
            dyn = ET.SubElement(joint, "dynamics", damping=_fmt(parts["fv"][i]))
            dyn.tail = "\n  "
    if model.armature:
        chain = set(model.joint_names)
        for tr in root.findall("transmission"):
            j = tr.find("joint")
            if j is not None and j.get("name") in chain:
                root.remove(tr)
        for i, name in enumerate(model.joint_names):
            tr = ET.SubElement(root, "transmission", name=f"{name}_transmission")
            ET.SubElement(tr, "type").text = "transmission_interface/SimpleTransmission"
            j = ET.SubElement(tr, "joint", name=name)
            ET.SubElement(
                j, "hardwareInterface"
            ).text = "hardware_interface/EffortJointInterface"
            act = ET.SubElement(tr, "actuator", name=f"{name}_motor")
            ET.SubElement(act, f"{{{DRAKE_NS}}}rotor_inertia",
                          value=_fmt(parts["ia"][i]))  # fmt: skip
            ET.SubElement(act, f"{{{DRAKE_NS}}}gear_ratio", value="1.0")
            tr.tail = "\n  "
    for mesh in root.iter("mesh"):
        f = mesh.get("filename", "")
        if f and "://" not in f and not Path(f).is_absolute():
            mesh.set("filename", str((src.parent / f).resolve()))
    if comment:
        root.insert(0, ET.Comment(" " + comment.replace("--", "- -") + " "))
    tree.write(path, encoding="unicode", xml_declaration=False)
