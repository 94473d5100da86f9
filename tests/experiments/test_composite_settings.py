"""The composite controller's unset forgetting and filter time constant are
chosen from the declared signals (drakeft.experiments.dynamic.composite_settings):
the law's defaults with exact measurements, the estimator rule's choice for
same config with noisy ones; a set field is never overridden."""

import dataclasses
import math

import numpy as np
import pytest

from drakeft.configs import load_config
from drakeft.excitation import FourierExcitation
from drakeft.experiments.dynamic import DynamicExperimentConfig
from drakeft.experiments.dynamic.auto import resolve_auto_settings
from drakeft.experiments.dynamic.composite_settings import (
    resolve_composite_settings,
)
from drakeft.experiments.dynamic.config import (
    Composite,
    DynamicFiniteTime,
    FrictionConfig,
)
from drakeft.experiments.dynamic.paths import excitation_path
from drakeft.schema import ConfigError
from drakeft.systems.sensors import SensorsConfig

NOISY = SensorsConfig(
    encoder_resolution=2 * math.pi / 2**17,
    velocity="savitzky_golay",
    velocity_window=0.004,
    torque_noise_sigma=0.05,
)


def _config(controller, **kwargs):
    return DynamicExperimentConfig(controller=controller, duration=10.0, **kwargs)


def test_noisy_signals_take_the_estimator_rules_choice():
    config, auto = resolve_composite_settings(_config(Composite(), sensors=NOISY))
    # the oracle: the estimator rule itself
    probe = dataclasses.replace(config, estimator=DynamicFiniteTime())
    e = resolve_auto_settings(probe)[0].estimator
    c = config.controller
    assert c.filter_time_constant == e.filter_time_constant
    # ... and that choice is 1 / omega_rms of the reference, omega_rms^2 =
    # E|qddot_d|^2 / E|qdot_d|^2, here from finite differences of q_d over one
    # period (the rule uses the excitation's analytic derivatives)
    ex = FourierExcitation.load(excitation_path(config))
    t = np.linspace(0.0, ex.period, 20001)
    q = np.array([ex.evaluate(ti)[0] for ti in t[::10]])
    dt = t[10] - t[0]
    qd = np.gradient(q, dt, axis=0)
    qdd = np.gradient(qd, dt, axis=0)
    omega = math.sqrt(np.sum(qdd[2:-2] ** 2) / np.sum(qd[2:-2] ** 2))
    assert c.filter_time_constant == pytest.approx(1.0 / omega, rel=1e-3)
    assert c.forgetting == e.forgetting == 0.2  # 1 / (T - t_s), t_s = T - 5 s
    assert set(auto) == {"controller.forgetting", "controller.filter_time_constant"}
    assert auto["controller.forgetting"]["value"] == c.forgetting
    assert "measurement noise" in auto["controller.forgetting"]["reason"]


def test_a_set_field_is_kept():
    config, auto = resolve_composite_settings(
        _config(Composite(forgetting=5.0), sensors=NOISY)
    )
    assert config.controller.forgetting == 5.0
    assert set(auto) == {"controller.filter_time_constant"}
    config, auto = resolve_composite_settings(
        _config(Composite(forgetting=2.0, filter_time_constant=0.05), sensors=NOISY)
    )
    assert (config.controller.forgetting, config.controller.filter_time_constant) == (
        2.0,
        0.05,
    )
    assert auto == {}


def test_exact_measurements_keep_the_laws_defaults():
    friction = FrictionConfig(viscous=[0.5] * 7, coulomb=[0.3] * 7)
    config, auto = resolve_composite_settings(_config(Composite(), friction=friction))
    c = config.controller
    assert (c.forgetting, c.filter_time_constant) == (5.0, 0.02)
    assert auto["controller.forgetting"]["reason"].startswith("exact measurements")


def test_yaml_leaves_them_unset(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text(
        "experiment: dynamic\ncontroller: !Composite {}\nduration: 1.0\n"
        "sensors: {torque_noise_sigma: 0.05}\n"
    )
    _, config = load_config(path)
    assert config.controller.forgetting is None
    assert config.controller.filter_time_constant is None
    path.write_text(
        "experiment: dynamic\ncontroller: !Composite {filter_time_constant: 0.0001}\n"
    )
    with pytest.raises(ConfigError, match="filter_time_constant"):
        load_config(path)
