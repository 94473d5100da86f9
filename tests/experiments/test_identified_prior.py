"""Issue 21, item 4: the identified model as the controller's prior.

A synthetic log (drakeft.identification.synthetic) of a true Panda whose link
inertias differ from the URDF's (SyntheticConfig.perturbation = 0.1: every
link's mass distribution moved by a random affine map of size 0.1 and its mass
rescaled by up to 10 %; 8.4 % relative change of the standard parameters) is
identified by ``drakeft identify``; then the TRUE arm (a URDF of the synthetic
truth) is run for 2 s under Slotine-Li adaptive control from (a) the nominal
URDF prior (``prior: panda``) and (b) the identified prior
(``prior: ident/identified_robot.yaml``). The identified prior tracks better
over the first 2 s. The synthetic arm has no joint friction or armature here:
the controller's parameters are the inertial ones, and with the synthetic
friction in the plant (uncompensated by both runs) the friction dominates the
2-s tracking error (the figures with friction are in the prior helper's report).
"""

import numpy as np
import pytest
import yaml

from drakeft.cli import main
from drakeft.configs import load_config
from drakeft.experiments.dynamic import (
    DynamicExperimentConfig,
    excitation_path,
    run_dynamic_experiment,
)
from drakeft.identification import IdentificationModel
from drakeft.identification.synthetic import SyntheticConfig, simulate_log
from drakeft.identification.urdf import write_identified_urdf
from drakeft.logs import write_npz
from drakeft.schema import ConfigError

ROBOT = "panda"
NO_JOINT_TERMS = dict(viscous=(0.0, 0.0), coulomb=(0.0, 0.0), armature=(0.0, 0.0))


@pytest.fixture(scope="module")
def arms(tmp_path_factory):
    """(folder, relative inertial difference of the true arm): true.urdf and
    true.yaml (the true arm as a robot), ident/ (drakeft identify's output)."""
    root = tmp_path_factory.mktemp("prior")
    model = IdentificationModel(ROBOT)
    synthetic = simulate_log(
        ROBOT, SyntheticConfig(duration=6.0, **NO_JOINT_TERMS), model=model
    )
    write_identified_urdf(model, synthetic.theta, root / "true.urdf")
    config = model.robot.config
    true = dict(
        name="panda_true",
        urdf="true.urdf",
        base=config.base,
        end_effector=config.end_effector,
        lock={k: float(v) for k, v in config.lock.items()},
        ready=[float(x) for x in config.ready],
    )
    (root / "true.yaml").write_text(yaml.safe_dump(true))
    write_npz(synthetic.log, root / "log.npz")
    args = ["identify", root / "log.npz", "--robot", ROBOT, "--out", root / "ident"]
    assert main([str(a) for a in [*args, "--method", "physical"]]) == 0
    phi = model.split(synthetic.theta)["phi"].ravel()
    nominal = model.robot.phi
    return root, float(np.linalg.norm(phi - nominal) / np.linalg.norm(nominal))


def _run(root, prior):
    """The 2-s tracking RMSE (rad, all joints) of the true arm from ``prior``."""
    excitation = excitation_path(DynamicExperimentConfig(robot=ROBOT))
    path = root / f"run_{len(prior)}.yaml"
    path.write_text(
        "robot: true.yaml\ncontroller: slotine_li\nduration: 2.0\n"
        f"excitation_file: {excitation}\nprior: {prior!r}\n"
    )
    _, config = load_config(path)
    result = run_dynamic_experiment(config)
    return float(np.sqrt(np.mean((result.q - result.q_d) ** 2))), config


def test_identified_prior_tracks_the_true_arm_better_than_the_urdf(arms):
    root, difference = arms
    assert 0.05 < difference < 0.15  # the true arm is ~10 % off the URDF
    nominal, _ = _run(root, ROBOT)
    identified, config = _run(root, "ident/identified_robot.yaml")
    assert config.prior == str((root / "ident/identified_robot.yaml").resolve())
    assert config.robot.name == "panda_true"  # the plant stays the true arm
    print(f"2-s tracking RMSE: nominal URDF prior {nominal:.4g} rad, "
          f"identified prior {identified:.4g} rad")  # fmt: skip
    assert identified < 0.5 * nominal


def test_prior_is_the_controllers_initial_estimate(arms):
    """Phi_hat(0) is the prior robot's parameters in the controller's base."""
    from drakeft.experiments.dynamic.build import make_dynamic_diagram
    from drakeft.robots import load_robot, robot_config

    root, _ = arms
    prior = str(root / "ident/identified_robot.yaml")
    config = DynamicExperimentConfig(
        robot=robot_config(root / "true.yaml"),
        controller="slotine_li",
        excitation_file=str(excitation_path(DynamicExperimentConfig(robot=ROBOT))),
        prior=prior,
    )
    diagram, parts = make_dynamic_diagram(config)
    context = diagram.CreateDefaultContext()
    phi0 = parts.parameter_log.get_input_port().Eval(
        parts.parameter_log.GetMyContextFromRoot(context)
    )
    expected = parts.base.project(load_robot(prior).phi)
    np.testing.assert_allclose(phi0, expected, rtol=1e-12, atol=1e-12)
    # Without a prior the estimate starts at 0 (the paper).
    config.prior = ""
    diagram, parts = make_dynamic_diagram(config)
    context = diagram.CreateDefaultContext()
    phi0 = parts.parameter_log.get_input_port().Eval(
        parts.parameter_log.GetMyContextFromRoot(context)
    )
    assert not np.any(phi0)


@pytest.mark.parametrize(
    "prior, message",
    [
        ("baxter", "prior: expected a robot with the run's joints"),
        ("missing.yaml", "does not exist"),
    ],
)
def test_bad_prior_is_one_line(arms, prior, message):
    root, _ = arms
    path = root / "bad.yaml"
    excitation = excitation_path(DynamicExperimentConfig(robot=ROBOT))
    path.write_text(
        f"robot: true.yaml\ncontroller: slotine_li\nprior: {prior}\n"
        f"excitation_file: {excitation}\n"
    )
    with pytest.raises(ConfigError) as err:
        load_config(path)
    assert message in str(err.value)
    assert len(str(err.value).splitlines()) == 1


def test_nominal_inertia_prior_needs_a_prior():
    from drakeft.experiments.dynamic import AdaptiveFiniteTime
    from drakeft.experiments.dynamic.validation import validate

    config = DynamicExperimentConfig(
        robot=ROBOT,
        controller=AdaptiveFiniteTime(
            discretization="sample_rate_aware", nominal_inertia="prior"
        ),
    )
    with pytest.raises(ValueError, match="controller.nominal_inertia"):
        validate(config)
    config.prior = ROBOT
    validate(config)
