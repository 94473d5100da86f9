"""drakeft.drive.gains: the delay margin behind the drive's default gains, and
the rule that a gain the config sets is never overridden."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("drake")

from drive_loops import PANDA_CONFIG, load_text  # noqa: E402


@pytest.mark.parametrize("d", [0, 1, 2, 3, 6])
def test_delay_limit_is_the_stability_boundary_of_the_delayed_loop(d):
    """e_k+1 = e_k - a e_k-d: the roots of z^(d+1) - z^d + a leave the unit
    disc exactly at a = L(d) (an independent oracle: numpy's roots)."""
    from drakeft.drive.gains import delay_limit

    def radius(a):
        return (
            np.abs(np.roots([1.0, -1.0] + [0.0] * (d - 1) + [a])).max()
            if d
            else (abs(1.0 - a))
        )

    L = delay_limit(d)
    assert radius(0.999 * L) < 1.0 < radius(1.001 * L)
    assert delay_limit(0) == pytest.approx(2.0) and delay_limit(1) == pytest.approx(1)


def test_delayed_radius_reduces_to_the_undelayed_loop(tmp_path):
    """With d = 0 the delayed loop is drakeft.stability's sampled loop (*)."""
    from drakeft import stability
    from drakeft.drive.gains import delayed_spectral_radius
    from drakeft.experiments.dynamic.gains import robot_of

    robot = robot_of(load_text(tmp_path, PANDA_CONFIG, "p.yaml"))
    model = robot.model
    g = stability.default_gains(model, 1e-3)
    rng = np.random.default_rng(0)
    Q = model.q_ready + 0.2 * rng.standard_normal((3, 7))
    V = rng.standard_normal((3, 7))
    A = rng.standard_normal((3, 7))
    for gamma in (0.5, 50.0):
        gains = stability.ControlGains(g.K1, g.K2, gamma, g.boundary_layer)
        want = stability.closed_loop_spectral_radius(
            model, model.regressor, model.base, gains, 1e-3, Q, V, A
        )
        got = delayed_spectral_radius(
            model, stability.loop_damping(gains), gamma, 1e-3, Q, V, A, 0
        )
        assert got == pytest.approx(want, rel=1e-9)


def test_drive_rule_derates_the_damping_and_keeps_the_configs_gains(tmp_path):
    from drakeft.drive.diagram import build_drive_diagram
    from drakeft.drive.gains import DESIGN_DELAY_PERIODS, delay_limit
    from drakeft.experiments.dynamic.gains import resolve_gains, robot_of

    config = load_text(tmp_path, PANDA_CONFIG, "p.yaml")
    built = build_drive_diagram(config)
    run = resolve_gains(config, robot_of(config))
    assert built.gains.source == "drive-rule" and run.source == "rule"
    ratio = delay_limit(DESIGN_DELAY_PERIODS) / delay_limit(0)
    np.testing.assert_allclose(built.gains.K1, ratio * run.K1, rtol=1e-9)
    assert 0 < built.gains.adaptation_gain <= run.adaptation_gain
    assert "loop delay of 2 periods" in built.gains.note
    # A gain the user sets is the one used (with the rest as drakeft run's).
    mine = PANDA_CONFIG.replace(
        "controller: !AdaptiveFiniteTime {}",
        "K1: [5, 5, 5, 5, 1, 1, 0.1]\ncontroller: !AdaptiveFiniteTime\n"
        "  K2: [0.4, 0.4, 0.4, 0.4, 0.08, 0.08, 0.008]\n  adaptation_gain: 3.0",
    )
    built = build_drive_diagram(load_text(tmp_path, mine, "mine.yaml"))
    assert built.gains.source == "config"
    np.testing.assert_array_equal(built.gains.K1, [5, 5, 5, 5, 1, 1, 0.1])
    assert built.gains.adaptation_gain == 3.0


def test_an_identified_panda_is_driven_by_the_panda_protocol():
    """drakeft identify's identified_robot.yaml is named panda_identified: the
    workflow's last step drives it on the Panda protocol."""
    from drakeft.drive.protocol import PandaProtocol, protocol_for_robot

    assert isinstance(protocol_for_robot("panda_identified"), PandaProtocol)
    with pytest.raises(KeyError, match="drivable: iiwa, panda"):
        protocol_for_robot("pandas")
