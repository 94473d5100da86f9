"""identified.urdf: the robot's URDF with identified inertias and friction.

Layer: numerics (XML only). For every moving link of the chain, the link's own
parameters (Phi_i minus the URDF values of the bodies welded to it, which are
left as they are) become its ``<inertial>``: mass m, origin at the centre of mass
c = h/m in the link frame (rpy 0), and the inertia about the centre of mass,
I_cm = I_o - m ((c.c) 1 - c c^T). Each chain joint gets
``<dynamics damping="fv" friction="fc"/>`` (Drake reads the damping as a force
element; Coulomb friction and armature are not URDF physics in Drake and stay in
identification.json). Relative mesh paths become absolute so the file loads
from any folder; ``package://`` URIs are kept.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from drakeft.identification.model import IdentificationModel
from drakeft.identification.physical import is_physically_consistent

__all__ = ["write_identified_urdf", "link_inertial"]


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
            dyn = ET.SubElement(
                joint,
                "dynamics",
                damping=_fmt(parts["fv"][i]),
                friction=_fmt(parts["fc"][i]),
            )
            dyn.tail = "\n  "
    for mesh in root.iter("mesh"):
        f = mesh.get("filename", "")
        if f and "://" not in f and not Path(f).is_absolute():
            mesh.set("filename", str((src.parent / f).resolve()))
    if comment:
        root.insert(0, ET.Comment(" " + comment.replace("--", "- -") + " "))
    tree.write(path, encoding="unicode", xml_declaration=False)
