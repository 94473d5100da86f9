"""``controller: !NaturalAdaptive`` of ``experiment: dynamic`` (issue 23 item 2):
the registry entry, the shipped configs, the metrics, the Lyapunov function of
a noise-free closed loop and bad input (one line, exit 2).

Oracles: MultibodyPlant.CalcMassMatrix and the plant's own link inertias for
V = s^T M s / 2 + gamma sum d(P || P_hat); the base-parameter map of the other
controllers (BaseParameters.project) for final_rel_error.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drakeft.cli import main
from drakeft.configs import load_config
from drakeft.experiments.dynamic import run_dynamic_experiment
from drakeft.experiments.dynamic.build import make_dynamic_diagram
from drakeft.experiments.dynamic.config import (
    DynamicExperimentConfig,
    NaturalAdaptive,
    repo_root,
)
from drakeft.experiments.dynamic.estimators import DynamicFiniteTime, NoEstimator
from drakeft.experiments.dynamic.gains import robot_of
from drakeft.experiments.registry import controller_entry
from drakeft.online import natural as nt
from drakeft.systems.controllers.natural import NaturalAdaptiveController


@pytest.mark.parametrize("name", ["natural_baxter.yaml", "natural_panda.yaml"])
def test_shipped_configs_load_and_register(name):
    _, config = load_config(repo_root() / "diagrams" / name)
    assert isinstance(config.controller, NaturalAdaptive)
    assert config.controller.step == "exponential"
    assert isinstance(config.estimator, NoEstimator)
    entry = controller_entry(config.controller)
    assert entry.reads is None and entry.wire is None


def test_run_beside_an_estimator_keeps_the_metrics_interface():
    config = DynamicExperimentConfig(
        robot="panda",
        controller=NaturalAdaptive(),
        estimator=DynamicFiniteTime(),
        duration=0.2,
        time_step=5e-4,
    )
    result = run_dynamic_experiment(config)
    m = result.metrics
    assert m["physically_consistent_every_step"] is True
    assert m["min_pseudo_inertia_eigenvalue"] > 0
    assert m["natural_initial_guess"].startswith("default (no prior)")
    assert m["tracking_rmse_overall"] < 0.01
    # final_rel_error: the base parameters of the 10 N physical estimate
    # (the other controllers' model reduction), against the run's own truth.
    base = robot_of(config).base
    assert result.phi_hat.shape[1] == base.num_base
    assert m["final_rel_error"] == pytest.approx(
        np.linalg.norm(result.phi_hat[-1] - result.phi_r) / np.linalg.norm(result.phi_r)
    )
    guess = base.project(nt.sphere_guess(7, 1.0, 0.1))
    np.testing.assert_allclose(result.phi_hat[0], guess, rtol=1e-12, atol=1e-15)
    assert "estimator_final_rel_error" in m  # the estimator ran beside it


def test_prior_is_the_initial_guess():
    config = DynamicExperimentConfig(
        robot="panda",
        controller=NaturalAdaptive(),
        estimator=NoEstimator(),
        prior="panda",
    )
    diagram, parts = make_dynamic_diagram(config)
    ctl = parts.controller
    assert isinstance(ctl, NaturalAdaptiveController)
    cc = ctl.GetMyContextFromRoot(diagram.CreateDefaultContext())
    np.testing.assert_allclose(
        ctl.get_output_port_standard_parameters().Eval(cc), parts.phi, rtol=1e-12
    )
    assert ctl.initial_guess == "prior"


def test_noise_free_closed_loop_lyapunov_and_dissipated_energy():
    """V(t_k) is non-increasing and V_k + W_k stays at V_0 (the continuous
    law's identity) to the zero-order hold's error, on the Panda following
    its excitation (0.3 s, checked every 20 ms)."""
    gamma = 0.005
    config = DynamicExperimentConfig(
        robot="panda",
        controller=NaturalAdaptive(adaptation_gain=gamma),
        estimator=NoEstimator(),
        duration=0.3,
        time_step=5e-4,
    )
    V, W, metrics = _lyapunov_trace(config, gamma)
    assert np.all(np.diff(V) <= 1e-9 * V[0])
    assert V[-1] < V[0] and W[-1] > 0
    assert np.max(np.abs(V + W - V[0])) < 1e-3 * V[0]
    assert metrics["physically_consistent_every_step"] is True


@pytest.mark.parametrize(
    "controller, message",
    [
        ("!NaturalAdaptive {adaptation_gain: 0.0}", "controller.adaptation_gain"),
        ("!NaturalAdaptive {adaptation_gain: -1.0}", "controller.adaptation_gain"),
        ("!NaturalAdaptive {step: euler}", "controller.step"),
        ("!NaturalAdaptive {initial_mass: 0.0}", "controller.initial_mass"),
        ("!NaturalAdaptive {initial_radius: -0.1}", "controller.initial_radius"),
    ],
)
def test_bad_input_is_one_line_exit_2(tmp_path, capsys, controller, message):
    path = tmp_path / "bad.yaml"
    path.write_text(
        f"experiment: dynamic\nrobot: panda\ncontroller: {controller}\n"
        "estimator: none\nduration: 0.01\n"
    )
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err
    assert len(err.splitlines()) == 1
    assert "Traceback" not in err


def test_inconsistent_prior_is_one_line_exit_2(tmp_path, capsys):
    """A prior whose link breaks the triangle inequality (the run's joints)."""
    from drakeft.robots import load_robot

    cfg = load_robot("panda").config
    urdf = open(cfg.urdf).read()
    good = 'iyy="0.036155" iyz="-0.012805" izz="0.01083"'
    assert good in urdf
    (tmp_path / "bad.urdf").write_text(
        urdf.replace(good, 'iyy="0.036155" iyz="-0.012805" izz="0.1"')
    )
    (tmp_path / "bad_robot.yaml").write_text(
        json.dumps(
            dict(
                name="panda_bad",
                urdf=str(tmp_path / "bad.urdf"),
                base=cfg.base,
                end_effector=cfg.end_effector,
                lock={k: float(v) for k, v in cfg.lock.items()},
            )
        )
    )
    path = tmp_path / "run.yaml"
    path.write_text(
        "experiment: dynamic\nrobot: panda\ncontroller: !NaturalAdaptive {}\n"
        "estimator: none\nprior: bad_robot.yaml\nduration: 0.01\n"
    )
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "panda_link3" in err and "triangle inequality" in err
    assert len(err.splitlines()) == 1


# ---- joint terms (friction, armature) -------------------------------------------

_FRICTION = dict(
    viscous=[1.0, 1.0, 0.5, 0.5, 0.2, 0.2, 0.05],
    coulomb=[0.5, 0.5, 0.3, 0.3, 0.1, 0.1, 0.05],
)
_ARMATURE = [0.05, 0.05, 0.02, 0.02, 0.005, 0.005, 0.005]


def _friction_config(duration, **kw):
    from drakeft.experiments.dynamic.signals import FrictionConfig

    return DynamicExperimentConfig(
        robot="panda",
        controller=NaturalAdaptive(),
        estimator=NoEstimator(),
        duration=duration,
        time_step=5e-4,
        friction=FrictionConfig(**_FRICTION),
        **kw,
    )


def test_friction_is_compensated_and_tracks_better_than_without(monkeypatch):
    """Panda with viscous and Coulomb friction in the plant, 1 s: the natural
    controller with its adapted joint terms tracks better than the same
    controller without them (the joint-term builder replaced by "none"), and
    every joint-term estimate stayed > 0."""
    from drakeft.experiments.dynamic import blocks

    m = run_dynamic_experiment(_friction_config(1.0)).metrics
    assert m["physically_consistent_every_step"] is True
    assert m["natural_min_joint_term"] > 0
    joints = robot_of(_friction_config(1.0)).model.regressor.joint_names
    names = {f"{p}({j})" for p in ("fv", "fc") for j in joints}
    assert set(m["natural_joint_terms"]) == names
    monkeypatch.setattr(blocks, "_natural_joint_terms", lambda c, ctx: {})
    bare = run_dynamic_experiment(_friction_config(1.0)).metrics
    assert "natural_joint_terms" not in bare
    assert m["tracking_rmse_overall"] < 0.7 * bare["tracking_rmse_overall"]


def test_lyapunov_with_friction_and_armature_is_non_increasing():
    """Noise-free, friction and armature in the plant and adapted (0.3 s):
    V = s^T (M + I_a) s / 2 + gamma sum d(P || P_hat) + gamma_f sum d(theta ||
    theta_hat) is non-increasing and V_k + W_k <= V_0 (the friction's own
    dissipation only adds to W)."""
    gamma = 0.005
    config = _friction_config(0.3, armature=_ARMATURE)
    theta = np.concatenate([_FRICTION["viscous"], _FRICTION["coulomb"], _ARMATURE])
    V, W, metrics = _lyapunov_trace(config, gamma, armature=_ARMATURE, theta=theta)
    assert np.all(np.diff(V) <= 1e-9 * V[0])
    assert V[-1] < V[0] and W[-1] > 0
    assert np.all(V + W <= V[0] * (1 + 1e-3))
    assert metrics["natural_min_joint_term"] > 0


@pytest.mark.parametrize(
    "name, terms",
    [
        ("natural_real_signals_baxter.yaml", ("viscous", "coulomb")),
        ("natural_real_signals_panda.yaml", ("viscous", "coulomb")),
        ("natural_friction_baxter.yaml", ("viscous", "coulomb", "armature")),
    ],
)
def test_shipped_friction_configs_build_the_joint_terms(name, terms, capsys):
    """The shipped configs with friction give the controller those joint
    terms, with the documented defaults (printed): gamma_f = gamma and
    theta_hat(0) = 0.1, 0.1, 0.01."""
    _, config = load_config(repo_root() / "diagrams" / name)
    _, parts = make_dynamic_diagram(config)
    jt = parts.controller.numerics.joint_terms
    assert jt.terms == terms
    np.testing.assert_array_equal(jt.gamma, config.controller.adaptation_gain)
    guess = {"viscous": 0.1, "coulomb": 0.1, "armature": 0.01}
    np.testing.assert_array_equal(
        jt.initial_estimate, np.repeat([guess[t] for t in terms], 7)
    )
    assert "controller joint terms = " + ", ".join(terms) in capsys.readouterr().err


def _lyapunov_trace(config, gamma, armature=None, theta=None):
    """(V, W) every 20 ms of a run of ``config`` from the reference's start:
    V the natural law's Lyapunov function with the true pseudo-inertias and
    MultibodyPlant's mass matrix (plus ``armature``), plus with ``theta`` (the
    plant's joint terms) the joint terms' divergence; W the dissipated energy;
    and the controller's run metrics at the end."""
    from drakeft.online.natural_joint_terms import NaturalJointTerms

    diagram, parts = make_dynamic_diagram(config)
    sim = Simulator(diagram)
    root = sim.get_mutable_context()
    q0, v0, _ = parts.excitation.evaluate(0.0)
    pc = parts.plant.GetMyMutableContextFromRoot(root)
    parts.plant.SetPositions(pc, parts.instance, q0)
    parts.plant.SetVelocities(pc, parts.instance, v0)
    ctl = parts.controller
    if theta is not None:
        jt = ctl.numerics.joint_terms
        assert jt.terms == ("viscous", "coulomb", "armature")
    num = parts.numerics_plant
    nc = num.CreateDefaultContext()
    P_true = nt.pseudo_inertia(np.asarray(parts.phi).reshape(-1, 10))
    V, W = [], []
    for t in np.arange(0.0, 0.3 + 1e-9, 0.02):
        sim.AdvanceTo(t)
        q = parts.plant.GetPositions(pc, parts.instance)
        v = parts.plant.GetVelocities(pc, parts.instance)
        q_d, v_d, _ = parts.excitation.evaluate(t)
        s = v - v_d + config.lambda_ * (q - q_d)
        num.SetPositions(nc, q)
        cc = ctl.GetMyContextFromRoot(root)
        M = num.CalcMassMatrix(nc)
        if armature is not None:
            M = M + np.diag(armature)
        value = nt.natural_lyapunov(s, M, P_true, ctl.pseudo_inertias(cc), gamma)
        if theta is not None:
            theta_hat = ctl.get_output_port_joint_term_estimates().Eval(cc)
            value += float(jt.gamma @ NaturalJointTerms.divergence(theta, theta_hat))
        V.append(value)
        W.append(ctl.get_output_port_natural_status().Eval(cc)[0])
    return np.array(V), np.array(W), ctl.run_metrics(cc)
