"""The drive's fused path (drakeft.drive.fused) against its diagram path: on
the same memq:// loop the command stream (the published lcmt_panda_command
bytes, tau_cmd) and the logged estimates are bitwise equal; a config the
fused path does not cover runs the diagram and says so."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("drake")

from drive_loops import (  # noqa: E402
    PANDA_CONFIG,
    load_text,
    make_loop,
    start_loop,
    step_loop,
)
from pydrake.lcm import DrakeLcm  # noqa: E402


def _run(config, path: str, seconds: float, faults=None):
    """(drive, [command bytes]) of a deterministic memq:// loop on a fake
    clock (the sim-driver stepped, then the drive answers)."""
    lcm, clock, driver, drive = make_loop(
        config, faults=faults, drive_options=dict(path=path)
    )
    sent = []
    lcm.Subscribe(drive.command_channel, sent.append)
    start_loop(lcm, clock, driver, drive)
    step_loop(lcm, clock, driver, drive, seconds)
    assert not drive.done, drive.stop_reason
    lcm.HandleSubscriptions(0)
    return drive, sent


FRICTION = (
    "friction:\n  viscous: [0.6, 0.6, 0.5, 0.5, 0.2, 0.2, 0.05]\n"
    "  coulomb: [0.3, 0.3, 0.2, 0.2, 0.1, 0.1, 0.05]\n"
    "  coulomb_velocity: 0.05\n"
    "sensors:\n  encoder_resolution: 5.992112452678286e-06\n"
    "  torque_noise_sigma: 0.05\n"
)


@pytest.mark.parametrize(
    "extra, faults",
    [
        ("", None),
        ("", dict(drop_status=0.05, jitter_ms=2.0, seed=1)),
        (FRICTION, None),
        ("online-rls", None),
    ],
    ids=["plain", "drops-jitter", "friction-sensors", "online-rls"],
)
def test_fused_path_equals_the_diagram_bitwise(tmp_path, extra, faults):
    """Dropped statuses make one status step several periods (the gap case of
    Drive._process); the estimator's 4-ms updates fall on every 4th period.
    With friction (diagrams/drive_panda.yaml's blocks) the estimator has the
    joint-term columns: the feedforward, the Adder and the target's
    selection are fused too."""
    from drakeft.drive.sim_driver import Faults

    text = PANDA_CONFIG + extra
    if extra == "online-rls":  # an estimator of drakeft.online.registry
        text = PANDA_CONFIG.replace(
            "!DynamicFiniteTime", "!OnlineEstimator\n  kind: rls"
        )
    config = load_text(tmp_path, text)
    faults = Faults(**faults) if faults else None
    fused, fused_sent = _run(config, "fused", 1.2, faults)
    diagram, diagram_sent = _run(config, "diagram", 1.2, faults)
    assert fused.path == "fused" and fused.path_note is None
    assert diagram.path == "diagram"
    assert fused.commands == diagram.commands > 1000 * (0.8 if faults else 1)
    if faults:
        assert fused.metrics()["dropped"] > 20
    assert fused_sent == diagram_sent  # the command bytes, utime included
    for field in ("tau_cmd", "estimate", "t_estimate", "t"):
        a = np.array(getattr(fused.log, field))
        b = np.array(getattr(diagram.log, field))
        assert a.shape == b.shape and a.size > 0, field
        assert np.array_equal(a, b), field  # bitwise (no NaN here)
    assert fused.stepper.time == diagram.stepper.time
    # The estimate moved (the comparison is not of two constant streams).
    est = np.array(fused.log.estimate)
    assert np.abs(est[-1] - est[0]).max() > 0.1
    assert np.array_equal(fused.estimate(), diagram.estimate())
    assert np.array_equal(
        fused.stepper.estimator_estimate(), diagram.stepper.estimator_estimate()
    )
    a, b = fused.metrics(), diagram.metrics()
    assert a["final_rel_error"] == b["final_rel_error"]
    if extra == FRICTION:
        assert fused.terms.selection is not None
        assert a["estimator_final_rel_error"] == b["estimator_final_rel_error"]


def test_uncovered_config_falls_back_to_the_diagram(tmp_path):
    """A controller the fused path does not run (Slotine-Li): the diagram
    runs, and path_note is the one line that says why."""
    config = load_text(
        tmp_path, PANDA_CONFIG.replace("!AdaptiveFiniteTime {}", "!SlotineLi {}")
    )
    drive, sent = _run(config, "fused", 0.05)
    assert drive.path == "diagram"
    note = drive.path_note
    assert note.startswith("path: diagram (the fused path does not cover")
    assert "\n" not in note and "SlotineLi" in note
    assert len(sent) == drive.commands == 51


def test_unknown_path_is_bad_input(tmp_path):
    from drakeft.drive.loop import Drive, DriveError

    with pytest.raises(DriveError, match="--path 'fast'"):
        Drive(load_text(tmp_path), DrakeLcm("memq://"), path="fast")
