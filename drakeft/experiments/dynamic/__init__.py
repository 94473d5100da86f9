"""The dynamic estimation and adaptive control experiment (Sections III-B, IV, V-B).

- :mod:`.config`: the settings (``DynamicExperimentConfig``, the tagged
  controller and estimator configs); diagrams/dynamic_estimation.yaml holds
  the paper's setup. Its parts: :mod:`.controllers`, :mod:`.estimators`,
  :mod:`.signals`, :mod:`.paths`, :mod:`.shorthands` (the first layout),
  :mod:`.validation`; :mod:`.auto` chooses the unset estimator settings;
- :mod:`.blocks`: the block of each controller and estimator config,
  registered with drakeft.experiments.registry (imported here);
- :mod:`.build`: ``make_dynamic_diagram(config)`` -> (diagram, DynamicParts);
- :mod:`.run`: ``run_dynamic_experiment(config)`` -> DynamicExperimentResult;
- :mod:`.metrics`: metrics from the logs; :mod:`.checks`: design checks
  (sampled stability, excitation);
- :mod:`.figures`: Figs. 16-25 and Table III (the only matplotlib importer).

The names of the first layout's ``drakeft.experiments.dynamic`` module are
re-exported here.
"""

import dataclasses
from pathlib import Path

# The blocks of the dynamic configs, registered with drakeft.experiments.registry.
import drakeft.experiments.dynamic.blocks  # noqa: F401
from drakeft.experiments.dynamic.build import (
    DynamicParts,
    FlatSettings,
    Gains,
    flat_settings,
    make_dynamic_diagram,
    resolve_gains,
    robot_of,
)
from drakeft.experiments.dynamic.checks import (
    closed_loop_spectral_radius,
    damping_step_ratio,
    design_checks,
)
from drakeft.experiments.dynamic.config import (
    CONTROLLERS,
    MIN_BASE_SAMPLES,
    PAPER_ADAPTATION_GAIN,
    PAPER_K1,
    PAPER_K2,
    AdaptiveFiniteTime,
    DynamicExperimentConfig,
    DynamicFiniteTime,
    Na2015,
    NoEstimator,
    OnlineEstimator,
    Pid,
    SlotineLi,
    config_record,
    controller_kind,
    excitation_path,
    normalize_dynamic,
    repo_root,
    simulator_config,
    validate,
)
from drakeft.experiments.dynamic.figures import (
    LABELS,
    labels,
    table3_rows,
    write_parameter_figure,
    write_parameter_rmse_figure,
    write_rmse_figure,
    write_robust_term_figure,
    write_table3,
    write_tracking_figures,
)
from drakeft.experiments.dynamic.metrics import compute_metrics, regressor_call_time
from drakeft.experiments.dynamic.run import (
    DIVERGENCE_CHECK_PERIOD,
    DIVERGENCE_TORQUE_FACTOR,
    DIVERGENCE_TRACKING_ERROR,
    DynamicExperimentResult,
    divergence_checks,
    run_dynamic_experiment,
)
from drakeft.experiments.loader import load_mapping, read_mapping

__all__ = [
    "CONTROLLERS",
    "DIVERGENCE_CHECK_PERIOD",
    "DIVERGENCE_TORQUE_FACTOR",
    "DIVERGENCE_TRACKING_ERROR",
    "MIN_BASE_SAMPLES",
    "LABELS",
    "PAPER_ADAPTATION_GAIN",
    "PAPER_K1",
    "PAPER_K2",
    "AdaptiveFiniteTime",
    "DynamicExperimentConfig",
    "DynamicExperimentResult",
    "DynamicFiniteTime",
    "DynamicParts",
    "FlatSettings",
    "Gains",
    "Na2015",
    "NoEstimator",
    "OnlineEstimator",
    "Pid",
    "SlotineLi",
    "closed_loop_spectral_radius",
    "compute_metrics",
    "config_record",
    "controller_kind",
    "damping_step_ratio",
    "design_checks",
    "divergence_checks",
    "excitation_path",
    "flat_settings",
    "labels",
    "load_dynamic_config",
    "make_dynamic_diagram",
    "regressor_call_time",
    "repo_root",
    "resolve_gains",
    "robot_of",
    "run_dynamic_experiment",
    "simulator_config",
    "table3_rows",
    "validate",
    "write_parameter_figure",
    "write_parameter_rmse_figure",
    "write_rmse_figure",
    "write_robust_term_figure",
    "write_table3",
    "write_tracking_figures",
]


def load_dynamic_config(
    filename: str | Path | None = None, **overrides
) -> DynamicExperimentConfig:
    """Loads a DynamicExperimentConfig from YAML (defaults if None) through the one
    experiment loader (drakeft.experiments.loader, as ``drakeft.configs.load_config``
    does), then applies keyword overrides (field names; ``controller="pid"``
    shorthands work)."""
    if filename is None:
        config = DynamicExperimentConfig()
        return dataclasses.replace(config, **overrides) if overrides else config
    return load_mapping(
        read_mapping(filename),
        filename,
        DynamicExperimentConfig,
        validate,
        normalize_dynamic,
        **overrides,
    )
