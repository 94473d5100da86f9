"""Issue 21's synthetic acceptance, on short logs (the 20-s figures come from
benchmarks/bench_identify_real.py and benchmarks/bench_identify_floor.py).

Each arm, each disturbance of real logs: every method within 1.5 % of the
base parameters (relative norm; scaled to the short log, see BOUND) and
within 1.3 sigma held-out, sigma being the RMS of the noise the held-out
torque actually carries (with 1 % spikes of 20 sigma that is 2.2 sigma of
the white part: no prediction can beat it), the cut-off chosen by
cross-validation. Colored noise is blocked (its Cramer-Rao floor on the
same log is above 1.5 %): there the test checks the floor's claim and that
drakeft stays within 2x of it.
"""

import numpy as np
import pytest

from drakeft.identification import IdentificationModel, identify
from drakeft.identification.synthetic import SyntheticConfig, simulate_log

DURATION = 8.0
#: The acceptance's 1.5 % holds on the benchmark's 20-s logs; an unbiased
#: fit's error scales as 1 / sqrt(duration), so these 8-s logs get
#: 1.5 % sqrt(20 / 8) = 2.4 % (before issue 21's fixes: stick-slip 4.7-12 %
#: and bursts 2.1-2.9 % on the 20-s logs, far outside it at 8 s).
BOUND = 0.015 * (20.0 / DURATION) ** 0.5
CASES = {
    "spikes": ({"spike_fraction": 0.01}, "huber"),
    "stick_slip": ({"stick_slip": 0.5}, None),
    "bursts": ({"drop_fraction": 0.3}, None),
}


def fit(Yr, y):
    """(theta, (Y^T Y)^-1) of least squares over (K, N, P) rows, scaled."""
    A = Yr.reshape(-1, Yr.shape[-1])
    d = np.linalg.norm(A, axis=0)
    G = (A / d).T @ (A / d)
    theta = np.linalg.solve(G, (A / d).T @ y.reshape(-1)) / d
    return theta, np.linalg.inv(G) / np.outer(d, d)


def whitened(t, Yr, e, cutoff):
    """Rows and noise through the inverse of synthetic's first-order colored
    noise filter (e_k - alpha_k e_k-1) / (1 - alpha_k): white noise."""
    alpha = np.exp(-2 * np.pi * cutoff * np.diff(t))
    scale = 1.0 / (1.0 - alpha)
    Yw = (Yr[1:] - alpha[:, None, None] * Yr[:-1]) * scale[:, None, None]
    ew = (e[1:] - alpha[:, None] * e[:-1]) * scale[:, None]
    return Yw, ew


@pytest.fixture(scope="module", params=["baxter", "panda"])
def model(request):
    return IdentificationModel(request.param)


def _scores(model, synthetic, robust=None):
    """(cut-off, {method: (base error, held-out RMSE / noise RMS)})."""
    dut = identify(synthetic.log, model.name, model=model, robust=robust)
    val = dut.validation_log
    rows = np.searchsorted(synthetic.log.t, val.t)
    noise = val.tau - synthetic.exact[3][rows]
    sigma = float(np.sqrt(np.mean(noise**2)))
    norm = np.linalg.norm(synthetic.theta_base)
    out = {
        name: (
            np.linalg.norm(m.fit.values - synthetic.theta_base) / norm,
            m.torque_rmse_overall / sigma,
        )
        for name, m in dut.methods.items()
    }
    return dut.smoothing, out


@pytest.mark.parametrize("case", list(CASES))
def test_every_method_meets_the_acceptance(model, case):
    change, robust = CASES[case]
    config = SyntheticConfig(duration=DURATION, **change)
    synthetic = simulate_log(model.name, config, model=model)
    smoothing, scores = _scores(model, synthetic, robust)
    assert smoothing["chosen_by"].startswith("blocked cross-validation")
    assert set(scores) == {"batch", "physical", "online"}
    for name, (err, rmse) in scores.items():
        assert err < BOUND, (case, name, err)
        assert rmse < 1.3, (case, name, rmse)
    stribeck = smoothing["stribeck"]["velocity_rad_s"]
    assert (stribeck is not None) == (case == "stick_slip"), stribeck


def test_colored_noise_is_blocked_by_its_floor_and_met_within_2x(model):
    """The Cramer-Rao floor (GLS with the noise's exact spectrum, on the exact
    regressor) is above 1.5 % on this log; drakeft's held-out RMSE is within
    1.3 sigma and its base error within 2x the floor's expectation."""
    config = SyntheticConfig(duration=DURATION, tau_noise_cutoff=10.0)
    synthetic = simulate_log(model.name, config, model=model)
    q, v, a, tau = synthetic.exact
    t = synthetic.log.t
    k = int(np.searchsorted(t, t[0] + 0.7 * (t[-1] - t[0])))
    Yr = model.base_regressor_batch(q[:k], v[:k], a[:k])
    Yw, ew = whitened(t[:k], Yr, synthetic.log.tau[:k] - tau[:k], 10.0)
    _, Gw = fit(Yw, Yw @ synthetic.theta_base + ew)
    norm = np.linalg.norm(synthetic.theta_base)
    floor = np.sqrt(np.mean(ew * ew) * np.trace(Gw)) / norm
    assert floor > 0.015, floor
    _, scores = _scores(model, synthetic)
    for name, (err, rmse) in scores.items():
        assert err < 2.0 * floor, (name, err, floor)
        assert rmse < 1.3, (name, rmse)


def test_validate_log_of_another_trajectory_with_stick_slip(model):
    """Identified on one trajectory, scored on another of the same arm (with
    stick-slip, so the Stribeck term must travel to the other log's score):
    every method within 1.3 sigma, far better than the nominal URDF."""
    config = SyntheticConfig(duration=DURATION, stick_slip=0.5)
    first = simulate_log(model.name, config, model=model)
    config2 = SyntheticConfig(duration=DURATION, stick_slip=0.5, trajectory_seed=1)
    second = simulate_log(model.name, config2, model=model)
    dut = identify(first.log, model.name, model=model, validate_log=second.log)
    sigma = float(np.sqrt(np.mean((second.log.tau - second.exact[3]) ** 2)))
    nominal = dut.other_log["nominal"]["torque_rmse_overall"]
    for name, m in dut.methods.items():
        rmse = m.validation_log["torque_rmse_overall"]
        assert rmse < 1.3 * sigma, (name, rmse / sigma)
        assert rmse < 0.5 * nominal, (name, rmse, nominal)
