"""drakeft: finite-time adaptive identification and control of robot arms.

The blocks are Drake systems.

Implements Yang et al., "Adaptive Parameter Estimation and Control Design for Robot
Manipulators With Finite-Time Convergence", IEEE TIE 2018.
"""

__version__ = "0.1.0"


def identify(log, robot, **kwargs):
    """Identifies ``robot``'s dynamics from ``log``: see
    drakeft.identification.pipeline.identify (imported on first use)."""
    from drakeft.identification.pipeline import identify as _identify

    return _identify(log, robot, **kwargs)
