"""drakeft.identification and `drakeft identify`: oracles and round trips.

The synthetic logs get their torques from MultibodyPlant.CalcInverseDynamics of a
robot whose inertias, damping and rotor inertias differ from the URDF's (see
drakeft.identification.synthetic), so the identification regressor is checked
against Drake, not against itself.
"""

import json
import shutil

import numpy as np
import pytest
from pydrake.multibody.tree import (
    MultibodyForces,
    RotationalInertia,
    SpatialInertia,
)
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

import drakeft
from drakeft.cli import main
from drakeft.dynamics import InertialRegressor
from drakeft.identification import IdentificationModel, SolverError
from drakeft.identification.model import load_like, local_polynomial, pseudo_inertia
from drakeft.identification.online import FilteredLogRegressor, LogEstimatorSystem
from drakeft.identification.physical import fit_physical
from drakeft.identification.synthetic import SyntheticConfig, simulate_log
from drakeft.identification.urdf import write_identified_urdf
from drakeft.logs import JointLog, write_bag, write_csv, write_npz
from drakeft.online.estimators import FiniteTimeEstimator

SIGMA = SyntheticConfig().tau_noise


@pytest.fixture(scope="module", params=["baxter", "panda"])
def synthetic(request):
    model = IdentificationModel(request.param)
    return simulate_log(request.param, SyntheticConfig(duration=20.0), model=model)


def _relative_error(x, truth) -> float:
    return float(np.linalg.norm(np.asarray(x) - truth) / np.linalg.norm(truth))


# ---- numerics -----------------------------------------------------------------


def test_local_polynomial_is_exact_on_cubics_at_jittery_stamps():
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.0007, 0.009, 600))
    c = rng.standard_normal((4, 2))
    y = c[0] + c[1] * t[:, None] + c[2] * t[:, None] ** 2 + c[3] * t[:, None] ** 3
    dy = c[1] + 2 * c[2] * t[:, None] + 3 * c[3] * t[:, None] ** 2
    ddy = 2 * c[2] + 6 * c[3] * t[:, None]
    dut = local_polynomial(t, y, 0.04, 3)
    np.testing.assert_allclose(dut[0], y, atol=1e-9)
    np.testing.assert_allclose(dut[1], dy, atol=1e-7)
    np.testing.assert_allclose(dut[2], ddy, atol=1e-5)
    # a sinusoid: derivative error of a cubic fit ~ (2 pi f w)^4
    s = np.sin(2 * np.pi * t)
    d = local_polynomial(t, s, 0.04, 3)[1][:, 0]
    interior = slice(20, -20)
    err = np.abs(d - 2 * np.pi * np.cos(2 * np.pi * t))[interior].max()
    assert err < 2 * np.pi * (2 * np.pi * 0.04) ** 4


def test_model_matches_drake_inverse_dynamics(synthetic):
    q, v, a, tau = synthetic.exact
    model = synthetic.model
    np.testing.assert_allclose(model.torque(synthetic.theta, q, v, a), tau, atol=1e-10)
    Yr = model.base_regressor_batch(q[:500], v[:500], a[:500])
    np.testing.assert_allclose(Yr @ synthetic.theta_base, tau[:500], atol=1e-10)
    # the nominal URDF model is clearly wrong for the perturbed robot
    nominal = model.torque(model.theta_nominal, q, v, a)
    assert np.sqrt(np.mean((nominal - tau) ** 2)) > 10 * SIGMA


def test_pseudo_inertia_psd_iff_physical():
    rng = np.random.default_rng(0)
    for _ in range(20):
        m = rng.uniform(0.1, 5)
        moments = rng.uniform(0.01, 1, 3)
        lo, hi = abs(moments[0] - moments[1]), moments[0] + moments[1]
        moments[2] = rng.uniform(lo + 1e-3 * hi, hi * (1 - 1e-3))
        M = SpatialInertia.MakeFromCentralInertia(
            m, rng.standard_normal(3) * 0.1, RotationalInertia(*moments, 0, 0, 0)
        )
        phi = np.concatenate(
            [
                [m],
                m * M.get_com(),
                M.CalcRotationalInertia().CopyToFullMatrix3()[np.triu_indices(3)],
            ]
        )
        assert np.linalg.eigvalsh(pseudo_inertia(phi))[0] > -1e-12
        bad = phi.copy()
        bad[9] = phi[4] + phi[7] + 1.0  # Izz > Ixx + Iyy about the origin
        assert np.linalg.eigvalsh(pseudo_inertia(bad))[0] < 0


# ---- online blocks ------------------------------------------------------------


def _advance(system, inputs, times):
    builder = DiagramBuilder()
    dut = builder.AddSystem(system)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = dut.GetMyContextFromRoot(simulator.get_mutable_context())
    for k in range(len(times) - 1):
        for port, value in inputs[k].items():
            getattr(dut, f"get_input_port_{port}")().FixValue(context, value)
        simulator.AdvanceTo(times[k + 1])  # per-step update at times[k]
    return dut, context


def test_estimator_update_matches_closed_form():
    rng = np.random.default_rng(1)
    n, p = 2, 3
    S = [rng.standard_normal((n, p)) for _ in range(4)]
    y = [rng.standard_normal(n) for _ in range(4)]
    times = [0.0, 0.1, 0.25, 0.27, 0.5]
    delta, eta = 0.7, 1e-3
    inputs = [dict(regressor=S[k].reshape(-1), torque=y[k]) for k in range(4)]
    inputs[2] = dict(regressor=np.full(n * p, np.nan), torque=y[2])  # rejected
    estimator = FiniteTimeEstimator(p, n, forgetting=delta, initial_information=eta)
    dut, context = _advance(LogEstimatorSystem(estimator), inputs, times)
    assert not dut.HasAnyDirectFeedthrough()
    U = np.zeros((p, p))
    B = np.zeros(p)
    # the first update only records its time; h = the time since the previous
    for k in (1, 2, 3):
        decay = np.exp(-delta * (times[k] - times[k - 1]))
        h = times[k] - times[k - 1]
        U = decay * U + (0 if k == 2 else h * S[k].T @ S[k])  # NaN: U, B decay
        B = decay * B + (0 if k == 2 else h * S[k].T @ y[k])
    theta = np.linalg.solve(U + eta * np.exp(-delta * times[3]) * np.eye(p), B)
    np.testing.assert_allclose(
        dut.get_output_port_estimated_parameters().Eval(context), theta, rtol=1e-12
    )
    np.testing.assert_array_equal(dut.get_output_port_status().Eval(context), [1, 2])


def test_filtered_regressor_matches_midpoint_closed_form():
    model = IdentificationModel("baxter")
    rng = np.random.default_rng(2)
    n, p = model.num_joints, model.base.num_base
    x = [rng.standard_normal(2 * n) for _ in range(3)]
    tau = [rng.standard_normal(n) for _ in range(3)]
    times = [0.0, 0.002, 0.0027, 0.01]
    inputs = [dict(estimated_state=x[k], actuation=tau[k]) for k in range(3)]
    lc = 0.05
    dut, context = _advance(FilteredLogRegressor(model, lc), inputs, times)
    assert not dut.HasAnyDirectFeedthrough()
    Sf = np.zeros((n, p))
    tf = np.zeros(n)
    for k in (1, 2):
        h = times[k] - times[k - 1]
        qm = 0.5 * (x[k][:n] + x[k - 1][:n])
        vm = 0.5 * (x[k][n:] + x[k - 1][n:])
        am = (x[k][n:] - x[k - 1][n:]) / h
        Y = model.regressor_batch(qm[None], vm[None], am[None])[0]
        vc = model.coulomb_velocity  # Coulomb column: mean of the endpoint values
        Y[np.arange(n), 11 * n + np.arange(n)] = 0.5 * (
            np.tanh(x[k][n:] / vc) + np.tanh(x[k - 1][n:] / vc)
        )
        Y = model.base.reduce(Y)
        alpha = np.exp(-h / lc)
        Sf = alpha * Sf + (1 - alpha) * Y
        tf = alpha * tf + (1 - alpha) * 0.5 * (tau[k] + tau[k - 1])
    np.testing.assert_allclose(
        dut.get_output_port_regressor().Eval(context), Sf.reshape(-1), atol=1e-12
    )
    np.testing.assert_allclose(dut.get_output_port_torque().Eval(context), tf)


# ---- round trips --------------------------------------------------------------


def _check_identified_urdf(model, theta, path):
    """Drake and Pinocchio load it; their inverse dynamics match Y theta."""
    plant = load_like(model.robot, path, joint_damping="keep").plant
    context = plant.CreateDefaultContext()
    parts = model.split(theta)
    np.testing.assert_allclose(
        InertialRegressor(plant).parameters(context), model.rigid(theta), atol=1e-12
    )
    Q, V, A = model.regressor.sample_states(10, seed=5)
    import pinocchio as pin

    pmodel = pin.buildModelFromUrdf(str(path))
    pdata = pmodel.createData()
    chain = [pmodel.getJointId(j) for j in model.joint_names]
    for q, v, a in zip(Q, V, A, strict=True):
        plant.SetPositions(context, q)
        plant.SetVelocities(context, v)
        forces = MultibodyForces(plant)
        plant.CalcForceElementsContribution(context, forces)
        tau = plant.CalcInverseDynamics(context, a, forces)
        expected = model.regressor.regressor(q, v, a) @ model.rigid(theta)
        np.testing.assert_allclose(tau, expected + parts["fv"] * v, atol=1e-9)
        qp = np.zeros(pmodel.nq)  # locked fingers (Panda) at 0
        vp = np.zeros(pmodel.nv)
        ap = np.zeros(pmodel.nv)
        for i, jid in enumerate(chain):
            qp[pmodel.idx_qs[jid]] = q[i]
            vp[pmodel.idx_vs[jid]] = v[i]
            ap[pmodel.idx_vs[jid]] = a[i]
        tp = pin.rnea(pmodel, pdata, qp, vp, ap)
        np.testing.assert_allclose(
            [tp[pmodel.idx_vs[j]] for j in chain], expected, atol=1e-9
        )


def test_round_trip_npz_csv_bag(synthetic, tmp_path, capsys):
    log = synthetic.log
    write_npz(log, tmp_path / "log.npz")
    write_csv(log, tmp_path / "log.csv")
    write_bag(log, tmp_path / "bag")
    robot = synthetic.model.name
    out = tmp_path / "npz"
    assert main(["identify", str(tmp_path / "log.npz"), "--robot", robot,
                 "--out", str(out)]) == 0  # fmt: skip
    data = json.loads((out / "identification.json").read_text())
    assert data["removed_rows"] == 0 and data["robot"] == robot
    nominal = data["nominal_validation"]["torque_rmse_overall"]
    assert nominal > 10 * SIGMA
    for method in ("batch", "physical", "online"):
        m = data["methods"][method]
        values = m["base_parameters"]["values"]
        assert m["base_parameters"]["names"] == list(synthetic.model.base.names)
        assert _relative_error(values, synthetic.theta_base) < 0.01, method
        assert m["validation"]["torque_rmse_overall"] < 1.2 * SIGMA, method
        assert max(m["validation"]["torque_rmse"]) < 1.2 * SIGMA, method
        assert m["wall_time_s"] > 0
    std = np.array(data["methods"]["batch"]["base_parameters"]["std"])
    values = np.array(data["methods"]["batch"]["base_parameters"]["values"])
    assert np.all(std > 0)
    assert np.median(np.abs(values - synthetic.theta_base) / std) < 3.0  # honest std
    theta = np.array(data["methods"]["physical"]["standard_parameters"]["values"])
    phi = (
        theta[: 10 * log.num_joints].reshape(-1, 10) - synthetic.model.children_nominal
    )
    for link in phi:
        assert np.linalg.eigvalsh(pseudo_inertia(link))[0] > 0.0
    assert np.all(theta[10 * log.num_joints :] >= -1e-12)  # friction, armature
    _check_identified_urdf(synthetic.model, theta, out / "identified.urdf")
    for f in ("report.md", "validation_torque.png", "online_convergence.png"):
        assert (out / f).stat().st_size > 0
    report = (out / "report.md").read_text()
    assert f"{m['validation']['torque_rmse_overall']:.4g}" in report
    # the same log as CSV and as a ROS 2 bag gives the same batch fit
    for name, path in (("csv", tmp_path / "log.csv"), ("bag", tmp_path / "bag")):
        o = tmp_path / f"out_{name}"
        assert main(["identify", str(path), "--robot", robot, "--out", str(o),
                     "--method", "batch"]) == 0  # fmt: skip
        other = json.loads((o / "identification.json").read_text())
        assert set(other["methods"]) == {"batch"}
        assert not (o / "identified.urdf").exists()
        np.testing.assert_allclose(
            other["methods"]["batch"]["base_parameters"]["values"],
            data["methods"]["batch"]["base_parameters"]["values"],
            rtol=1e-6,
            atol=1e-9,
        )
    shutil.rmtree(tmp_path / "bag")


def test_jittery_stamps_without_acceleration():
    """Every step uniform in 0.7..9 ms (the real arm's range); v logged, no a.

    With 4.85 ms mean steps the log has ~5x fewer samples than at 1 kHz, so the
    statistical error is ~2x the round trip's: the bound is 1.5 % here."""
    model = IdentificationModel("baxter")
    config = SyntheticConfig(
        duration=20.0, time_step=4.85e-3, jitter=0.856, gap_probability=0.0, seed=4
    )
    synthetic = simulate_log("baxter", config, model=model)
    steps = synthetic.log.time_steps()
    assert steps.min() < 0.8e-3 and steps.max() > 8.5e-3
    dut = drakeft.identify(synthetic.log, "baxter", model=model)
    assert set(dut.methods) == {"batch", "physical", "online"}
    for name, m in dut.methods.items():
        assert _relative_error(m.fit.values, synthetic.theta_base) < 0.015, name
        assert m.torque_rmse_overall < 1.2 * SIGMA, name
    assert dut.nominal_rmse_overall > 10 * SIGMA


def test_torque_offset_term():
    model = IdentificationModel("baxter", offset=True)
    config = SyntheticConfig(duration=20.0, offset=(-0.5, 0.5), seed=6)
    synthetic = simulate_log("baxter", config, model=model)
    fo = synthetic.theta[model.term_indices("offset")]
    assert np.abs(fo).max() > 0.2
    dut = drakeft.identify(
        synthetic.log, "baxter", model=model, methods=("batch", "physical")
    )
    # 7 more base parameters, close to gravity's columns: condition ~1.7e3
    # instead of ~3e2, so a larger statistical error than the round trip's
    for name, m in dut.methods.items():
        assert _relative_error(m.fit.values, synthetic.theta_base) < 0.03, name
        assert m.torque_rmse_overall < 1.2 * SIGMA, name
    batch = dut.methods["batch"].fit
    for k, j in enumerate(model.joint_names):  # each offset is a base parameter
        i = batch.names.index(f"fo({j})")
        assert abs(batch.values[i] - fo[k]) < 4 * batch.std[i], j
    # without the offset columns the same log fits worse (gravity terms absorb
    # part of the offsets)
    plain = drakeft.identify(synthetic.log, "baxter", methods="batch")
    worse = plain.methods["batch"].torque_rmse_overall
    assert worse > 1.1 * dut.methods["batch"].torque_rmse_overall


def test_log_without_velocity():
    model = IdentificationModel("panda")
    config = SyntheticConfig(duration=20.0, record_velocity=False, seed=5)
    synthetic = simulate_log("panda", config, model=model)
    assert synthetic.log.v is None
    dut = drakeft.identify(synthetic.log, "panda", model=model, methods="batch")
    m = dut.methods["batch"]
    assert _relative_error(m.fit.values, synthetic.theta_base) < 0.01
    assert m.torque_rmse_overall < 1.2 * SIGMA


# ---- bad input ----------------------------------------------------------------


def _cli_error(capsys, args) -> str:
    assert main(["identify", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


def test_cli_bad_inputs(tmp_path, capsys):
    out = str(tmp_path / "out")
    err = _cli_error(capsys, [str(tmp_path / "nope.npz"), "--robot", "baxter",
                              "--out", out])  # fmt: skip
    assert "no such file" in err
    (tmp_path / "log.parquet").write_text("x")
    err = _cli_error(
        capsys, [str(tmp_path / "log.parquet"), "--robot", "baxter", "--out", out]
    )
    assert "unknown log format '.parquet'" in err
    model = IdentificationModel("baxter")
    names = model.joint_names
    (tmp_path / "cols.csv").write_text(
        "t," + ",".join(f"q_{j}" for j in names) + "\n0," + ",".join("0" * 7) + "\n"
    )
    err = _cli_error(capsys, [str(tmp_path / "cols.csv"), "--robot", "baxter",
                              "--out", out])  # fmt: skip
    assert "missing columns" in err and f"tau_{names[0]}" in err
    short = simulate_log("baxter", SyntheticConfig(duration=0.8), model=model).log
    write_npz(short, tmp_path / "short.npz")
    err = _cli_error(capsys, [str(tmp_path / "short.npz"), "--robot", "baxter",
                              "--out", out])  # fmt: skip
    assert "needs at least 1 s" in err
    err = _cli_error(capsys, [str(tmp_path / "short.npz"), "--robot", "kuka",
                              "--out", out])  # fmt: skip
    assert "unknown robot 'kuka'" in err and "panda" in err
    # the wrist roll held still: its parameters cannot be identified
    log = simulate_log("baxter", SyntheticConfig(duration=4.0), model=model).log
    q = log.q.copy()
    q[:, 6] = 0.3
    v = log.v.copy()
    v[:, 6] = 0.0
    still = JointLog(t=log.t, q=q, v=v, tau=log.tau, joint_names=log.joint_names)
    write_npz(still, tmp_path / "still.npz")
    err = _cli_error(capsys, [str(tmp_path / "still.npz"), "--robot", "baxter",
                              "--out", out])  # fmt: skip
    assert "too little excitation" in err and "rank " in err and "left_w2" in err
    assert not (tmp_path / "out").exists()
    # a folder drakeft did not write is refused before any work
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    err = _cli_error(capsys, [str(tmp_path / "short.npz"), "--robot", "baxter",
                              "--out", str(mine)])  # fmt: skip
    assert "--force" in err and (mine / "notes.txt").read_text() == "keep"


def test_solver_failure_reports_status_and_no_urdf(tmp_path):
    model = IdentificationModel("baxter")
    synthetic = simulate_log("baxter", SyntheticConfig(duration=2.0), model=model)
    q, v, a, tau = synthetic.exact
    Y = model.regressor_batch(q, v, a)
    with pytest.raises(SolverError, match="clarabel failed with status kIteration"):
        fit_physical(model, Y, tau, np.ones(7), solver_options={"max_iter": 2})
    bad = model.theta_nominal.copy()
    bad[0] = -1.0  # negative mass of link 1
    with pytest.raises(ValueError, match="non-physical"):
        write_identified_urdf(model, bad, tmp_path / "x.urdf")
    assert not (tmp_path / "x.urdf").exists()


def test_python_api_matches_interface():
    model = IdentificationModel("baxter")
    synthetic = simulate_log("baxter", SyntheticConfig(duration=3.0), model=model)
    dut = drakeft.identify(synthetic.log, "baxter", model=model, methods="batch")
    data = dut.to_json()
    assert data["robot"] == "baxter" and data["removed_rows"] == 0
    assert set(data["methods"]["batch"]) >= {"base_parameters", "validation",
                                             "wall_time_s"}  # fmt: skip
    v = data["methods"]["batch"]["validation"]
    assert len(v["torque_rmse"]) == 7 and v["torque_rmse_overall"] > 0
    assert data["nominal_validation"]["torque_rmse_overall"] > 0
    with pytest.raises(ValueError, match="unknown methods"):
        drakeft.identify(synthetic.log, "baxter", model=model, methods="kalman")


def test_readme_identification_example_runs(tmp_path, monkeypatch, capsys):
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    section = text[text.index("## Identification from logs") :]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    assert "DURATION = 20.0" in code
    monkeypatch.chdir(tmp_path)
    exec(
        compile(code.replace("DURATION = 20.0", "DURATION = 4.0"), "README", "exec"), {}
    )
    out = capsys.readouterr().out
    assert "online: held-out RMSE" in out and "nominal URDF" in out
    assert (tmp_path / "results/ident/identified.urdf").is_file()
