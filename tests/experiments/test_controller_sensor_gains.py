"""Gains when the controller reads the declared sensors
(drakeft.experiments.dynamic.delay_gains): the sensed loop's limit against an
independent simulation of the sampled loop, the rule's choice, a run that
diverged with the undelayed defaults and is finite now, a set gain kept,
and a sensor set no default gain can serve."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

pytest.importorskip("drake")

from drakeft import cli  # noqa: E402
from drakeft.systems.sensors import SensorsConfig  # noqa: E402

H = 5e-4
SENSORS = """\
friction:
  viscous: [1.0, 1.0, 0.5, 0.5, 0.2, 0.2, 0.05]
  coulomb: [0.5, 0.5, 0.3, 0.3, 0.1, 0.1, 0.05]
  coulomb_velocity: 0.05
sensors:
  encoder_resolution: 4.7936899621426287e-05
  velocity: savitzky_golay
  velocity_window: 0.005
  torque_noise_sigma: 0.05
controller_sensors: true
time_step: 0.0005
"""


def _load(tmp_path, text, name="c.yaml"):
    from drakeft.configs import load_config

    path = tmp_path / name
    path.write_text(text)
    return load_config(path)[1]


def _simulated_radius(a, sensors: SensorsConfig, h=H) -> float:
    """Spectral radius of the scalar sampled loop simulated as Drake orders
    it (every discrete state updated at t_k from the values before t_k):
    the plant v_k+1 = v_k + u_k, q_k+1 = q_k + h (v_k + v_k+1) / 2 (a held
    torque, in units of h K / M); the SampleDelay ring (state output); the
    VelocityEstimator (state output, low-pass of the difference); the
    controller u_k = -a x (the velocity it reads). One step is linear in the
    state: its matrix is the step applied to the unit vectors (an oracle
    independent of the polynomial of delay_gains)."""
    s, j = sensors.delay_steps, sensors.jitter_steps
    delayed = bool(s or j)
    lag = s + j  # the worst jitter
    tau = sensors.velocity_time_constant
    alpha = math.exp(-h / tau) if tau > 0 else 0.0
    own = sensors.velocity is True
    # state: v, q, buffer of lag + 1 samples of [q, v], y = [q, v] (sampler
    # output), F (estimate), q_last
    nb = lag + 1

    def step(x):
        v, q = x[0], x[1]
        buf = x[2 : 2 + 2 * nb].reshape(nb, 2)
        y = x[2 + 2 * nb : 4 + 2 * nb]
        F, q_last = x[4 + 2 * nb], x[5 + 2 * nb]
        q_in, v_in = (y[0], y[1]) if delayed else (q, v)
        read = v_in if own else F
        u = -a * read
        F_new = alpha * F + (1 - alpha) * (q_in - q_last) / h
        new_buf = np.vstack([[q, v], buf[:-1]])  # newest first
        y_new = new_buf[lag]  # the sample lag periods before this one
        v_new = v + u
        q_new = q + h * (v + v_new) / 2
        return np.concatenate([[v_new, q_new], new_buf.ravel(), y_new, [F_new, q_in]])

    n = 6 + 2 * nb
    T = np.column_stack([step(e) for e in np.eye(n)])
    # the positions' integrator and the estimator's q_last hold a constant
    # offset (eigenvalue 1, no effect on the velocity): left out
    eig = np.abs(np.linalg.eigvals(T))
    eig = eig[np.abs(eig - 1.0) > 1e-9]
    return float(eig.max())


@pytest.mark.parametrize(
    "fields",
    [
        dict(velocity="savitzky_golay"),
        dict(velocity="difference", velocity_time_constant=0.002),
        dict(velocity="savitzky_golay", delay_steps=1),
        dict(velocity="central", delay_steps=1, jitter_steps=2),
        dict(velocity=True, encoder_resolution=1e-4, delay_steps=2),
    ],
)
def test_sensed_limit_is_the_boundary_of_the_simulated_loop(fields):
    from drakeft.experiments.dynamic.delay_gains import (
        delay_limit,
        sensed_delay_limit,
    )

    sensors = SensorsConfig(**fields)
    L, D = sensed_delay_limit(sensors, H)
    assert _simulated_radius(0.995 * L, sensors) < 1.0
    assert _simulated_radius(1.005 * L, sensors) > 1.0
    if sensors.velocity is True:
        assert L == delay_limit(D)
    if fields == dict(velocity="savitzky_golay"):
        # closed form: 2 z^3 - 2 z^2 + a z + a has a root on the unit circle
        # at a = 2 (sqrt 2 - 1)
        assert L == pytest.approx(2 * (math.sqrt(2) - 1), rel=1e-12)


def test_rule_choice_on_panda_against_the_loop_it_designs_for(tmp_path):
    from drakeft import stability
    from drakeft.excitation import FourierExcitation
    from drakeft.experiments.dynamic.config import excitation_path
    from drakeft.experiments.dynamic.delay_gains import (
        delay_limit,
        equivalent_delay,
        sensed_delay_limit,
        sensed_spectral_radius,
    )
    from drakeft.experiments.dynamic.gains import (
        gain_settings,
        resolve_gains,
        robot_of,
    )

    config = _load(tmp_path, "robot: {name: panda}\nduration: 1.0\n" + SENSORS)
    robot = robot_of(config)
    g = resolve_gains(config, robot)
    assert g.source == "sensor-rule"
    L, D = sensed_delay_limit(config.sensors, H)
    d_eq = equivalent_delay(L)
    assert (D, d_eq) == (0, 2) and delay_limit(2) <= L < delay_limit(1)
    model = robot.model
    K = g.K1 + g.K2 / config.controller.boundary_layer
    M = model.mass_matrix(model.q_ready)
    ratio = H * np.linalg.eigvals(np.linalg.solve(M, np.diag(K))).real.max()
    assert ratio == pytest.approx(0.4 * L / 2.0, rel=1e-9)
    ex = FourierExcitation.load(excitation_path(config))
    Q, V, A = ex.evaluate_batch(np.linspace(0, ex.period, 100, endpoint=False))
    Ms = [model.mass_matrix(q) for q in Q]
    peak = max(H * np.linalg.eigvals(np.linalg.solve(m, np.diag(K))).real.max()
               for m in Ms)  # fmt: skip
    assert peak < L  # the damping loop is stable along the reference
    tol = 1 + stability.RADIUS_TOLERANCE
    G = g.adaptation_gain
    sensors = config.sensors
    assert sensed_spectral_radius(model, K, G, H, Q, V, A, sensors) <= tol
    if G < stability.MAX_ADAPTATION_GAIN:  # 0.5 x the boundary: 2.5x unstable
        assert sensed_spectral_radius(model, K, 2.5 * G, H, Q, V, A, sensors) > tol
    # Without adaptation the matrix loop is the damping loop of the polynomial:
    # stable just below L_s at its worst sample, unstable just above.
    worst = Q[[int(np.argmax([H * np.linalg.eigvals(np.linalg.solve(
        m, np.diag(K))).real.max() for m in Ms]))]]  # fmt: skip
    z = np.zeros_like(worst)
    for f, ok in ((0.99, True), (1.01, False)):
        r = sensed_spectral_radius(model, f * L / peak * K, 0.0, H, worst, z, z,
                                   sensors)  # fmt: skip
        assert (r <= tol) == ok
    chosen = gain_settings(config)
    assert set(chosen) == {"K1", "controller.K2", "controller.adaptation_gain"}
    np.testing.assert_array_equal(chosen["K1"]["value"], g.K1)
    assert "L_s = 0.8284" in chosen["K1"]["reason"]
    # the controller reading the plant's state: the undelayed rule, as before
    plain = _load(tmp_path, "robot: {name: panda}\n" + SENSORS.replace(
        "controller_sensors: true", "controller_sensors: false"), "p.yaml")  # fmt: skip
    assert resolve_gains(plain, robot).source == "rule"
    assert gain_settings(plain) == {}


def _run(tmp_path, capsys, text, name):
    config = tmp_path / f"{name}.yaml"
    config.write_text("experiment: dynamic\n" + text)
    out = tmp_path / name
    code = cli.main(["run", str(config), "--out", str(out), "--duration", "0.15"])
    captured = capsys.readouterr()
    metrics = out / "metrics.json"
    return code, captured.err, json.loads(metrics.read_text()) if code == 0 else {}


def test_baxter_reading_sensors_diverged_with_paper_gains_and_is_finite_now(
    tmp_path, capsys
):
    from drakeft.experiments.dynamic.config import (
        PAPER_ADAPTATION_GAIN,
        PAPER_K1,
        PAPER_K2,
    )

    base = "robot: {name: baxter}\n" + SENSORS
    code, err, m = _run(tmp_path, capsys, base, "rule")
    assert code == 0, err
    assert m["tracking_rmse_overall"] < 0.05 and m.get("diverged") is None
    assert m["auto_settings"]["K1"]["value"][0] < PAPER_K1[0]
    printed = [s for s in err.splitlines() if "(unset; the controller reads" in s]
    assert [s.split(" = ")[0] for s in printed] == [
        "drakeft run: K1",
        "drakeft run: controller.K2",
        "drakeft run: controller.adaptation_gain",
    ]
    # A set gain is never overridden: the paper's, set, are used and diverge
    # (as the undelayed default did before this rule).
    paper = base.replace(
        "controller_sensors: true",
        f"controller_sensors: true\nK1: {list(PAPER_K1)}\n"
        f"controller: !AdaptiveFiniteTime\n  K2: {list(PAPER_K2)}\n"
        f"  adaptation_gain: {PAPER_ADAPTATION_GAIN}",
    )
    code, err, _ = _run(tmp_path, capsys, paper, "paper")
    assert code == 3 and "diverged" in err
    assert "(unset; the controller reads" not in err


def test_a_set_gain_is_kept_and_a_partial_set_is_refused(tmp_path):
    from drakeft.experiments.dynamic.gains import (
        gain_settings,
        resolve_gains,
        robot_of,
    )
    from drakeft.schema import ConfigError

    text = "robot: {name: panda}\n" + SENSORS
    mine = text + (
        "K1: [5.0, 5.0, 5.0, 5.0, 1.0, 1.0, 0.1]\ncontroller: !AdaptiveFiniteTime\n"
        "  K2: [0.4, 0.4, 0.4, 0.4, 0.08, 0.08, 0.008]\n  adaptation_gain: 3.0\n"
    )
    config = _load(tmp_path, mine)
    g = resolve_gains(config, robot_of(config))
    assert g.source == "config" and g.adaptation_gain == 3.0
    np.testing.assert_array_equal(g.K1, [5, 5, 5, 5, 1, 1, 0.1])
    assert gain_settings(config) == {}
    sl = _load(tmp_path, text + "controller: !SlotineLi {}\nestimator: none\n"
               "K1: [5.0, 5.0, 5.0, 5.0, 1.0, 1.0, 0.1]\n", "sl.yaml")  # fmt: skip
    assert resolve_gains(sl, robot_of(sl)).source == "config"
    partial = _load(tmp_path, text + "K1: [5.0, 5.0, 5.0, 5.0, 1.0, 1.0, 0.1]\n",
                    "partial.yaml")  # fmt: skip
    with pytest.raises(ConfigError, match="adaptation_gain"):
        resolve_gains(partial, robot_of(partial))


def test_a_sensor_delay_no_default_gain_serves_is_one_line_exit_2(tmp_path, capsys):
    text = "robot: {name: baxter}\n" + SENSORS.replace(
        "  torque_noise_sigma", "  delay_steps: 3\n  torque_noise_sigma"
    )
    code, err, _ = _run(tmp_path, capsys, text, "late")
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    assert "below lambda = 5" in lines[0] and "set K1, controller.K2" in lines[0]
