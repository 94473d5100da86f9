"""The registry of online dynamic estimators: kind -> (config dataclass, factory).

Layer: online (no pydrake). Experiment builders and the benchmark create
estimators from plain mappings such as ``{kind: rls, forgetting: 0.5}``::

    dut = make_estimator({"kind": "rls", "forgetting": 0.5}, num_parameters=43,
                         num_outputs=7)

Each config dataclass lists the gains of one kind with their defaults (the
constructor keywords of its class, same names and units). ``ESTIMATORS[kind]`` is
``(ConfigClass, factory)`` with ``factory(config, num_parameters, num_outputs,
initial_estimate=None) -> estimator``. Unknown kinds, unknown fields and bad values
raise a one-line ValueError naming them.
"""

from __future__ import annotations

import dataclasses
import inspect
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from drakeft.online.estimators import (
    CompositeEstimator,
    ConcurrentLearningEstimator,
    DremEstimator,
    FiniteTimeEstimator,
    GradientEstimator,
    RlsEstimator,
)

__all__ = [
    "ESTIMATORS",
    "CompositeConfig",
    "ConcurrentConfig",
    "DremConfig",
    "FiniteTimeConfig",
    "GradientConfig",
    "RlsConfig",
    "estimator_config",
    "make_estimator",
]


@dataclass
class FiniteTimeConfig:
    """The paper's FT estimator, eqs. (13), (17)-(23)."""

    forgetting: float = 2.0  # delta (1/s)
    initial_information: float = 1.0  # eta of Q0 = eta I
    min_reciprocal_condition: float = 1e-15


@dataclass
class GradientConfig:
    """drakeft.online.estimators.GradientEstimator."""

    gain: float = 0.2  # Gamma (1/s per unit of S^T S / m^2)
    normalization: float = 0.0  # mu of m^2 = 1 + mu ||S||^2


@dataclass
class RlsConfig:
    """drakeft.online.estimators.RlsEstimator."""

    forgetting: float = 0.5  # delta (1/s): lambda = e^{-delta h} per sample
    initial_covariance: float = 1e3  # P(0) = p0 I
    max_trace: float = 0.0  # bound on trace(P); 0 = 10 P p0


@dataclass
class DremConfig:
    """drakeft.online.estimators.DremEstimator."""

    forgetting: float = 1.0  # a (1/s), rate of the extension filter
    gain: float = 100.0  # gamma (1/s)
    min_reciprocal_condition: float = 1e-14


def _default(cls: type, name: str):
    """The default of keyword ``name`` of ``cls``'s constructor: the class is
    the one source of its defaults."""
    return inspect.signature(cls.__init__).parameters[name].default


@dataclass
class CompositeConfig:
    """drakeft.online.estimators.CompositeEstimator (Slotine-Li, BGF); its
    defaults are the class's own (0.5 1/s, 1e3). The composite *controller*'s
    (5 1/s, 100) are drakeft.online.controllers.composite.COMPOSITE_*: there P
    is also the tracking term's gain."""

    forgetting: float = _default(CompositeEstimator, "forgetting")  # lambda_0 (1/s)
    initial_gain: float = _default(CompositeEstimator, "initial_gain")  # gamma_0
    max_trace: float = 0.0  # k_0; 0 = 10 P gamma_0


@dataclass
class ConcurrentConfig:
    """drakeft.online.estimators.ConcurrentLearningEstimator."""

    gain: float = 10.0  # Gamma (1/s per unit of S^T S)
    normalization: float = 0.0  # mu on the current sample
    stack_size: int = 20  # recorded samples (N rows each)
    record_interval: float = 0.05  # s
    novelty: float = 0.05  # relative change of S to record


def _keywords(config) -> dict:
    """The constructor keywords of a config: its fields, max_trace = 0 meaning the
    class's default (None)."""
    keywords = dataclasses.asdict(config)
    if "max_trace" in keywords:
        keywords["max_trace"] = keywords["max_trace"] or None
    return keywords


def _ft(config: FiniteTimeConfig, num_parameters, num_outputs, initial_estimate=None):
    if initial_estimate is not None and np.any(np.asarray(initial_estimate) != 0):
        raise ValueError(
            "the FT estimate starts at Q B_c = 0 (eq. 23): no initial_estimate"
        )
    return FiniteTimeEstimator(num_parameters, num_outputs, **_keywords(config))


def _factory(cls: type) -> Callable:
    """factory(config, P, N, initial_estimate=None) -> cls(P, N, **config fields)."""

    def factory(config, num_parameters, num_outputs, initial_estimate=None):
        return cls(
            num_parameters,
            num_outputs,
            **_keywords(config),
            initial_estimate=initial_estimate,
        )

    return factory


#: kind -> (config dataclass, factory(config, P, N, initial_estimate=None)).
ESTIMATORS: dict[str, tuple[type, Callable]] = {
    "ft": (FiniteTimeConfig, _ft),
    "gradient": (GradientConfig, _factory(GradientEstimator)),
    "rls": (RlsConfig, _factory(RlsEstimator)),
    "drem": (DremConfig, _factory(DremEstimator)),
    "composite": (CompositeConfig, _factory(CompositeEstimator)),
    "concurrent": (ConcurrentConfig, _factory(ConcurrentLearningEstimator)),
}


def estimator_config(spec: Mapping):
    """(kind, config) from a mapping ``{kind: ..., <gain>: ...}``.

    Raises:
        ValueError: one line naming an unknown kind, an unknown field or a value
            of the wrong type.
    """
    if not isinstance(spec, Mapping):
        raise ValueError(f"an estimator must be a mapping with 'kind', got {spec!r}")
    fields = dict(spec)
    kind = fields.pop("kind", None)
    if kind not in ESTIMATORS:
        known = ", ".join(ESTIMATORS)
        raise ValueError(f"unknown estimator kind {kind!r} (known: {known})")
    cls = ESTIMATORS[kind][0]
    names = {f.name: f for f in dataclasses.fields(cls)}
    for name, value in fields.items():
        if name not in names:
            raise ValueError(
                f"estimator kind {kind!r}: unknown field {name!r} "
                f"(fields: {', '.join(names)})"
            )
        want = names[name].type
        ok = (
            isinstance(value, int) and not isinstance(value, bool)
            if want in ("int", int)
            else isinstance(value, int | float) and not isinstance(value, bool)
        )
        if not ok:
            raise ValueError(
                f"estimator kind {kind!r}: field {name!r} must be a number, "
                f"got {value!r}"
            )
    return kind, cls(**fields)


def make_estimator(spec, num_parameters: int, num_outputs: int, initial_estimate=None):
    """An estimator from a mapping (see :func:`estimator_config`) or a config
    dataclass instance of the registry. Bad values raise the class's ValueError,
    prefixed with the kind."""
    if isinstance(spec, Mapping):
        kind, config = estimator_config(spec)
    else:
        matches = [k for k, (cls, _) in ESTIMATORS.items() if type(spec) is cls]
        if not matches:
            raise ValueError(f"not an estimator config: {spec!r}")
        kind, config = matches[0], spec
    try:
        return ESTIMATORS[kind][1](
            config, num_parameters, num_outputs, initial_estimate
        )
    except ValueError as e:
        raise ValueError(f"estimator kind {kind!r}: {e}") from None
