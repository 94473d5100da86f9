"""The prior's friction and armature are the controllers' initial joint-term
estimate (issue 20, item 3 with ``prior:``), and the estimator starts from the
same prior.

The prior is a robot YAML of the run's arm (Panda) that keeps its URDF joint
damping (0.003 N m s/rad, the viscous friction) and gives a Coulomb friction,
as an identified_robot.yaml does. The oracle of the expected Phi_e(0) is the
estimator model's own BaseParameters.project of [phi_p; f_v; f_c], built here
from the prior robot's fields, not from the code under test.
"""

import dataclasses

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drakeft.experiments.dynamic import DynamicExperimentConfig
from drakeft.experiments.dynamic.build import make_dynamic_diagram
from drakeft.experiments.dynamic.config import (
    AdaptiveFiniteTime,
    Composite,
    DynamicFiniteTime,
    FrictionConfig,
    Na2015,
)
from drakeft.experiments.dynamic.prior_estimate import PriorFiniteTimeEstimator
from drakeft.online.estimators import FiniteTimeEstimator
from drakeft.robots import load_robot, robot_config

COULOMB_PRIOR = [0.4, 0.3, 0.2, 0.2, 0.1, 0.1, 0.05]
FRICTION = FrictionConfig(viscous=[0.5] * 7, coulomb=[0.3] * 7, coulomb_velocity=0.05)


@pytest.fixture(scope="module")
def prior(tmp_path_factory):
    path = tmp_path_factory.mktemp("jt_prior") / "prior.yaml"
    path.write_text(
        f"name: panda\njoint_damping: keep\ncoulomb_friction: {COULOMB_PRIOR}\n"
    )
    return str(path)


def _config(prior, controller, **kwargs):
    return DynamicExperimentConfig(
        robot="panda",
        controller=controller,
        friction=FRICTION,
        duration=0.1,
        prior=prior,
        **kwargs,
    )


def _expected(prior, parts):
    """[phi_p; f_v; f_c] of the prior robot in the estimator model's base."""
    model = load_robot(robot_config(prior))
    terms = parts.joint_terms
    assert terms.model.joint_model.terms == ("viscous", "coulomb")
    fv = np.asarray(model.joint_damping, float)
    assert np.all(fv == 0.003)  # the Panda URDF's damping, kept
    full = np.concatenate([model.phi, fv, COULOMB_PRIOR])
    return terms.base.project(full), terms


def _port(diagram, context, system, port):
    return port.Eval(system.GetMyContextFromRoot(context)).copy()


def _joint_term_entries(terms):
    n = terms.model.num_joints
    return np.flatnonzero(np.asarray(terms.base.column_indices) >= 10 * n)


@pytest.mark.parametrize("kind", ["composite", "na2015"])
def test_a_law_on_the_joint_terms_starts_from_the_priors_friction(prior, kind):
    controller = Composite() if kind == "composite" else Na2015()
    diagram, parts = make_dynamic_diagram(_config(prior, controller))
    context = diagram.CreateDefaultContext()
    expected, terms = _expected(prior, parts)
    ctrl = parts.controller
    full = _port(diagram, context, ctrl, ctrl.get_output_port_full_parameters())
    np.testing.assert_allclose(full, expected, rtol=1e-12, atol=1e-12)
    friction = _joint_term_entries(terms)
    assert friction.size == 14 and np.all(full[friction] > 0)
    est = parts.estimator
    phi_est = _port(diagram, context, est, est.get_output_port_estimated_parameters())
    if kind == "composite":  # the estimator beside it starts from the same prior
        np.testing.assert_allclose(phi_est, expected, rtol=1e-12, atol=1e-12)
    else:  # Na2015 reads U_c, B_c: they stay the data's (B_c = U_c Phi)
        assert not np.any(phi_est)
        assert not np.any(est.get_output_port_information_vector().Eval(
            est.GetMyContextFromRoot(context)))  # fmt: skip
    # Without a prior: zero friction, as before.
    diagram, parts = make_dynamic_diagram(
        dataclasses.replace(_config(prior, controller), prior="")
    )
    context = diagram.CreateDefaultContext()
    ctrl = parts.controller
    full = _port(diagram, context, ctrl, ctrl.get_output_port_full_parameters())
    assert not np.any(full)


def test_the_ft_feedforward_reads_the_estimators_prior(prior):
    """The FT controller's joint terms are the estimator's estimate: it
    starts at the prior, and the controller's own Phi_hat(0) is its selection."""
    diagram, parts = make_dynamic_diagram(_config(prior, AdaptiveFiniteTime()))
    context = diagram.CreateDefaultContext()
    expected, terms = _expected(prior, parts)
    ff = parts.feedforward
    assert ff is not None
    fed = _port(diagram, context, ff, ff.get_input_port_estimator())
    np.testing.assert_allclose(fed, expected, rtol=1e-12, atol=1e-12)
    assert np.all(fed[_joint_term_entries(terms)] > 0)
    ctrl = parts.controller
    phi0 = _port(diagram, context, ctrl, ctrl.get_output_port_estimated_parameters())
    np.testing.assert_allclose(phi0, terms.selection @ expected, rtol=1e-12)
    # the first control step's feedforward torque is the prior's friction at
    # the reference: f_v qdot_r + f_c tanh(qdot_r / v_s) (+ no armature)
    ff_context = ff.GetMyContextFromRoot(context)
    x = ff.get_input_port_estimated_state().Eval(ff_context).copy()
    xd = ff.get_input_port_desired_state().Eval(ff_context).copy()
    n = 7
    v_r = xd[n:] - 5.0 * (x[:n] - xd[:n])  # qdot_r = qdot_d - lambda e
    fv = np.full(n, 0.003)
    oracle = fv * v_r + np.asarray(COULOMB_PRIOR) * np.tanh(v_r / 0.05)
    assert np.max(np.abs(oracle)) > 0.05
    simulator = Simulator(diagram, context)
    simulator.AdvanceTo(1e-5)  # the update at t = 0, on the inputs above
    tau = ff.get_output_port_actuation().Eval(ff_context)
    np.testing.assert_allclose(tau, oracle, rtol=1e-9, atol=1e-12)


def test_prior_finite_time_estimator_is_the_regularized_least_squares():
    """Against the closed form (e^{-delta t} eta I + U)^-1 (B + e^{-delta t}
    eta Phi_0) of the forgotten least squares with the prior at Phi_0."""
    rng = np.random.default_rng(3)
    p, n, h, delta, eta = 6, 2, 0.01, 2.0, 0.5
    phi0 = rng.normal(size=p)
    est = PriorFiniteTimeEstimator(
        p, n, forgetting=delta, initial_information=eta, initial_estimate=phi0
    )
    plain = FiniteTimeEstimator(p, n, forgetting=delta, initial_information=eta)
    state, plain_state = est.initial_state(), plain.initial_state()
    np.testing.assert_array_equal(est.estimate(state), phi0)
    U, B = np.zeros((p, p)), np.zeros(p)
    for k in range(1, 8):  # fewer samples than parameters: the prior matters
        S = rng.normal(size=(n, p))
        y = rng.normal(size=n)
        est.step(state, h, S, y)
        plain.step(plain_state, h, S, y)
        d = np.exp(-delta * h)
        U, B = d * U + h * S.T @ S, d * B + h * S.T @ y
        c = np.exp(-delta * h * k) * eta
        oracle = np.linalg.solve(c * np.eye(p) + U, B + c * phi0)
        np.testing.assert_allclose(est.estimate(state), oracle, rtol=1e-9)
    assert np.linalg.norm(plain.estimate(plain_state) - oracle) > 1e-3


def test_a_prior_with_the_fused_regressor_says_it_runs_split(prior, capsys):
    """The fused kernel cannot start from a prior: the same acceleration-form
    update runs in split blocks, and the run says so (the regressor the user
    set, or the unset default, is not silently replaced)."""
    for regressor in ("", "fused"):
        config = DynamicExperimentConfig(
            robot="panda",
            duration=0.1,
            prior=prior,
            estimator=DynamicFiniteTime(regressor=regressor),
        )
        diagram, parts = make_dynamic_diagram(config)
        err = capsys.readouterr().err
        assert "estimator.regressor = 'fused' runs as the same acceleration-form" in err
        estimator = diagram.GetSubsystemByName("estimator")
        assert isinstance(estimator.estimator, PriorFiniteTimeEstimator)
