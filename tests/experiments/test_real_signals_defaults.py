"""Issue 20: real signals by default.

- the controller compensates what the estimator identifies (friction and
  armature feedforward from the estimate, JointTermFeedforward);
- kinematic defaults on any arm: the position form where the filtered form
  cannot identify every parameter, and the unidentifiable ones named;
- estimator settings from the declared signals (drakeft.experiments.dynamic.auto):
  "unset" (None) resolved by a documented rule, a set field never overridden.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from drakeft import cli
from drakeft.dynamics import BaseParameters, DynamicRegressor, JointModel
from drakeft.experiments.dynamic import DynamicExperimentConfig, make_dynamic_diagram
from drakeft.experiments.dynamic.build import robot_of
from drakeft.experiments.dynamic.config import AdaptiveFiniteTime, FrictionConfig
from drakeft.systems.controllers import JointTermFeedforward

VISCOUS = [1.0, 1.0, 0.5, 0.5, 0.2, 0.2, 0.05]
COULOMB = [0.5, 0.5, 0.3, 0.3, 0.1, 0.1, 0.05]
ARMATURE = [0.05, 0.05, 0.02, 0.02, 0.005, 0.005, 0.005]
ROOT = Path(__file__).resolve().parents[2]
FRICTION = FrictionConfig(viscous=VISCOUS, coulomb=COULOMB, coulomb_velocity=0.05)


# ---------------------------------------------------------------- item 3


@pytest.fixture(scope="module")
def baxter_terms():
    """The Baxter model with viscous, Coulomb and armature columns, reduced."""
    robot = robot_of(DynamicExperimentConfig())
    jm = JointModel(viscous=True, coulomb=True, armature=True, coulomb_velocity=0.05)
    model = DynamicRegressor(robot.model.regressor, jm)
    base = BaseParameters.from_regressor(model, num_samples=200, seed=0)
    phi = np.concatenate([robot.phi, VISCOUS, COULOMB, ARMATURE])
    return model, base, phi


def test_joint_term_feedforward_is_the_models_joint_columns_at_the_reference(
    baxter_terms,
):
    """The block's discrete update against the model's own regressor: the
    joint-term columns of Y(q, qdot_r, qddot_r) times the true parameters, with
    an armature merged into an inertial base parameter left to the controller."""
    model, base, phi = baxter_terms
    n, lam, h = 7, 5.0, 5e-4
    dut = JointTermFeedforward(model, base, lambda_=lam, time_step=h)
    assert not dut.HasAnyDirectFeedthrough()
    names = dut.law.parameter_names
    assert any(s.startswith("fv(") for s in names)
    assert any(s.startswith("fc(") for s in names)
    assert any(s.startswith("Ia(") for s in names)
    theta = base.project(phi)
    cols = np.asarray(base.column_indices)
    joint_cols = [int(c) for c in cols if c >= 10 * n]
    rng = np.random.default_rng(1)
    context = dut.CreateDefaultContext()
    for _ in range(20):
        q, v, q_d, v_d, qdd_d = (rng.uniform(-1, 1, n) for _ in range(5))
        dut.get_input_port_estimated_state().FixValue(context, np.r_[q, v])
        dut.get_input_port_desired_state().FixValue(context, np.r_[q_d, v_d])
        dut.get_input_port_desired_acceleration().FixValue(context, qdd_d)
        dut.get_input_port_estimator().FixValue(context, theta)
        update = dut.EvalUniquePeriodicDiscreteUpdate(context)
        tau = update.get_vector(0).CopyToVector()
        v_r = v_d - lam * (q - q_d)
        vdot_r = qdd_d - lam * (v - v_d)
        Y = model.regressor(q, v_r, vdot_r)
        expected = Y[:, joint_cols] @ phi[joint_cols]
        np.testing.assert_allclose(tau, expected, rtol=1e-12, atol=1e-12)
        # the merged armature (joint 1: Izz + Ia) is not repeated here
        merged = [c for c in model.term_indices("armature") if c not in joint_cols]
        assert merged, "expected the base joint's armature to be merged"


def test_no_feedforward_without_joint_terms_or_when_opted_out():
    _, parts = make_dynamic_diagram(DynamicExperimentConfig(duration=0.1))
    assert parts.feedforward is None
    off = DynamicExperimentConfig(
        duration=0.1,
        friction=FRICTION,
        controller=AdaptiveFiniteTime(compensate_joint_terms=False),
    )
    assert make_dynamic_diagram(off)[1].feedforward is None
    on = DynamicExperimentConfig(duration=0.1, friction=FRICTION)
    ff = make_dynamic_diagram(on)[1].feedforward
    assert ff is not None
    assert len(ff.law.parameter_names) == 14  # fv and fc of 7 joints


def test_friction_is_compensated_in_closed_loop(tmp_path, capsys):
    """Baxter, friction in the plant, ideal sensors, defaults: once the
    estimator has the friction, tracking is as good as without friction
    (1e-5 rad on this run; 5e-3 rad with the inertial feedforward only)."""
    config = tmp_path / "friction.yaml"
    config.write_text(
        "experiment: dynamic\n"
        "robot: {name: baxter}\n"
        f"friction: {{viscous: {VISCOUS}, coulomb: {COULOMB}, "
        "coulomb_velocity: 0.05}\n"
    )
    out = tmp_path / "out"
    code = cli.main(["run", str(config), "--out", str(out), "--duration", "8"])
    assert code == 0, capsys.readouterr().err
    m = json.loads((out / "metrics.json").read_text())
    assert m["tracking_rmse_overall"] < 5e-5
    assert m["estimator_final_rel_error"] < 1e-3


# ---------------------------------------------------------------- item 2


def test_velocity_unidentifiable_names_the_base_translation():
    from drakeft.experiments.kinematic.build import kinematic_chain
    from drakeft.experiments.robot import RobotConfig
    from drakeft.kinematics import velocity_unidentifiable

    assert velocity_unidentifiable(kinematic_chain(RobotConfig(name="baxter"))) == ()
    chain = kinematic_chain(RobotConfig(name="panda"))
    dut = velocity_unidentifiable(chain)
    assert dut == (
        "panda_joint1.x",
        "panda_joint1.y",
        "panda_joint1.z + panda_joint2.z",
    )
    # The oracle: those columns of W(q) do not depend on q (no velocity sees them).
    rng = np.random.default_rng(0)
    cols = [chain.parameter_names.index(s) for s in dut]
    W = np.array([chain.position_regressor(q)[0] for q in rng.uniform(-3, 3, (5, 7))])
    np.testing.assert_allclose(W[:, :, cols], W[:1, :, cols].repeat(5, 0), atol=1e-12)
    others = [k for k in range(chain.num_parameters) if k not in cols]
    assert np.ptp(W[:, :, others], axis=0).max(axis=0).min() > 1e-3


def _kinematic(tmp_path, capsys, text: str, duration: str = "0.5"):
    config = tmp_path / "kinematic.yaml"
    config.write_text("experiment: kinematic\n" + text)
    out = tmp_path / "out"
    code = cli.main(["run", str(config), "--out", str(out), "--duration", duration])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "Traceback" not in captured.err + captured.out
    return json.loads((out / "metrics.json").read_text()), captured.err


def test_kinematic_default_on_panda_is_the_position_form(tmp_path, capsys):
    m, err = _kinematic(tmp_path, capsys, "robot: panda\n")
    assert m["auto_settings"]["estimator"]["value"] == "position"
    assert "panda_joint1.x" in m["auto_settings"]["estimator"]["reason"]
    assert m["unidentifiable"] == []
    assert len(m["runs"]["run"]["final_abs_error"]) == 17
    lines = [s for s in err.splitlines() if "estimator = position" in s]
    assert len(lines) == 1 and "unset" in lines[0]


def test_kinematic_ft_on_panda_names_what_it_cannot_identify(tmp_path, capsys):
    m, err = _kinematic(tmp_path, capsys, "robot: panda\nestimator: ft\n")
    assert m["auto_settings"] == {}  # set by the user: never overridden
    hidden = ["panda_joint1.x", "panda_joint1.y", "panda_joint1.z + panda_joint2.z"]
    assert m["unidentifiable"] == hidden
    assert len(m["runs"]["run"]["final_abs_error"]) == 17 - 3
    assert all(name in err for name in hidden)


def test_kinematic_default_on_baxter_is_the_papers(tmp_path, capsys):
    m, err = _kinematic(tmp_path, capsys, "robot: baxter\n")
    assert m["auto_settings"]["estimator"]["value"] == "ft"
    assert m["unidentifiable"] == []
    assert m["diagnostics"]["run"]["estimator"] == "ft"
    # the paper's file sets it: nothing chosen
    from drakeft.configs import load_config
    from drakeft.experiments.kinematic.build import kinematic_chain, resolve_estimator

    _, paper = load_config(ROOT / "diagrams/kinematic_estimation.yaml")
    assert paper.estimator == "ft"
    assert resolve_estimator(paper, kinematic_chain(paper.robot))[1] == {}


# ---------------------------------------------------------------- item 1

NOISY_SENSORS = (
    "sensors: {encoder_resolution: 4.7936899621426287e-05, velocity: "
    "savitzky_golay, velocity_window: 0.005, torque_noise_sigma: 0.05}\n"
)
FRICTION_YAML = (
    f"friction: {{viscous: {VISCOUS}, coulomb: {COULOMB}, coulomb_velocity: 0.05}}\n"
)


def _dynamic(tmp_path, text: str):
    from drakeft.configs import load_config

    path = tmp_path / "dynamic.yaml"
    path.write_text("experiment: dynamic\nrobot: {name: baxter}\n" + text)
    return path, load_config(path)[1]


def test_paper_and_ideal_world_resolve_to_the_papers_values():
    from drakeft.configs import load_config
    from drakeft.experiments.dynamic.auto import resolve_auto_settings
    from drakeft.experiments.dynamic.config import DynamicFiniteTime

    _, paper = load_config(ROOT / "diagrams/dynamic_estimation.yaml")
    resolved, auto = resolve_auto_settings(paper)
    assert auto == {}
    assert resolved.estimator == DynamicFiniteTime(
        forgetting=2.0, initial_information=1.0, filter_time_constant=0.01
    )
    unset = DynamicExperimentConfig()
    assert unset.estimator.forgetting is None  # unset is not the paper's value
    resolved, auto = resolve_auto_settings(unset)
    assert auto == {} and resolved.estimator == DynamicFiniteTime(
        forgetting=2.0, initial_information=1.0, filter_time_constant=0.01
    )


def test_noisy_signals_choose_the_unset_fields_only(tmp_path):
    from drakeft.experiments.dynamic.auto import resolve_auto_settings

    _, config = _dynamic(tmp_path, FRICTION_YAML + NOISY_SENSORS)
    resolved, auto = resolve_auto_settings(config)
    assert set(auto) == {
        "estimator.forgetting",
        "estimator.initial_information",
        "estimator.filter_time_constant",
        "estimator.start_time",
    }
    e = resolved.estimator
    # 30-s run, estimated velocity: the start-up transient (the first 5 s) is
    # left out, and the memory is as long as the accumulation, 1 / (T - 5 s)
    assert e.start_time == 5.0
    assert e.forgetting == pytest.approx(1.0 / 25.0)
    _, own = _dynamic(tmp_path, FRICTION_YAML + "sensors: {torque_noise_sigma: 0.05}\n")
    # the robot's velocity: from t = 0, a memory as long as the run, 1 / T
    own_e = resolve_auto_settings(own)[0].estimator
    assert own_e.forgetting == pytest.approx(1 / 30) and own_e.start_time == 0.0
    # a set start_time is kept, and sets the memory
    _, late = _dynamic(
        tmp_path,
        FRICTION_YAML
        + NOISY_SENSORS
        + "estimator: !DynamicFiniteTime {start_time: 10.0}\n",
    )
    resolved_late, auto_late = resolve_auto_settings(late)
    assert "estimator.start_time" not in auto_late
    assert resolved_late.estimator.forgetting == pytest.approx(1.0 / 20.0)
    # a set forgetting is a memory over [0, T]: the accumulation starts at 0
    _, tuned = _dynamic(
        tmp_path,
        FRICTION_YAML
        + NOISY_SENSORS
        + "estimator: !DynamicFiniteTime {forgetting: 0.1}\n",
    )
    assert resolve_auto_settings(tuned)[0].estimator.start_time == 0.0
    assert 0.2 < e.filter_time_constant < 1.0  # 1/omega_rms of the reference
    assert 0 < e.initial_information < 1.0
    # the prior does not depend on the forgetting, only on the start time
    _, fast = _dynamic(
        tmp_path,
        FRICTION_YAML
        + NOISY_SENSORS
        + "estimator: !DynamicFiniteTime {forgetting: 0.5, start_time: 5.0}\n",
    )
    assert resolve_auto_settings(fast)[0].estimator.initial_information == (
        e.initial_information
    )
    assert all(a["reason"] and a["value"] >= 0 for a in auto.values())
    # a field the user sets is never overridden
    _, config = _dynamic(
        tmp_path,
        FRICTION_YAML
        + NOISY_SENSORS
        + "estimator: !DynamicFiniteTime {forgetting: 2.0}\n",
    )
    resolved, auto = resolve_auto_settings(config)
    assert "estimator.forgetting" not in auto
    assert resolved.estimator.forgetting == 2.0
    # exact measurements with friction: the paper's values, reported
    _, config = _dynamic(tmp_path, FRICTION_YAML)
    resolved, auto = resolve_auto_settings(config)
    assert auto["estimator.forgetting"]["value"] == 2.0
    assert resolved.estimator.filter_time_constant == 0.01


def test_the_prior_scales_with_the_effective_noise(tmp_path):
    """eta = lambda_min t_0, t_0 = 50 ms (sigma_tau / 0.2 N m)^2: 100x less
    torque noise is 100x less prior; a velocity estimated from the encoders
    and accumulated through the start-up keeps t_0 >= 50 ms."""
    from drakeft.experiments.dynamic.auto import resolve_auto_settings

    def eta(sensors: str, estimator: str = "") -> float:
        _, config = _dynamic(
            tmp_path, FRICTION_YAML + f"sensors: {sensors}\n" + estimator
        )
        return resolve_auto_settings(config)[0].estimator.initial_information

    fine = "encoder_resolution: 5.99e-06"  # 20 bits
    coarse = "encoder_resolution: 3.835e-04"  # 14 bits
    high = eta(f"{{{fine}, torque_noise_sigma: 0.2}}")
    low = eta(f"{{{fine}, torque_noise_sigma: 0.02}}")
    assert high / low == pytest.approx(100.0, rel=1e-9)
    sg = f"{{{coarse}, torque_noise_sigma: 0.02, velocity: savitzky_golay}}"
    own = eta(f"{{{coarse}, torque_noise_sigma: 0.02}}")
    # accumulated from t = 0, an estimated velocity keeps t_0 >= 50 ms
    from_zero = eta(sg, "estimator: !DynamicFiniteTime {start_time: 0.0}\n")
    assert from_zero == pytest.approx(100.0 * own, rel=1e-9)
    # the default leaves the start-up out (start_time 5 s): the white-noise t_0
    assert eta(sg) == pytest.approx(own, rel=1e-9)


def test_run_prints_and_records_each_chosen_value(tmp_path, capsys):
    path, _ = _dynamic(tmp_path, FRICTION_YAML + NOISY_SENSORS)
    out = tmp_path / "out"
    code = cli.main(["run", str(path), "--out", str(out), "--duration", "0.5"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    lines = [s for s in captured.err.splitlines() if "(unset;" in s]
    assert len(lines) == 4
    assert any(s.startswith("drakeft run: estimator.forgetting = ") for s in lines)
    m = json.loads((out / "metrics.json").read_text())
    assert set(m["auto_settings"]) == {
        "estimator.forgetting",
        "estimator.initial_information",
        "estimator.filter_time_constant",
        "estimator.start_time",
    }
    # 0.5-s run: start at T - T_s = 0.25 s, 1 / 0.25 s = 4 1/s capped at 2
    assert m["auto_settings"]["estimator.start_time"]["value"] == 0.25
    assert m["auto_settings"]["estimator.forgetting"]["value"] == 2.0
    _assert_dynamic_interface(m)


INTERFACE = (
    "final_rel_error",
    "estimator_final_rel_error",
    "batch_ls_settled_rel_error",
    "tracking_rmse_overall",
)


def _assert_dynamic_interface(m: dict, keys=INTERFACE) -> None:
    """Issue 20's interface: the names the checks read, each a finite number."""
    assert isinstance(m["auto_settings"], dict)
    for key in keys:
        assert np.isfinite(m[key]) and m[key] >= 0, key
    for field, chosen in m["auto_settings"].items():
        assert set(chosen) == {"value", "reason"}, field


def test_ideal_world_metrics_have_the_interface_and_nothing_chosen(tmp_path, capsys):
    path, _ = _dynamic(tmp_path, "")
    out = tmp_path / "out"
    code = cli.main(["run", str(path), "--out", str(out), "--duration", "0.5"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "(unset;" not in captured.err
    m = json.loads((out / "metrics.json").read_text())
    assert m["auto_settings"] == {}
    # The paper's fused estimator has no sample ports, so no batch floor (and
    # the paper's metrics.json stays bitwise the same).
    _assert_dynamic_interface(m, INTERFACE[:2] + INTERFACE[3:])
    assert m["batch_ls_rel_error"] is None


@pytest.mark.parametrize(
    ("sensors", "field"),
    [
        # a velocity window shorter than two control periods (0.5 ms each)
        (
            "{velocity: savitzky_golay, velocity_window: 0.0005, "
            "torque_noise_sigma: 0.05}",
            "sensors.velocity_window",
        ),
        # an encoder coarser than the motion along the reference
        (
            "{encoder_resolution: 0.1, torque_noise_sigma: 0.05}",
            "sensors.encoder_resolution",
        ),
    ],
)
def test_a_sensor_set_the_rule_cannot_serve_is_one_line(
    tmp_path, capsys, sensors, field
):
    path = tmp_path / "dynamic.yaml"  # load_config itself refuses it
    path.write_text(
        "experiment: dynamic\nrobot: {name: baxter}\n"
        + FRICTION_YAML
        + f"sensors: {sensors}\n"
    )
    out = tmp_path / "out"
    code = cli.main(["run", str(path), "--out", str(out), "--duration", "0.5"])
    captured = capsys.readouterr()
    assert code == 2
    err = captured.err.strip().splitlines()
    assert len(err) == 1, err
    assert field in err[0] and str(path) in err[0]
    assert "Traceback" not in captured.err + captured.out
    assert not out.exists()


def test_encoder_coarser_than_the_motion_is_one_line(tmp_path, capsys):
    path, _ = _dynamic(
        tmp_path,
        FRICTION_YAML
        + "sensors: {encoder_resolution: 0.1, torque_noise_sigma: 0.05}\n",
    )
    out = tmp_path / "out"
    code = cli.main(["run", str(path), "--out", str(out), "--duration", "0.5"])
    captured = capsys.readouterr()
    assert code == 2
    err = captured.err.strip().splitlines()
    assert len(err) == 1, err
    assert "sensors.encoder_resolution" in err[0] and str(path) in err[0]
    assert "Traceback" not in captured.err + captured.out
    assert not out.exists()


def test_estimator_start_time_leaves_the_first_samples_out():
    """EstimatorSystem(start_time=t_s) accumulates exactly what a system
    started at t = 0 accumulates from samples that begin at t_s: the same
    number of information steps, the same U and B (the oracle is the plain
    estimator stepped by hand on the samples after t_s)."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from drakeft.online.estimators.finite_time import FiniteTimeEstimator
    from drakeft.systems.estimators import EstimatorSystem

    rng = np.random.default_rng(0)
    n, p, h = 2, 3, 0.01
    S = rng.standard_normal((n, p))
    y = rng.standard_normal(n)

    def run(start: float, until: float) -> np.ndarray:
        b = DiagramBuilder()
        est = FiniteTimeEstimator(p, n, forgetting=0.5, initial_information=0.1)
        sys_ = b.AddSystem(EstimatorSystem(est, h, start_time=start))
        s_src = b.AddSystem(ConstantVectorSource(S.ravel()))
        y_src = b.AddSystem(ConstantVectorSource(y))
        b.Connect(s_src.get_output_port(), sys_.get_input_port_regressor())
        b.Connect(y_src.get_output_port(), sys_.get_input_port_torque())
        d = b.Build()
        sim = Simulator(d)
        sim.AdvanceTo(until)
        return sys_.estimator_state(d.GetSubsystemContext(sys_, sim.get_context()))

    late = run(0.3, 0.505)
    oracle = FiniteTimeEstimator(p, n, forgetting=0.5, initial_information=0.1)
    x = oracle.initial_state()
    for _ in range(round((0.5 - 0.3) / h) + 1):  # the updates at 0.3, ..., 0.5
        oracle.step(x, h, S, y)
    np.testing.assert_allclose(late, x, rtol=1e-12, atol=1e-14)
    assert not np.allclose(late, run(0.0, 0.505))  # the first samples did count
    with pytest.raises(ValueError, match="start_time"):
        EstimatorSystem(FiniteTimeEstimator(p, n), h, start_time=-1.0)


@pytest.mark.parametrize(
    ("estimator", "why"),
    [
        ("{start_time: 30.0}", "in [0, duration"),
        ("{start_time: 1.0, regressor: fused}", "fused"),
    ],
)
def test_a_bad_start_time_is_one_line(tmp_path, capsys, estimator, why):
    path, _ = _dynamic(
        tmp_path,
        FRICTION_YAML + NOISY_SENSORS + f"estimator: !DynamicFiniteTime {estimator}\n",
    )
    out = tmp_path / "out"
    code = cli.main(["run", str(path), "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 2, captured.err
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and "estimator.start_time" in err[0] and why in err[0], err
    assert "Traceback" not in captured.err + captured.out


# ------------------------------------------------- the velocity window rule


def _window_choice(bits: int, degree: int = 1):
    from drakeft.excitation import FourierExcitation
    from drakeft.experiments.dynamic.config import excitation_path
    from drakeft.experiments.dynamic.velocity_window import choose_velocity_window

    ex = FourierExcitation.load(excitation_path(DynamicExperimentConfig()))
    r = 2 * np.pi / 2**bits
    return ex, r, choose_velocity_window(ex, 5e-4, r, "savitzky_golay", degree)


def test_the_window_rule_predicts_the_error_of_quantized_positions():
    """The rule's predicted RMS velocity error (noise + bias) against the
    stencil applied to the reference's positions rounded to 14-bit steps (an
    independent oracle: no noise model, no Taylor term), and its window against
    the degree-1 closed form d^7 = (75/8) h sum r^2 / sum E jerk^2."""
    from drakeft.systems.sensors.delayed_velocity import derivative_stencil

    ex, r, choice = _window_choice(14)
    h, m = 5e-4, choice.half_window
    assert choice.window == pytest.approx(2 * m * h)
    t = np.arange(0.0, ex.period, h)
    q, qd, _ = ex.evaluate_batch(t)
    w = derivative_stencil("savitzky_golay", m)
    quantized = np.round(q / r) * r
    est = np.stack(
        [np.convolve(quantized[:, i], w[::-1], "valid") / h for i in range(7)], 1
    )
    err = est - qd[m:-m]
    measured = np.sqrt(np.mean(np.sum(err**2, axis=1)))
    predicted = np.hypot(choice.noise, choice.bias)
    assert measured == pytest.approx(predicted, rel=0.1)
    # the closed form of the Taylor terms, d^2 / 10 jerk and r^2 h / (8 d^3)
    d_star = (75 / 8 * h * 7 * r**2 / choice.jerk**2) ** (1 / 7)
    assert m * h == pytest.approx(d_star, rel=0.15)
    # finer encoders, a shorter window (d ~ r^(2/7)); degree 3: a longer one
    _, _, fine = _window_choice(20)
    assert fine.window < choice.window
    assert fine.window / choice.window == pytest.approx(64 ** (-2 / 7), rel=0.15)
    assert _window_choice(14, degree=3)[2].window > choice.window


def test_an_unset_window_is_chosen_and_a_set_one_kept(tmp_path):
    from drakeft.experiments.dynamic.auto import resolve_auto_settings
    from drakeft.systems.sensors import SensorsConfig

    assert SensorsConfig().velocity_window is None  # unset, not 0.005
    assert SensorsConfig().window() == 0.005  # where no rule chooses it
    assert SensorsConfig(velocity="central").half_window(5e-4) == 5
    SensorsConfig(velocity="savitzky_golay").validate(time_step=5e-4)  # None: ok
    for bad in (0.0, -0.01, True, float("nan")):
        with pytest.raises(ValueError, match="velocity_window must be"):
            SensorsConfig(velocity_window=bad).validate()
    sensors = (
        "sensors: {encoder_resolution: 3.835e-04, velocity: savitzky_golay, "
        "torque_noise_sigma: 0.2%s}\n"
    )
    _, unset = _dynamic(tmp_path, FRICTION_YAML + sensors % "")
    resolved, auto = resolve_auto_settings(unset)
    chosen = auto["sensors.velocity_window"]
    assert chosen["value"] == resolved.sensors.velocity_window
    m = resolved.sensors.half_window(5e-4)  # an even number >= 2 of periods
    assert m >= 1 and chosen["value"] == pytest.approx(2 * m * 5e-4)
    assert 0.02 < chosen["value"] < 0.1 and "quantization noise" in chosen["reason"]
    # a set window, even the old default, is never replaced
    _, set_ = _dynamic(tmp_path, FRICTION_YAML + sensors % ", velocity_window: 0.005")
    resolved, auto = resolve_auto_settings(set_)
    assert "sensors.velocity_window" not in auto
    assert resolved.sensors.velocity_window == 0.005
    # the robot's velocity: no window to choose
    _, own = _dynamic(tmp_path, FRICTION_YAML + "sensors: {torque_noise_sigma: 0.2}\n")
    assert "sensors.velocity_window" not in resolve_auto_settings(own)[1]
