"""Identification of a robot's dynamics from recorded joint logs.

``identify(log, robot)`` runs the batch (zero-phase filtering + OLS/WLS), the
physically consistent (SDP) and the online (log replayed through Drake blocks)
methods on the first part of a log and validates them on the rest; see
drakeft.identification.pipeline. The pieces: model (regressor with friction and
armature, smoothing), batch, physical, online, urdf, synthetic (logs with a known
answer), outputs (files).
"""

from drakeft.identification.batch import ExcitationError, LinearFit, fit_batch
from drakeft.identification.model import IdentificationModel, resolve_robot
from drakeft.identification.physical import SolverError
from drakeft.identification.pipeline import (
    METHODS,
    IdentificationResult,
    MethodResult,
    identify,
)

__all__ = [
    "METHODS",
    "ExcitationError",
    "IdentificationModel",
    "IdentificationResult",
    "LinearFit",
    "MethodResult",
    "SolverError",
    "fit_batch",
    "identify",
    "resolve_robot",
]
