"""drakeft: finite-time adaptive identification and control of robot arms.

The blocks are Drake systems.

Implements Yang et al., "Adaptive Parameter Estimation and Control Design for Robot
Manipulators With Finite-Time Convergence", IEEE TIE 2018.
"""

from drakeft import _kernel_cache

__version__ = "0.1.0"

# numba's cache, keyed by the kernels' sources (see drakeft._kernel_cache); before
# any module that defines a kernel is imported.
_kernel_cache.configure()


def identify(log, robot, **kwargs):
    """Identifies ``robot``'s dynamics from ``log``: see
    drakeft.identification.pipeline.identify (imported on first use)."""
    from drakeft.identification.pipeline import identify as _identify

    return _identify(log, robot, **kwargs)
