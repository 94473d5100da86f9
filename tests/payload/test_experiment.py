"""``experiment: payload`` (issue 23, item 1): the config, its bad input, the
``drakeft run`` outputs, and the information-metric projection on the cone.

Oracles: Drake's MathematicalProgram (an SDP solved by Clarabel/SCS) for the
projection; the truth of the simulated pick-up for the metrics.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from drakeft.cli import main
from drakeft.configs import ConfigError, load_config
from drakeft.online.natural import pseudo_inertia
from drakeft.payload.config import PayloadExperimentConfig, PayloadFiniteTime
from drakeft.payload.estimator import (
    PayloadEstimator,
    project_to_cone,
    project_to_cone_weighted,
)

BOX = "{time: 0.2, mass: 2.0, com: [0.0, 0.0, 0.05], inertia: [0.0033, 0.0033, 0.0033, 0.0, 0.0, 0.0]}"  # noqa: E501


def _write(tmp_path, text, name="cfg.yaml"):
    path = tmp_path / name
    path.write_text("experiment: payload\n" + text)
    return path


def test_shipped_configs_load():
    for robot in ("panda", "baxter"):
        name, config = load_config(f"diagrams/payload_{robot}.yaml")
        assert name == "payload" and isinstance(config, PayloadExperimentConfig)
        assert config.robot.name == robot
        assert [p.mass for p in config.payloads] == [2.0, 1.0, 0.0]
        assert isinstance(config.estimator, PayloadFiniteTime)
        assert config.sensors.torque_noise_sigma == 0.05
        assert len(config.friction.coulomb) == 7


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "payloads: [{time: 0.2, mass: -1.0}]\n",
            "payloads[0]: mass must be finite and >= 0 kg",
        ),
        (
            "payloads: [{time: 0.2, mass: 1.0, inertia: [0.001, 0.001, 0.01, 0.0, "
            "0.0, 0.0]}]\n",
            "outside the physical set",
        ),
        ("duration: 1.0\npayloads: [{time: 1.5, mass: 1.0}]\n", "payloads[0].time"),
        ("payloads: [{time: -0.5, mass: 1.0}]\n", "payloads[0].time"),
        (
            "estimator: !PayloadFiniteTime {law: natural, adaptation_gain: 0.0}\n",
            "estimator.adaptation_gain",
        ),
        (
            "estimator: !PayloadFiniteTime {law: natural, adaptation_gain: -2.0}\n",
            "estimator.adaptation_gain",
        ),
        ("estimator: !PayloadFiniteTime {law: euclid}\n", "estimator.law"),
        (
            "estimator: !PayloadFiniteTime {law: natural, natural_step: big}\n",
            "estimator.natural_step",
        ),
        (
            "estimator: !PayloadFiniteTime {prior_radius: -0.1}\n",
            "estimator.prior_radius",
        ),
        ("sensors: {delay_steps: 2}\n", "sensors.delay_steps"),
        ("K: [1.0, 2.0]\n", "K"),
        ("robot: nosuchrobot\n", "robot"),
    ],
)
def test_bad_input_is_one_line_exit_2(tmp_path, capsys, text, message):
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        load_config(path)
    assert "\n" not in str(err.value) and message in str(err.value), str(err.value)
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == 2
    out = capsys.readouterr().err.strip()
    assert len(out.splitlines()) == 1 and "Traceback" not in out, out
    assert not (tmp_path / "o").exists()


def test_seeds_flag_is_refused(tmp_path, capsys):
    path = _write(tmp_path, "duration: 0.5\npayloads: [{time: 0.2, mass: 1.0}]\n")
    assert main(["run", str(path), "--seeds", "2", "--out", str(tmp_path / "o")]) == 2
    assert "--seeds is not available" in capsys.readouterr().err


def test_drakeft_run_writes_metrics(tmp_path, capsys):
    """A 1.2-s Panda run with torque noise: the outputs and the metrics names
    of the issue's interface, the estimate physically consistent at every
    step, the mass close to the box's at the end."""
    path = _write(
        tmp_path,
        f"robot: panda\nduration: 1.2\npayloads: [{BOX}]\n"
        "sensors: {torque_noise_sigma: 0.05}\n"
        "friction: {viscous: [0.5, 0.5, 0.3, 0.3, 0.1, 0.1, 0.05]}\n",
    )
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "K = [" in err and "(unset;" in err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["experiment"] == "payload"
    (p,) = metrics["payloads"]
    for key in ("time", "final_mass_rel_error", "final_com_error_m",
                "time_to_mass_2pct_s", "time_to_com_5mm_s",
                "final_inertia_rel_error"):  # fmt: skip
        assert key in p, key
    assert p["time"] == 0.2
    assert p["final_mass_rel_error"] < 0.02
    assert metrics["physically_consistent_every_step"] is True
    assert metrics["tracking_rmse_overall"] < 0.05
    assert (out / "logs.npz").is_file() and (out / "config.yaml").is_file()
    logs = np.load(out / "logs.npz")
    assert logs["run/phi_hat"].shape == (1201, 10)
    # the truth switches at the pick-up
    t = logs["run/t"]
    assert np.all(logs["run/phi_true"][t < 0.2] == 0)
    assert logs["run/phi_true"][-1, 0] == pytest.approx(2.0)


def _sdp_projection(phi, W):
    """The oracle: min (x - phi)^T W (x - phi) s.t. P(x) >= 0, by Drake."""
    from pydrake.solvers import MathematicalProgram, Solve

    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(10, "x")
    P = pseudo_inertia(np.eye(10))  # P(x) = sum_k x_k P(e_k): linear
    expr = P[0] * x[0]
    for k in range(1, 10):
        expr = expr + P[k] * x[k]
    prog.AddPositiveSemidefiniteConstraint(expr)
    prog.AddQuadraticCost(2 * W, -2 * W @ phi, float(phi @ W @ phi), x)
    result = Solve(prog)
    assert result.is_success()
    return result.GetSolution(x)


def test_information_projection_matches_an_sdp_solver():
    rng = np.random.default_rng(3)
    for _ in range(6):
        phi = rng.standard_normal(10)
        A = rng.standard_normal((10, 10))
        W = A @ A.T + 0.1 * np.eye(10)
        x, moved = project_to_cone_weighted(phi, W, iterations=30)
        assert moved
        assert np.linalg.eigvalsh(pseudo_inertia(x))[0] >= -1e-12
        ref = _sdp_projection(phi, W)

        def cost(z, phi=phi, W=W):
            return float((z - phi) @ W @ (z - phi))

        assert cost(x) <= cost(ref) * 1.01 + 1e-6, (cost(x), cost(ref))
        # and never worse than the Frobenius projection in this metric
        assert cost(x) <= cost(project_to_cone(phi)[0]) + 1e-12
    # a point on the cone is kept
    inside = pseudo_inertia(np.zeros(10))
    inside[:] = np.eye(4)
    from drakeft.online.natural import phi_from_pseudo_inertia

    phi = phi_from_pseudo_inertia(inside)
    x, moved = project_to_cone_weighted(phi, np.eye(10))
    assert not moved and np.array_equal(x, phi)


def test_natural_payload_law_stays_positive_definite():
    """law: natural: the payload's pseudo-inertia stays positive definite at
    every sample, with noisy data."""
    from drakeft.payload.simulate import PayloadEvent, simulate_payload

    run = simulate_payload(
        "panda",
        [PayloadEvent(0.1, 2.0, [0, 0, 0.05], [0.0033] * 3 + [0, 0, 0])],
        duration=0.6,
        law="natural",
        torque_noise=0.05,
        estimator_options={"adaptation_gain": 1.0},
    )
    assert run.min_eigenvalue.min() > 0
    assert run.phi_hat[-1, 0] > run.phi_hat[0, 0]  # the mass estimate moved up


def test_natural_payload_law_reconverges():
    """law: natural with the shipped step rule (steepest, two steps per
    sample, the prior-driven target, restart on a detected change): Panda,
    torque noise 0.05 N m, the box picked up at 0.1 s: mass within 2 % and
    centre of mass within 5 mm by 0.9 s after, positive definite at every
    sample. (The fixed gain gamma = 1 left the centre of mass ~5 cm off
    2.5 s after; docs/payload.md.)"""
    from drakeft.payload.simulate import (
        PayloadEvent,
        payload_metrics,
        simulate_payload,
    )

    run = simulate_payload(
        "panda",
        [PayloadEvent(0.1, 2.0, [0, 0, 0.05], [0.0033] * 3 + [0, 0, 0])],
        duration=1.0,
        law="natural",
        torque_noise=0.05,
        estimator_options={
            "time_constant": 0.02,
            "forgetting": 6.0,
            "natural_step": "steepest",
            "natural_iterations": 2,
            "prior_radius": 0.1,
            "change_threshold": 4.0,
        },
    )
    assert run.min_eigenvalue.min() > 0
    (m,) = payload_metrics(run)
    assert m["time_to_mass_2pct_s"] is not None, m
    assert m["time_to_mass_2pct_s"] <= 0.9 and m["time_to_com_5mm_s"] <= 0.9, m
    assert m["final_mass_rel_error"] < 0.02 and m["final_com_error_m"] < 0.005, m


def test_natural_gamma_must_be_positive():
    from drakeft.payload.simulate import _build

    _, plant, _ = _build("panda")
    from drakeft.dynamics import InertialRegressor

    reg = InertialRegressor(plant)
    arm = reg.parameters(plant.CreateDefaultContext())
    with pytest.raises(ValueError, match="adaptation_gain"):
        PayloadEstimator(reg, arm, time_step=1e-3, law="natural", adaptation_gain=0)


@pytest.mark.parametrize(
    ("flag", "value"), [("--method", "batch"), ("--validate-fraction", "0.2")]
)
def test_identify_payload_refuses_flags_it_would_ignore(tmp_path, capsys, flag, value):
    code = main(["identify", str(tmp_path / "log.npz"), "--robot", "panda",
                 "--payload", flag, value, "--out", str(tmp_path / "o")])  # fmt: skip
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{flag} does not apply to --payload" in err


def test_an_unset_velocity_window_is_printed_as_chosen(tmp_path):
    """No window rule runs in the payload experiment: an unset window with a
    stencil velocity is the even number of periods nearest 5 ms (4 ms at the
    payload's 1-ms period: 5 ms, odd, was refused), and the run says so; a set
    one is not listed."""
    from drakeft.payload.experiment import chosen_settings

    text = (
        f"robot: panda\nduration: 1.0\npayloads: [{BOX}]\n"
        "sensors: {velocity: savitzky_golay, encoder_resolution: 4.79e-05}\n"
    )
    lines = chosen_settings(load_config(_write(tmp_path, text))[1])
    assert "sensors.velocity_window = 0.004 (unset;" in "\n".join(lines)
    text = text.replace("savitzky_golay,", "savitzky_golay, velocity_window: 0.02,")
    lines = chosen_settings(load_config(_write(tmp_path, text))[1])
    assert "velocity_window" not in "\n".join(lines)
