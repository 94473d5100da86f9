"""Tests of drakeft.online.controllers: the Drake-free FT controller.

Oracles: MultibodyPlant.CalcMassMatrix for the inertia kernel; the numpy
regressor API, drakeft.laws' leakage step and numpy linear algebra for one
sample-rate-aware step; closed forms (Jury conditions) for the sampled
closed-loop matrix; the LeafSystem's discrete update (same law, one
implementation); closed-loop runs of the dynamic experiment at 1 kHz.
"""

import tracemalloc

import numpy as np
import pytest
from numba.core.runtime import _nrt_python as _nrt
from numba.core.runtime import rtsys

from drakeft import laws
from drakeft.online import AdaptiveFiniteTimeController
from drakeft.systems import controllers as systems_controllers

K1 = np.array([320.0, 185.0, 40.0, 42.0, 5.0, 10.0, 0.38])
K2 = np.array([26.0, 19.0, 3.0, 5.0, 0.4, 0.75, 0.03])
GAMMA = 20.0
LAMBDA = 5.0
EPS = 0.5


@pytest.fixture(scope="module")
def model(baxter_model):
    m = baxter_model
    return m.plant, m.regressor, m.base, m.phi, m.phi_r


def make(model, **kw):
    _, regressor, base, _, _ = model
    args = dict(
        K1=K1,
        K2=K2,
        adaptation_gain=GAMMA,
        lambda_=LAMBDA,
        time_step=1e-3,
        boundary_layer=EPS,
    )
    args.update(kw)
    return AdaptiveFiniteTimeController(regressor, base, **args)


def random_sample(rng, e_scale=1e-2):
    q_d = rng.uniform(-1.0, 1.0, 7)
    v_d = rng.uniform(-1.0, 1.0, 7)
    qdd_d = rng.uniform(-2.0, 2.0, 7)
    q = q_d + e_scale * rng.standard_normal(7)
    v = v_d + e_scale * rng.standard_normal(7)
    return q, v, q_d, v_d, qdd_d


def mass_matrix(plant, q):
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    return plant.CalcMassMatrix(context)


def test_inertia_kernel_matches_the_plant(model):
    plant, regressor, base, phi, phi_r = model
    dut = make(model)
    rng = np.random.default_rng(0)
    for _ in range(10):
        q = rng.uniform(-2.5, 2.5, 7)
        M = mass_matrix(plant, q)
        # base parameters carry the whole inertia (S_r Phi_r = S Phi)
        np.testing.assert_allclose(dut.inertia(q, phi_r), M, rtol=0, atol=1e-13)
    # linear in the parameters, and zero for zero parameters
    assert not dut.inertia(q, np.zeros_like(phi_r)).any()
    np.testing.assert_allclose(dut.inertia(q, 2 * phi_r), 2 * M, atol=1e-13)
    with pytest.raises(ValueError, match="q must be"):
        dut.inertia(np.full(7, np.nan), phi_r)


def reference_sra_step(model, q, v, q_d, v_d, qdd_d, phi, qb, h, M_hat_params, mu=0.5):
    """One sample-rate-aware step in plain numpy (module docstring)."""
    plant, regressor, base, _, _ = model
    e_q = q - q_d
    v_r = v_d - LAMBDA * e_q
    vdot_r = qdd_d - LAMBDA * (v - v_d)
    e_s = v - v_r
    q_m, v_m, v_rm = q + h / 2 * v, v + h / 2 * vdot_r, v_r + h / 2 * vdot_r
    S = base.reduce(regressor.slotine_li(q_m, v_m, v_rm, vdot_r))
    floor = mu * h * np.diag(K1)
    if M_hat_params is None:
        M_hat = floor
    else:
        # M(q; Phi) = S(q, 0, 0, e_j) Phi - g(q; Phi), column by column
        g = base.reduce(regressor.slotine_li(q_m, 0 * q, 0 * q, 0 * q)) @ M_hat_params
        M = np.column_stack(
            [
                base.reduce(regressor.slotine_li(q_m, 0 * q, 0 * q, e)) @ M_hat_params
                - g
                for e in np.eye(7)
            ]
        )
        M_hat = M + floor
    rho = max(np.linalg.norm(e_s), EPS)
    D = np.diag(K1 + K2 / rho)
    e_D = np.linalg.solve(M_hat + h * D, M_hat @ e_s)
    e_G = np.linalg.solve(M_hat + h * h * GAMMA * S @ S.T, M_hat @ e_D)
    phi_next = laws.leakage_step_implicit(phi, S.T @ e_G, qb, GAMMA, h)
    tau = -D @ e_D + S @ phi_next
    return phi_next, tau


@pytest.mark.parametrize("e_scale", [1e-3, 3e-1])
def test_sample_rate_aware_step_matches_numpy(model, e_scale):
    plant, regressor, base, phi, phi_r = model
    rng = np.random.default_rng(1)
    h = 2e-3
    dut = make(model, discretization="sample_rate_aware", time_step=h)
    for _ in range(5):
        q, v, q_d, v_d, qdd_d = random_sample(rng, e_scale)
        phi0 = phi_r + 0.1 * rng.standard_normal(phi_r.shape)
        qb = phi_r * (1 + 1e-3 * rng.standard_normal(phi_r.shape))
        phi_state, tau = phi0.copy(), np.empty(7)
        code = dut.step(
            np.concatenate([q, v]),
            np.concatenate([q_d, v_d]),
            qdd_d,
            qb,
            phi_state,
            tau,
            h,
        )
        assert code == 0
        phi_ref, tau_ref = reference_sra_step(
            model, q, v, q_d, v_d, qdd_d, phi0, qb, h, qb
        )
        np.testing.assert_allclose(phi_state, phi_ref, rtol=1e-10, atol=1e-11)
        np.testing.assert_allclose(tau, tau_ref, rtol=1e-9, atol=1e-9)


def test_sample_rate_aware_falls_back_to_the_floor(model):
    """A target whose inertia is not positive definite (here -Phi_r) is not
    used: M_hat is the floor alone, and the step says so."""
    plant, regressor, base, phi, phi_r = model
    rng = np.random.default_rng(2)
    h = 1e-3
    dut = make(model, discretization="sample_rate_aware", time_step=h)
    q, v, q_d, v_d, qdd_d = random_sample(rng)
    phi0 = np.zeros_like(phi_r)
    qb = -phi_r
    phi_state, tau = phi0.copy(), np.empty(7)
    x, xd = np.concatenate([q, v]), np.concatenate([q_d, v_d])
    assert dut.step(x, xd, qdd_d, qb, phi_state, tau, h) == -1
    assert dut.floor_fallbacks == 1
    phi_ref, tau_ref = reference_sra_step(
        model, q, v, q_d, v_d, qdd_d, phi0, qb, h, None
    )
    np.testing.assert_allclose(phi_state, phi_ref, rtol=1e-10, atol=1e-11)
    np.testing.assert_allclose(tau, tau_ref, rtol=1e-9, atol=1e-9)
    # with a nominal (URDF) inertia the target's sign does not matter
    for mu in (0.0, 0.5):
        nominal = make(model, discretization="sample_rate_aware", time_step=h,
                       nominal_parameters=phi_r, inertia_floor=mu)  # fmt: skip
        phi_state = phi0.copy()
        assert nominal.step(x, xd, qdd_d, qb, phi_state, tau, h) == 0
        phi_ref, tau_ref = reference_sra_step(
            model, q, v, q_d, v_d, qdd_d, phi0, qb, h, phi_r, mu
        )
        np.testing.assert_allclose(tau, tau_ref, rtol=1e-9, atol=1e-9)


def test_sample_rate_aware_tends_to_the_explicit_law_as_h_vanishes(model):
    plant, regressor, base, phi, phi_r = model
    rng = np.random.default_rng(3)
    q, v, q_d, v_d, qdd_d = random_sample(rng)
    x, xd = np.concatenate([q, v]), np.concatenate([q_d, v_d])
    gaps = []
    for h in (1e-4, 1e-5, 1e-6):
        taus = []
        for disc in ("explicit", "sample_rate_aware"):
            dut = make(model, discretization=disc, time_step=h)
            phi_state, tau = phi_r.copy(), np.empty(7)
            dut.step(x, xd, qdd_d, phi_r, phi_state, tau, h)
            taus.append(tau)
        gaps.append(np.abs(taus[0] - taus[1]).max())
    # first order in h: each tenfold smaller step, a tenfold smaller gap
    assert gaps[0] > 1e-6
    for a, b in zip(gaps, gaps[1:], strict=False):
        assert 7.0 < a / b < 13.0, gaps


def test_leaf_system_runs_the_same_law(model):
    plant, regressor, base, phi, phi_r = model
    rng = np.random.default_rng(4)
    for disc in ("explicit", "sample_rate_aware"):
        kw = dict(
            K1=K1,
            K2=K2,
            adaptation_gain=GAMMA,
            lambda_=LAMBDA,
            time_step=1e-3,
            boundary_layer=EPS,
            discretization=disc,
        )
        phi0 = phi_r * 0.9
        system = systems_controllers.AdaptiveFiniteTimeController(
            regressor, base, initial_parameters=phi0, **kw
        )
        law = AdaptiveFiniteTimeController(
            regressor, base, initial_parameters=phi0, **kw
        )
        q, v, q_d, v_d, qdd_d = random_sample(rng)
        x, xd = np.concatenate([q, v]), np.concatenate([q_d, v_d])
        qb = phi_r * 1.01
        context = system.CreateDefaultContext()
        system.get_input_port_estimated_state().FixValue(context, x)
        system.get_input_port_desired_state().FixValue(context, xd)
        system.get_input_port_desired_acceleration().FixValue(context, qdd_d)
        system.get_input_port_estimator().FixValue(context, qb)
        values = system.EvalUniquePeriodicDiscreteUpdate(context)
        phi_state, tau = phi0.copy(), np.empty(7)
        law.step(x, xd, qdd_d, qb, phi_state, tau)
        np.testing.assert_array_equal(values.get_vector(0).CopyToVector(), tau)
        np.testing.assert_array_equal(values.get_vector(1).CopyToVector(), phi_state)
        assert not system.HasAnyDirectFeedthrough()


def test_torque_api(model):
    plant, regressor, base, phi, phi_r = model
    rng = np.random.default_rng(5)
    dut = make(model, discretization="sample_rate_aware")
    ref = make(model, discretization="sample_rate_aware")
    q, v, q_d, v_d, qdd_d = random_sample(rng)
    x, xd = np.concatenate([q, v]), np.concatenate([q_d, v_d])
    # h is the time since the previous call; the target persists between calls
    phi_state, tau_ref = np.zeros(base.num_base), np.empty(7)
    for t, h in ((0.0, 1e-3), (0.0025, 0.0025), (0.003, 0.0005)):
        tau = dut.torque(t, q, v, q_d, v_d, qdd_d, phi_r if t == 0.0 else None)
        ref.step(x, xd, qdd_d, phi_r, phi_state, tau_ref, h)
        np.testing.assert_array_equal(tau, tau_ref)
        np.testing.assert_array_equal(dut.estimate(), phi_state)
    with pytest.raises(ValueError, match="t must increase"):
        dut.torque(0.003, q, v, q_d, v_d, qdd_d)
    bad = q.copy()
    bad[2] = np.nan
    before = dut.estimate().copy()
    with pytest.raises(ValueError, match="q must be finite"):
        dut.torque(0.004, bad, v, q_d, v_d, qdd_d)
    with pytest.raises(ValueError, match="parameter_target must be finite"):
        dut.torque(0.004, q, v, q_d, v_d, qdd_d, np.full(base.num_base, np.nan))
    np.testing.assert_array_equal(dut.estimate(), before)  # nothing written
    dut.reset()
    assert not dut.estimate().any()


@pytest.mark.parametrize("disc", ["explicit", "sample_rate_aware"])
def test_torque_allocates_no_array_per_call(model, disc):
    plant, regressor, base, phi, phi_r = model
    dut = make(model, discretization=disc)
    rng = np.random.default_rng(6)
    q, v, q_d, v_d, qdd_d = random_sample(rng)
    dut.torque(0.0, q, v, q_d, v_d, qdd_d, phi_r)
    numpy_domain = 389047  # numpy's tracemalloc domain for array data
    _nrt.memsys_enable_stats()  # counts the arrays that kernels allocate
    nrt = rtsys.get_allocation_stats()
    tracemalloc.start()
    try:
        snapshot0 = tracemalloc.take_snapshot()
        for k in range(1, 200):
            dut.torque(k * 1e-3, q, v, q_d, v_d, qdd_d, phi_r)
        snapshot1 = tracemalloc.take_snapshot()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    # numba wraps each array argument in a small NRT record (15 array arguments
    # per kernel call); an array made inside the kernel would add to that
    per_call = (rtsys.get_allocation_stats().alloc - nrt.alloc) / 199
    assert per_call == 15, per_call
    flt = [tracemalloc.DomainFilter(True, numpy_domain)]
    grown = snapshot1.filter_traces(flt).compare_to(
        snapshot0.filter_traces(flt), "filename"
    )
    assert sum(s.count_diff for s in grown) == 0
    assert peak < 10_000, peak


def test_bad_arguments_raise(model):
    for bad, text in (
        (dict(discretization="rk4"), "discretization"),
        (dict(K1=K1[:3]), "K1"),
        (dict(K2=-K2), "K2"),
        (dict(adaptation_gain=-1.0), "Gamma_d"),
        (dict(time_step=0.0), "time_step"),
        (dict(inertia_floor=-1.0), "inertia_floor"),
        (dict(discretization="sample_rate_aware", inertia_floor=0.0), "inertia_floor"),
        (dict(nominal_parameters=np.zeros(3)), "nominal_parameters"),
        (dict(initial_parameters=np.full(43, np.inf)), "initial_parameters"),
    ):
        with pytest.raises(ValueError, match=text):
            make(model, **bad)


def test_closed_loop_matrix_against_one_joint_closed_forms():
    """One joint: A = [[1 - kappa P1 - w P2, h s/M], [-h G s P2, 1]] with
    P1 = r/(r + kappa), P2 = P1 r/(r + w) (trace and determinant known)."""
    m, k, s, G, h = 0.8, 30.0, 2.0, 20.0, 2e-3
    S = np.array([[s]])
    for r in (0.3, 1.0, 1.7):
        A = laws.ft_sampled_closed_loop_matrix(
            [[m]],
            S,
            [k],
            G,
            h,
            "sample_rate_aware",
            inertia_model=[[r * m]],
            inertia_floor=0.0,
        )
        kappa, w = h * k / m, h * h * G * s * s / m
        P1 = r / (r + kappa)
        P2 = P1 * r / (r + w)
        np.testing.assert_allclose(np.trace(A), 2 - kappa * P1 - w * P2, rtol=1e-13)
        np.testing.assert_allclose(np.linalg.det(A), 1 - kappa * P1, rtol=1e-13)
    A = laws.ft_sampled_closed_loop_matrix([[m]], S, [k], G, h, "explicit")
    np.testing.assert_allclose(A, [[1 - h * k / m - h * h * G * s * s / m, h * s / m],
                                   [-h * G * s, 1.0]], rtol=1e-14)  # fmt: skip
    with pytest.raises(ValueError, match="discretization"):
        laws.ft_sampled_closed_loop_matrix([[m]], S, [k], G, h, "implicit")


def test_spectral_radius_along_the_trajectory():
    from drakeft.experiments.dynamic import (
        DynamicExperimentConfig,
        closed_loop_spectral_radius,
    )

    config = DynamicExperimentConfig()
    assert closed_loop_spectral_radius(config, 1e-3, num=10) > 2.0
    for h in (1e-3, 2e-3):
        rho = closed_loop_spectral_radius(
            config, h, num=10, discretization="sample_rate_aware"
        )
        assert rho < 1 + 1e-9, (h, rho)
    rho = closed_loop_spectral_radius(
        config, 4e-3, num=10, discretization="sample_rate_aware"
    )
    assert rho > 1.5


def _run_ft(discretization, time_step, duration=4.0):
    import drakeft.experiments.dynamic as dyn

    # The FT controller's sampled law is a field of its config.
    config = dyn.DynamicExperimentConfig(
        duration=duration,
        initial_information=1e-4,
        time_step=time_step,
        controller=dyn.AdaptiveFiniteTime(discretization=discretization),
    )
    return dyn.run_dynamic_experiment(config)


def test_closed_loop_at_1khz_converges_only_with_the_sample_rate_aware_law():
    good = _run_ft("sample_rate_aware", 1e-3)
    m = good.metrics
    assert m["final_rel_error"] < 1e-3, m["final_rel_error"]
    assert m["tracking_rmse_overall"] < 1e-3
    assert m["saturation_clips"] == 0
    try:
        bad = _run_ft("explicit", 1e-3)
        rel = bad.metrics["final_rel_error"]
    except (RuntimeError, ValueError):  # NaN actuation: diverged
        rel = np.inf
    assert not (rel < 1e-3), rel


def _load_script(path):
    import importlib.util
    import sys
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / path
    sys.path.insert(0, str(path.parent))
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_example_and_benchmark_scripts(tmp_path, capsys):
    import json

    example = _load_script("examples/online_from_log.py")
    log = tmp_path / "log.npz"
    assert example.main(["--duration", "0.3", "--save-log", str(log)]) == 0
    out = capsys.readouterr().out
    assert "controller torque" in out and "estimator update" in out
    data = np.load(log)
    assert data["q"].shape == (301, 7) and np.isfinite(data["vdot"]).all()
    # the replay's estimator sees exact data: B_c = U_c Phi_r at every sample
    r = example.replay(example.load_log(log))
    assert len(r["controller_s"]) == 301 and r["qb_rel_error"] < 0.5

    bench = _load_script("benchmarks/bench_online.py")
    out_json = tmp_path / "bench.json"
    assert bench.main(["--rounds", "1", "--calls", "50", "--json", str(out_json)]) == 0
    results = json.loads(out_json.read_text())
    for key in ("estimator_update_p99_us", "controller_call_p99_us"):
        assert results[key] > 0
