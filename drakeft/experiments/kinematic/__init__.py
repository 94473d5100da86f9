"""Finite-time kinematic estimation (Section V-A, Figs. 4-13), on any arm.

- :mod:`.config`: ``KinematicExperimentConfig`` (defaults = the paper's setup;
  diagrams/kinematic_estimation.yaml);
- :mod:`.build`: ``make_kinematic_diagram(config)`` -> (diagram, handles);
- :mod:`.run`: ``run_kinematic_experiment(config)`` -> logs and metrics, and the
  parallel runner;
- :mod:`.metrics`: Theorem 1's bound;
- :mod:`.figures`: Figs. 4-13 (the only matplotlib importer).

The names of the first layout's ``drakeft.experiments.kinematic`` module are
re-exported here.
"""

from drakeft.experiments.kinematic.build import (  # noqa: I001 - after config
    chain_frames,
    kinematic_chain,
    make_kinematic_diagram,
    resolve_config,
)
from drakeft.experiments.kinematic.config import (
    ESTIMATORS,
    PAPER_INITIAL_ESTIMATE,
    IntegratorConfig,
    KinematicExperimentConfig,
    TrajectoryConfig,
    load_kinematic_config,
    validate,
)
from drakeft.experiments.kinematic.figures import write_kinematic_figures
from drakeft.experiments.kinematic.metrics import theorem1_bound
from drakeft.experiments.kinematic.run import (
    DIVERGENCE_CHECK_PERIOD,
    DIVERGENCE_TRACKING_ERROR,
    divergence_checks,
    gradient_gain_sweep,
    run_kinematic_experiment,
    run_kinematic_experiments,
)

__all__ = [
    "DIVERGENCE_CHECK_PERIOD",
    "DIVERGENCE_TRACKING_ERROR",
    "ESTIMATORS",
    "PAPER_INITIAL_ESTIMATE",
    "IntegratorConfig",
    "KinematicExperimentConfig",
    "TrajectoryConfig",
    "chain_frames",
    "divergence_checks",
    "gradient_gain_sweep",
    "kinematic_chain",
    "load_kinematic_config",
    "make_kinematic_diagram",
    "resolve_config",
    "run_kinematic_experiment",
    "run_kinematic_experiments",
    "theorem1_bound",
    "validate",
    "write_kinematic_figures",
]
