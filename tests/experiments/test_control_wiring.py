"""One control wiring for ``drakeft run`` and ``drakeft drive`` (issue 19, D7):
drakeft.experiments.dynamic.wiring builds the controller, the feedforward and
the estimator chain of both diagrams, so the drive's diagram holds exactly the
blocks of make_dynamic_diagram's, minus the plant side, with the same
parameters and the same connections between them."""

from __future__ import annotations

import pytest

pytest.importorskip("drake")

from drakeft.configs import load_config  # noqa: E402

#: A drivable Panda config with friction and armature: the feedforward, the
#: joint-term estimator model and the target selection are wired too.
CONFIG = """\
robot:
  name: panda
controller: !AdaptiveFiniteTime
  compensate_joint_terms: true
estimator: !DynamicFiniteTime
  regressor: filtered
  filter_time_constant: 0.02
friction:
  viscous: [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]
armature: [0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.05]
duration: 1.0
time_step: 0.001
"""

#: The blocks the shared wiring adds (make_dynamic_diagram adds the rest).
CONTROL_BLOCKS = {
    "controller",
    "joint_term_feedforward",
    "command",
    "dynamic_regressor",
    "estimator",
    "target_selection",
}


def _blocks(diagram) -> dict:
    return {s.get_name(): s for s in diagram.GetSystems()}


def _edges(diagram, names) -> set:
    """(source block, port name) -> (sink block, port name) among ``names``."""
    out = set()
    for (sink, i), (source, j) in diagram.connection_map().items():
        if sink.get_name() in names and source.get_name() in names:
            out.add(
                (
                    source.get_name(),
                    source.get_output_port(j).get_name(),
                    sink.get_name(),
                    sink.get_input_port(i).get_name(),
                )
            )
    return out


@pytest.fixture(scope="module")
def config(tmp_path_factory):
    path = tmp_path_factory.mktemp("wiring") / "panda.yaml"
    path.write_text(CONFIG)
    return load_config(path)[1]


def test_drive_and_run_share_the_control_blocks(config):
    from drakeft.drive.diagram import build_drive_diagram
    from drakeft.experiments.dynamic.build import make_dynamic_diagram

    run_diagram, parts = make_dynamic_diagram(config)
    dut = build_drive_diagram(config)
    run_blocks, drive_blocks = _blocks(run_diagram), _blocks(dut.diagram)
    assert CONTROL_BLOCKS <= set(run_blocks), sorted(run_blocks)
    assert CONTROL_BLOCKS <= set(drive_blocks), sorted(drive_blocks)
    for name in CONTROL_BLOCKS:
        assert type(run_blocks[name]) is type(drive_blocks[name]), name
    # The same connections between them, and the same truth and gains.
    assert _edges(run_diagram, CONTROL_BLOCKS) == _edges(dut.diagram, CONTROL_BLOCKS)
    assert (dut.phi_r == parts.phi_r).all()
    # The gains: the run's rule, derated for the driver's loop delay (issue 22,
    # drakeft.drive.gains).
    import numpy as np

    from drakeft.drive.gains import DESIGN_DELAY_PERIODS, delay_limit

    ratio = delay_limit(DESIGN_DELAY_PERIODS) / delay_limit(0)
    np.testing.assert_allclose(dut.gains.K1, ratio * parts.gains.K1, rtol=1e-12)
    np.testing.assert_allclose(dut.gains.K2, ratio * parts.gains.K2, rtol=1e-12)
    # The drive's estimate and the run's are the same port's value.
    assert dut.diagram.GetOutputPort("estimate").size() == parts.phi_r.size


def test_information_reader_without_information_is_a_drive_error(config):
    """The shared wiring's InformationError is the drive's DriveError (exit 2),
    with the drive's message; drakeft run raises it with its own."""
    import dataclasses

    from drakeft.drive.diagram import build_drive_diagram
    from drakeft.drive.drivable import DriveError
    from drakeft.experiments.dynamic.build import make_dynamic_diagram
    from drakeft.experiments.dynamic.config import Na2015
    from drakeft.experiments.dynamic.estimators import OnlineEstimator
    from drakeft.experiments.dynamic.wiring import InformationError

    # Na2015 reads the information matrix: an estimator without one (RLS) is
    # refused, by the drive as by drakeft run.
    bad = dataclasses.replace(
        config, controller=Na2015(), estimator=OnlineEstimator(kind="rls")
    )
    with pytest.raises(DriveError, match="information matrix"):
        build_drive_diagram(bad)
    with pytest.raises(InformationError, match="information matrix"):
        make_dynamic_diagram(bad)
    # With joint terms the information has their columns, and Na2015 runs on
    # the estimator model's [Phi_r; theta_f] (issue 20, item 3): it is wired.
    good = dataclasses.replace(config, controller=Na2015())
    law = make_dynamic_diagram(good)[1].controller.law
    assert law.joint_terms is not None and law.joint_terms.parameter_names
