"""drakeft.stability: the sampled-loop numbers against direct iteration, the plant
and the experiment's own check; the default-gains rule."""

import dataclasses

import numpy as np
import pytest

from drakeft import stability
from drakeft.excitation import FourierExcitation
from drakeft.experiments import dynamic
from drakeft.robots import load_robot
from drakeft.stability import ControlGains

PAPER = dynamic.DynamicExperimentConfig()
_RESOLVED = dynamic.resolve_gains(PAPER, dynamic.robot_of(PAPER))
PAPER_GAINS = ControlGains(
    K1=_RESOLVED.K1.tolist(),
    K2=_RESOLVED.K2.tolist(),
    adaptation_gain=_RESOLVED.adaptation_gain,
    boundary_layer=PAPER.controller.boundary_layer,
)


@pytest.fixture(scope="module")
def baxter():
    return load_robot("baxter")


@pytest.fixture(scope="module")
def samples():
    excitation = FourierExcitation.load(dynamic.excitation_path(PAPER))
    t = np.linspace(0.0, excitation.period, 100, endpoint=False)
    return excitation.evaluate_batch(t)


def test_mass_matrices_match_the_plant(baxter):
    Q, _, _ = baxter.regressor.sample_states(20, seed=1)
    dut = stability.mass_matrices(baxter.regressor, baxter.phi, Q)
    context = baxter.plant.CreateDefaultContext()
    for q, M in zip(Q, dut, strict=True):
        baxter.plant.SetPositions(context, q)
        expected = baxter.plant.CalcMassMatrix(context)
        np.testing.assert_allclose(M, expected, rtol=0, atol=1e-12 * expected.max())


def test_damping_step_ratio_closed_form(baxter):
    """h lambda_max(M^-1 K) from eigenvalues of M^-1 K itself (not symmetrized),
    and the batch form on regressor mass matrices agrees."""
    K = stability.loop_damping(PAPER_GAINS)
    Q, _, _ = baxter.regressor.sample_states(10, seed=2)
    dut = stability.damping_step_ratio(baxter, K, Q, 5e-4)
    context = baxter.plant.CreateDefaultContext()
    for q, r in zip(Q, dut, strict=True):
        baxter.plant.SetPositions(context, q)
        M = baxter.plant.CalcMassMatrix(context)
        expected = 5e-4 * np.linalg.eigvals(np.linalg.solve(M, np.diag(K))).real.max()
        assert r == pytest.approx(expected, rel=1e-10)
    M = stability.mass_matrices(baxter.regressor, baxter.phi, Q)
    np.testing.assert_allclose(
        stability.damping_step_ratio_batch(M, K, 5e-4), dut, rtol=1e-10
    )
    # the experiment's own (Baxter-only) version
    np.testing.assert_allclose(
        dynamic.damping_step_ratio(baxter.plant, K, Q, 5e-4), dut, rtol=1e-12
    )


@pytest.mark.parametrize("time_step", [5e-4, 1e-3])
def test_spectral_radius_matches_the_experiment(baxter, samples, time_step):
    dut = stability.closed_loop_spectral_radius(
        baxter, baxter.regressor, baxter.base, PAPER_GAINS, time_step, *samples
    )
    expected = dynamic.closed_loop_spectral_radius(PAPER, time_step)
    assert dut == pytest.approx(expected, rel=1e-12)


def test_spectral_radius_is_the_growth_of_the_iterated_loop(baxter, samples):
    """At 1 kHz the paper's gains diverge: iterate the two update equations (*)
    themselves at the worst sample; ||x_k||^(1/k) tends to the radius."""
    h = 1e-3
    rho, radii = stability.closed_loop_spectral_radius(
        baxter,
        baxter.regressor,
        baxter.base,
        PAPER_GAINS,
        h,
        *samples,
        return_all=True,
    )
    assert rho > 2
    k = int(np.argmax(radii))
    q, v, a = (x[k] for x in samples)
    context = baxter.plant.CreateDefaultContext()
    baxter.plant.SetPositions(context, q)
    Minv = np.linalg.inv(baxter.plant.CalcMassMatrix(context))
    S = baxter.base.reduce(baxter.regressor.slotine_li(q, v, v, a))
    K = stability.loop_damping(PAPER_GAINS)
    G = PAPER_GAINS.adaptation_gain
    rng = np.random.default_rng(0)
    e, dphi = rng.standard_normal(7), rng.standard_normal(S.shape[1])
    steps, log_growth = 400, 0.0
    for _ in range(steps):
        dphi = dphi - h * G * S.T @ e
        e = e + h * Minv @ (-K * e + S @ dphi)
        norm = np.hypot(np.linalg.norm(e), np.linalg.norm(dphi))
        log_growth += np.log(norm)
        e, dphi = e / norm, dphi / norm
    assert np.exp(log_growth / steps) == pytest.approx(rho, rel=0.02)


def test_default_gains_rule(baxter, samples):
    h = 5e-4
    dut = stability.default_gains(baxter, h, samples)
    K1, K2 = np.array(dut.K1), np.array(dut.K2)
    M = baxter.mass_matrix(baxter.q_ready)
    # K1 = 2 omega diag(M(q_ready)) for one omega
    omega = K1 / (2 * np.diag(M))
    np.testing.assert_allclose(omega, omega[0], rtol=1e-12)
    np.testing.assert_allclose(K2, stability.ROBUST_FRACTION * K1, rtol=1e-15)
    assert dut.boundary_layer == stability.BOUNDARY_LAYER
    # h lambda_max(M_r^-1 K) at q_ready is the rule's 0.4
    K = stability.loop_damping(dut)
    assert stability.damping_step_ratio(baxter, K, baxter.q_ready, h)[0] == (
        pytest.approx(stability.READY_DAMPING_STEP_RATIO, rel=1e-10)
    )
    # Gamma_d: stable, and half of a boundary that is real (2.1 x diverges)
    rho = stability.closed_loop_spectral_radius(
        baxter, baxter.regressor, baxter.base, dut, h, *samples
    )
    assert rho <= 1 + stability.RADIUS_TOLERANCE
    assert dut.adaptation_gain < stability.MAX_ADAPTATION_GAIN
    above = dataclasses.replace(dut, adaptation_gain=2.1 * dut.adaptation_gain)
    assert (
        stability.closed_loop_spectral_radius(
            baxter, baxter.regressor, baxter.base, above, h, *samples
        )
        > 1.01
    )
    # without a trajectory: the paper's Gamma_d
    assert stability.default_gains(baxter, h).adaptation_gain == 20.0


def test_unstable_damping_is_reported(baxter, samples):
    gains = dataclasses.replace(PAPER_GAINS, K1=[10 * k for k in PAPER_GAINS.K1])
    with pytest.raises(ValueError, match=r"damping step ratio .* \(must stay below 2"):
        stability.stable_adaptation_gain(baxter, gains, 5e-4, *samples)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(time_step=0.0), "time_step must be finite and > 0"),
        (dict(gains=ControlGains(K1=[1.0] * 6, K2=[0.0] * 6)), "must have 7 entries"),
        (dict(gains=ControlGains(K1=[-1.0] * 7, K2=[0.0] * 7)), "finite and > 0"),
    ],
)
def test_bad_input(baxter, samples, kwargs, message):
    args = dict(gains=PAPER_GAINS, time_step=5e-4) | kwargs
    with pytest.raises(ValueError, match=message):
        stability.closed_loop_spectral_radius(
            baxter,
            baxter.regressor,
            baxter.base,
            args["gains"],
            args["time_step"],
            *samples,
        )
