"""The estimator configs of the dynamic experiment (``estimator:``), a tagged union.

``estimator: !DynamicFiniteTime {...}`` (the untagged default),
``!OnlineEstimator {...}`` or ``none`` (:class:`NoEstimator`).

Layer: builders (plain dataclasses).
"""

import dataclasses
from dataclasses import field

__all__ = [
    "ESTIMATOR_REGRESSORS",
    "PAPER_ESTIMATOR",
    "DynamicFiniteTime",
    "EstimatorConfig",
    "NoEstimator",
    "OnlineEstimator",
]

#: The paper's estimator settings (Section V-B; eta and l are drakeft's): the
#: values of the DynamicFiniteTime fields left unset in the ideal world
#: (drakeft.experiments.dynamic.auto).
PAPER_ESTIMATOR = dict(
    forgetting=2.0, initial_information=1.0, filter_time_constant=0.01
)


@dataclasses.dataclass
class DynamicFiniteTime:
    """The FT dynamic estimator, eqs. (13)-(19): information U_c, B_c with
    forgetting and the closed-form Q B_c.

    The chain is regressor -> estimator: ``regressor`` chooses the measurement
    model y = S Phi it reads,

    - "fused" (default): the paper's acceleration form, regressor, accumulation
      and solve in one numba kernel (DynamicFiniteTimeEstimator; the fast path);
    - "acceleration": the same measurement model as separate blocks,
      AccelerationRegressor -> EstimatorSystem(FiniteTimeEstimator) (bitwise the
      same estimate; a filter or another estimator can be put in between);
    - "filtered": the acceleration-free momentum form, FilteredRegressor
      (1/(l s + 1), l = ``filter_time_constant``) -> EstimatorSystem.

    ``forgetting``, ``initial_information`` and ``filter_time_constant`` left
    out (None) are chosen: the paper's values (2, 1, 0.01 s) in the ideal world,
    else by the rule of drakeft.experiments.dynamic.auto from the declared
    signals (docs/real_signals_defaults.md); a value that is set is used as is.
    ``drakeft run`` prints each chosen value, and metrics.json records it
    (``auto_settings``).

    Attributes:
        forgetting: delta of (13), (17) (1/s). Paper: 2. None: chosen.
        initial_information: eta of Q0 = eta I (units of U_c). Not given in the
            paper; 1. None: chosen.
        time_step: period of the accumulation and solve (s), a multiple of the
            control time_step: 250 Hz. The paper runs it at the control rate
            (1 kHz); sampling does not change B_c = U_c Phi_r (exact data), so
            Q B_c converges the same (measured: 2.82e-8 at 10 s for 1 ms and for
            2 ms; 30-s FT run at 500 Hz / 250 Hz: final relative parameter error
            1.0e-13 / 1.7e-13, tracking RMSE 9.38e-6 / 9.31e-6 rad, all 43 base
            parameters within tolerance) and each halving of the rate saves half
            of the estimator's cost (30-s run: 3.87x -> 4.15x realtime).
        regressor: "fused", "acceleration" or "filtered" (see above); ""
            (default): the experiment's (:func:`resolved_regressor`): "fused"
            (the paper's exact-acceleration mode) for an ideal-world run (ideal
            ``sensors``, no ``friction``, no ``armature``), "filtered"
            otherwise: a run with any real-signal model never reads the
            plant's acceleration unless its config says so.
        filter_time_constant: l of the "filtered" form (s), >= 2 control
            time_steps. None: chosen (0.01 s in the ideal world).
        start_time: the accumulation starts at this time (s), >= 0; before it
            U_c, B_c keep their initial values (eta I, 0). Not with the
            "fused" regressor. None: chosen (0 in the ideal world; with a
            velocity estimated from the encoders, the start-up transient is
            left out: drakeft.experiments.dynamic.auto).
    """

    forgetting: float | None = None
    initial_information: float | None = None
    time_step: float = 4e-3
    regressor: str = ""
    filter_time_constant: float | None = None
    start_time: float | None = None


@dataclasses.dataclass
class OnlineEstimator:
    """Any estimator of drakeft.online.registry (rls, gradient, drem, composite,
    concurrent, ft) as regressor -> EstimatorSystem blocks.

    Attributes:
        kind: the registry's kind.
        options: its gains (the fields of the kind's config dataclass in
            drakeft.online.registry, with their units); left out: defaults.
        time_step: sample period of the estimator (s), > 0.
        regressor: the measurement model, "acceleration" (AccelerationRegressor)
            or "filtered" (FilteredRegressor, l = filter_time_constant).
        filter_time_constant: l of the "filtered" form (s).
    """

    kind: str = "rls"
    options: dict[str, float] = field(default_factory=dict)
    time_step: float = 4e-3
    regressor: str = "acceleration"
    filter_time_constant: float = 0.01


@dataclasses.dataclass
class NoEstimator:
    """No estimator block (``estimator: none``; for PID and Slotine-Li)."""


#: Measurement models of DynamicFiniteTime.regressor ("" = resolved_regressor).
ESTIMATOR_REGRESSORS = ("", "fused", "acceleration", "filtered")

EstimatorConfig = DynamicFiniteTime | OnlineEstimator | NoEstimator
