"""What ``identify`` returns: one MethodResult per method and the
IdentificationResult around them (its identification.json and its files).

Layer: identification.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from drakeft.identification.batch import LinearFit
from drakeft.identification.model import IdentificationModel
from drakeft.logs import JointLog

__all__ = ["IdentificationResult", "MethodResult"]


@dataclasses.dataclass
class MethodResult:
    """One method's outcome.

    Attributes:
        fit: the base-parameter estimate (names, values, std).
        torque_rmse: (N,) held-out torque RMSE per joint (N m).
        torque_rmse_overall: sqrt of the mean of the squared per-joint RMSEs (N m).
        wall_time_s: time of this method alone (s; the shared smoothing and
            regressor evaluation are in IdentificationResult.preprocessing_time_s).
        theta: all standard parameters (physical method only, else None).
        predicted: (K_val, N) held-out torque prediction (N m).
        history: online estimate over time {"t", "estimate"} (online only).
        torque_rmse_filtered: (N,) held-out RMSE against the filtered torque.
        validation_log: the score on another log (--validate-log), or None.
    """

    fit: LinearFit
    torque_rmse: np.ndarray
    wall_time_s: float
    predicted: np.ndarray
    theta: np.ndarray | None = None
    history: dict | None = None
    torque_rmse_filtered: np.ndarray | None = None
    validation_log: dict | None = None

    @property
    def torque_rmse_filtered_overall(self) -> float:
        return float(np.sqrt(np.mean(self.torque_rmse_filtered**2)))

    @property
    def torque_rmse_overall(self) -> float:
        return float(np.sqrt(np.mean(self.torque_rmse**2)))


@dataclasses.dataclass
class IdentificationResult:
    """What ``identify`` returns; ``write(out_dir)`` saves it (see the CLI)."""

    robot: str
    model: IdentificationModel
    log: JointLog
    identification_log: JointLog
    validation_log: JointLog
    methods: dict[str, MethodResult]
    nominal_rmse: np.ndarray
    nominal_predicted: np.ndarray
    excitation: dict
    preprocessing_time_s: float
    wall_time_s: float
    validate_fraction: float
    smoothing: dict = dataclasses.field(default_factory=dict)
    nominal_rmse_filtered: np.ndarray | None = None
    other_log: dict | None = None

    @property
    def nominal_rmse_overall(self) -> float:
        return float(np.sqrt(np.mean(self.nominal_rmse**2)))

    def to_json(self) -> dict:
        """The identification.json content (keys of the issue's Interface)."""
        log = self.log
        steps = log.time_steps()
        out = {
            "robot": self.robot,
            "joint_names": list(self.model.joint_names),
            "log": {
                "source": log.source,
                "samples": log.num_samples,
                "duration_s": log.duration,
                "time_step_s": {
                    "min": float(steps.min()),
                    "median": float(np.median(steps)),
                    "max": float(steps.max()),
                },
                "has_velocity": log.v is not None,
                "issues": list(log.issues),
            },
            "removed_rows": int(log.removed_rows),
            "validate_fraction": self.validate_fraction,
            "identification_samples": self.identification_log.num_samples,
            "validation_samples": self.validation_log.num_samples,
            "model": {
                "friction": self.model.friction,
                "armature": self.model.armature,
                "offset": self.model.offset,
                "coulomb_velocity_rad_s": self.model.coulomb_velocity,
                "num_standard": self.model.num_parameters,
                "num_base": self.model.base.num_base,
            },
            "excitation": self.excitation,
            "smoothing": self.smoothing,
            "nominal_validation": {
                "torque_rmse": self.nominal_rmse.tolist(),
                "torque_rmse_overall": self.nominal_rmse_overall,
            },
            "nominal_validation_filtered": {
                "torque_rmse": self.nominal_rmse_filtered.tolist(),
                "torque_rmse_overall": float(
                    np.sqrt(np.mean(self.nominal_rmse_filtered**2))
                ),
            },
            "methods": {},
            "validation_log": None
            if self.other_log is None
            else {k: v for k, v in self.other_log.items() if k != "methods"},
            "preprocessing_wall_time_s": self.preprocessing_time_s,
            "wall_time_s": self.wall_time_s,
        }
        for name, r in self.methods.items():
            entry = {
                "base_parameters": {
                    "names": list(r.fit.names),
                    "values": r.fit.values.tolist(),
                    "std": [
                        None if not np.isfinite(s) else float(s) for s in r.fit.std
                    ],
                },
                "validation": {
                    "torque_rmse": r.torque_rmse.tolist(),
                    "torque_rmse_overall": r.torque_rmse_overall,
                    "improvement_over_nominal": self.nominal_rmse_overall
                    / max(r.torque_rmse_overall, 1e-300),
                },
                "validation_filtered": {
                    "torque_rmse": r.torque_rmse_filtered.tolist(),
                    "torque_rmse_overall": r.torque_rmse_filtered_overall,
                },
                "wall_time_s": r.wall_time_s,
                "details": r.fit.extra,
            }
            if r.validation_log is not None:
                entry["validation_log"] = r.validation_log
            if r.theta is not None:
                parts = self.model.split(r.theta)
                entry["standard_parameters"] = {
                    "names": list(self.model.parameter_names),
                    "values": r.theta.tolist(),
                }
                entry["friction"] = {
                    "viscous": parts["fv"].tolist(),
                    "coulomb": parts["fc"].tolist(),
                    "armature": parts["ia"].tolist(),
                    "offset": parts["fo"].tolist(),
                }
            out["methods"][name] = entry
        return out

    def write(self, out_dir: str | Path) -> None:
        """identification.json, identified.urdf and identified_robot.yaml (if
        the physical fit ran), figures and report.md into ``out_dir`` (created
        if needed; the CLI writes through drakeft.io.atomic_output_dir). The
        files hold no absolute path: the folder can be moved."""
        from drakeft.identification.outputs import write_outputs

        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        write_outputs(self, out_dir)
