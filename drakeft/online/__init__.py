"""drakeft.online: the paper's laws as plain classes, without Drake's systems.

For a real robot's control callback (libfranka, ur_rtde, the Baxter SDK) and for
the LeafSystems of drakeft.systems, which wrap these same classes (one
implementation). Nothing here allocates per call.
"""

from drakeft.online.controllers import AdaptiveFiniteTimeController

__all__ = ["AdaptiveFiniteTimeController"]
