"""Identification of a robot's dynamics from recorded joint logs.

``identify(log, robot)`` runs the batch (zero-phase filtering + OLS/WLS), the
physically consistent (SDP) and the online (log replayed through Drake blocks)
methods on the first part of a log and validates them on the rest; see
drakeft.identification.pipeline. The pieces: model (regressor with friction and
armature), smoothing (parallel filtering, the cut-off chosen by blocked
cross-validation), preparation (the log's checks), batch, robust (gap filling,
Huber's loss), physical, online (the log replayed through Drake blocks), scoring
(held-out RMSE), results (what identify returns), urdf, synthetic (logs with a
known answer), outputs (files), command (``drakeft identify``), validate
(``drakeft validate``).

The names below are imported on first use, so that ``drakeft --help`` does not
load pydrake.
"""

import importlib

_EXPORTS = {
    "METHODS": "pipeline",
    "IdentificationResult": "pipeline",
    "MethodResult": "pipeline",
    "identify": "pipeline",
    "ExcitationError": "batch",
    "LinearFit": "batch",
    "fit_batch": "batch",
    "IdentificationModel": "model",
    "resolve_robot": "model",
    "SolverError": "physical",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        module = importlib.import_module(f"drakeft.identification.{_EXPORTS[name]}")
        return getattr(module, name)
    raise AttributeError(f"module 'drakeft.identification' has no attribute {name!r}")
