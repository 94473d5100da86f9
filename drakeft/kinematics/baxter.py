"""The paper's Table II DH chain of the Baxter left arm.

Layer: numerics.
"""

from __future__ import annotations

import numpy as np

from drakeft import models
from drakeft.kinematics.dh import DHChain

__all__ = ["BAXTER_DH", "PAPER_TABLE_II_THETA"]


def _baxter_dh() -> DHChain:
    """Table II of the paper, with the lengths measured from models/ (the truth).

    Row i of Table II maps to the URDF joints as follows (the DH frames sit at the
    URDF joint frames, shifted along the joint axes):
      a1 = x of left_s1's origin, a3 = x of left_e1's, a5 = x of left_w1's;
      d3 = x of left_e0 + z of left_e1; d5 = x of left_w0 + z of left_w1;
      d7 = x of left_w2 + z of the left_hand weld.
    """
    o = models.baxter_joint_origins()
    a1 = o["left_s1"][0]
    a3 = o["left_e1"][0]
    a5 = o["left_w1"][0]
    d3 = o["left_e0"][0] + o["left_e1"][2]
    d5 = o["left_w0"][0] + o["left_w1"][2]
    d7 = o["left_w2"][0] + o["left_hand"][2]
    half_pi = np.pi / 2
    return DHChain(
        alpha=np.array([0.0, -half_pi, half_pi, -half_pi, half_pi, -half_pi, half_pi]),
        a=np.array([0.0, a1, 0.0, a3, 0.0, a5, 0.0]),
        d=np.array([0.0, 0.0, d3, 0.0, d5, 0.0, d7]),
        theta_offset=np.array([0.0, half_pi, 0.0, 0.0, 0.0, 0.0, 0.0]),
        # theta = [a1, a3, a5, d3, d5, d7]
        unknown=(1, 3, 5, 7 + 2, 7 + 4, 7 + 6),
    )


#: The paper's Table II for the Baxter left arm; theta = [a1, a3, a5, d3, d5, d7].
BAXTER_DH: DHChain = _baxter_dh()

#: The paper's nominal values of [a1, a3, a5, d3, d5, d7] (Section V-A), in metres.
PAPER_TABLE_II_THETA = np.array([0.069, 0.069, 0.01, 0.36435, 0.37429, 0.22953])
