"""`drakeft identify LOG --robot R --payload` (issue 23, item 3).

The synthetic logs come from Drake's inverse dynamics of the URDF arm (no
perturbation: the arm's model is known) with the issue's default payload, a
2-kg box whose centre is 5 cm off the flange, welded to the end-effector
frame, encoder-level q noise and 0.05 N m torque noise (SyntheticConfig's
defaults), plus the synthetic joint friction and armature. The logs are
shorter than the acceptance's 10 s to keep the test quick; the 10-s figures
are in the note of the change (same bounds).
"""

import dataclasses
import json

import numpy as np
import pytest

from drakeft.cli import main
from drakeft.identification import IdentificationModel
from drakeft.identification.payload_fit import fit_payload, vendor_covariance
from drakeft.identification.synthetic import SyntheticConfig, simulate_log
from drakeft.io import MANIFEST
from drakeft.logs import write_npz
from drakeft.online.natural import pseudo_inertia
from drakeft.payload.estimator import payload_from_parameters

MASS = 2.0
COM = np.array([0.0, 0.0, 0.05])
INERTIA = [MASS * 0.02 / 12] * 3 + [0.0, 0.0, 0.0]


def _log(robot, duration, **kw):
    config = SyntheticConfig(
        duration=duration, perturbation=0.0, payload=(MASS, COM, INERTIA), **kw
    )
    return simulate_log(robot, config, IdentificationModel(robot))


def _cli_error(capsys, args) -> str:
    assert main(["identify", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in err
    return err


@pytest.mark.parametrize("robot", ["baxter", "panda"])
def test_payload_mass_and_com_from_a_log(robot, tmp_path, capsys):
    synthetic = _log(robot, 4.0)
    write_npz(synthetic.log, tmp_path / "log.npz")
    out = tmp_path / "out"
    args = ["identify", str(tmp_path / "log.npz"), "--robot", robot, "--payload",
            "--cutoff", "10", "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    err = capsys.readouterr().err
    assert "payload mass" in err and "payload.json" in err
    data = json.loads((out / "payload.json").read_text())
    mass = data["mass"]["value"]
    com = np.array(data["com"]["value"])
    inertia = np.array(data["inertia"]["value"])
    assert abs(mass / MASS - 1) < 0.01
    assert np.linalg.norm(com - COM) < 3e-3
    assert inertia.shape == (3, 3) and np.allclose(inertia, inertia.T)
    assert np.all(np.abs(np.diag(inertia) / INERTIA[0] - 1) < 0.5)
    assert data["mass"]["std"] > 0 and len(data["com"]["std"]) == 3
    assert np.array(data["inertia"]["std"]).shape == (3, 3)
    # the std are of the size of the errors (not off by orders of magnitude)
    assert abs(mass - MASS) < 10 * data["mass"]["std"] + 1e-3
    status = data["physically_consistent"]
    assert status["raw_fit_positive_definite"] and not status["projected_onto_cone"]
    assert data["excitation"]["condition"] < data["excitation"]["max_condition"]
    assert sorted(f.name for f in out.iterdir()) == [MANIFEST, "payload.json"]
    # the same --out again: identify's rules (drakeft wrote it: replaced)
    assert main(args) == 0


def test_vendor_covariance_is_first_order_propagation():
    X_BF = (np.eye(3), np.array([0.0, 0.0, 0.1]))
    phi = np.array([2.0, 0.0, 0.0, 0.3, 0.05, 0.0, 0.0, 0.05, 0.0, 0.01])
    cov = np.diag(np.full(10, 1e-8))
    C = vendor_covariance(phi, cov, X_BF)
    # mass: the first parameter itself
    assert np.isclose(C[0, 0], 1e-8)
    # com_z = h_z / m - 0.1: var = (1/m)^2 s^2 + (h_z/m^2)^2 s^2
    m, hz = 2.0, 0.3
    assert np.isclose(C[3, 3], 1e-8 * (1 / m**2 + (hz / m**2) ** 2), rtol=1e-5)
    # consistent with the vendor form's own function
    mass, com, _ = payload_from_parameters(phi, X_BF)
    assert np.isclose(mass, 2.0) and np.isclose(com[2], 0.05)


def test_payload_log_of_another_robot(tmp_path, capsys):
    synthetic = _log("panda", 1.5)
    write_npz(synthetic.log, tmp_path / "log.npz")
    err = _cli_error(capsys, [str(tmp_path / "log.npz"), "--robot", "baxter",
                              "--payload", "--out", str(tmp_path / "o")])  # fmt: skip
    assert err.startswith("drakeft identify: ") and "log.npz" in err
    assert "joint names do not match the robot" in err
    # the robot's joints, but one fewer column
    log = synthetic.log
    six = dataclasses.replace(
        log, q=log.q[:, :6], v=log.v[:, :6], tau=log.tau[:, :6],
        joint_names=log.joint_names[:6],
    )  # fmt: skip
    write_npz(six, tmp_path / "six.npz")
    err = _cli_error(capsys, [str(tmp_path / "six.npz"), "--robot", "panda",
                              "--payload", "--out", str(tmp_path / "o")])  # fmt: skip
    assert "six.npz" in err and "do not match" in err
    assert not (tmp_path / "o").exists()


def test_payload_log_too_short_or_too_still(tmp_path, capsys):
    still = _log("panda", 2.0, amplitude=1e-4)
    write_npz(still.log, tmp_path / "still.npz")
    err = _cli_error(capsys, [str(tmp_path / "still.npz"), "--robot", "panda",
                              "--payload", "--cutoff", "10",
                              "--out", str(tmp_path / "o")])  # fmt: skip
    assert "too little excitation" in err and "condition number" in err
    assert "still.npz" in err
    short = still.log.split(0.7)[0]
    write_npz(short, tmp_path / "short.npz")
    err = _cli_error(capsys, [str(tmp_path / "short.npz"), "--robot", "panda",
                              "--payload", "--out", str(tmp_path / "o")])  # fmt: skip
    assert "needs at least" in err
    err = _cli_error(capsys, [str(tmp_path / "short.npz"), "--robot", "panda",
                              "--payload", "--robust", "huber",
                              "--out", str(tmp_path / "o")])  # fmt: skip
    assert "--robust does not apply to --payload" in err
    assert not (tmp_path / "o").exists()


def test_a_raw_fit_off_the_cone_is_projected_and_said_so():
    # 2 s of Panda: the raw fit's pseudo-inertia is not positive definite
    synthetic = _log("panda", 2.0)
    model = synthetic.model
    fit = fit_payload(model, synthetic.log, cutoff=10.0)
    assert fit.rank == 10 + model.num_parameters - model.num_rigid
    assert fit.projected and fit.min_eigenvalue_raw <= 0
    assert np.linalg.eigvalsh(pseudo_inertia(fit.phi))[0] >= -1e-12
    assert not np.allclose(fit.phi, fit.phi_raw)
    assert abs(fit.mass / MASS - 1) < 0.02
    status = fit.to_json(model.name, synthetic.log)["physically_consistent"]
    assert status["projected_onto_cone"] and "projected" in status["note"]
    assert not status["raw_fit_positive_definite"]
