"""The floor of issue 21's synthetic acceptance: what the data of each case
allows, independent of drakeft's smoothing.

For each case of benchmarks/bench_identify_real.py (the same logs), the base
parameters are fitted on the identification part (the first 70 % of the
duration) with the *exact* regressor (the noise-free q, v, a of the
simulation) and the log's own disturbed torque:

- ``OLS`` (one draw): least squares on every sample, so the only error is
  the torque noise's (and, for stick-slip, the model's: a tanh Coulomb term);
- ``GLS`` (one draw; colored case only): the same after prewhitening with the
  noise's exact first-order low-pass (e_k - alpha_k e_(k-1), weighted by
  1 / (1 - alpha_k)): the best linear unbiased estimate, the Cramer-Rao bound
  of Gaussian noise of that spectrum;
- ``expected``: the expected relative error of that estimate,
  sqrt(trace(Cov)) / ||theta*||, Cov = s^2 (Y'^T Y')^-1 from the whitened
  rows (one draw can be luckier or unluckier than this).

- with ``--draws D`` (colored case): OLS and GLS over D new draws of the same
  colored noise on the same stamps and exact regressor, the RMS of their
  relative errors (is prewhitening worth anything? only if GLS << OLS);
- with ``--identify``: drakeft's own figure on the same log (identify, all
  methods; Huber for the spikes), next to the floor.

A target below ``expected`` cannot be met by any unbiased estimator on that
log; drakeft's figure should be compared with it, not with 0.

    PYTHONPATH=$PWD python benchmarks/bench_identify_floor.py [--robots baxter]
        [--draws 20] [--identify]
"""

import argparse

import numpy as np

from drakeft.identification import IdentificationModel
from drakeft.identification.synthetic import SyntheticConfig, simulate_log

CASES = {
    "clean (white)": {},
    "colored noise (10 Hz)": {"tau_noise_cutoff": 10.0},
    "1 % spikes of 20 sigma": {"spike_fraction": 0.01},
    "stick-slip (+50 %)": {"stick_slip": 0.5},
    "30 % dropped in bursts": {"drop_fraction": 0.3},
}


def fit(Yr: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(theta, (Y^T Y)^-1) of least squares over (K, N, P) rows, Jacobi-scaled."""
    A = Yr.reshape(-1, Yr.shape[-1])
    b = y.reshape(-1)
    d = np.sqrt(np.maximum((A * A).sum(axis=0), 1e-300))
    As = A / d
    G = As.T @ As
    theta = np.linalg.solve(G, As.T @ b) / d
    return theta, np.linalg.inv(G) / np.outer(d, d)


def whitened(t, Yr, e, cutoff):
    """Rows and noise prewhitened by the first-order low-pass of synthetic's
    colored noise (alpha_k = exp(-2 pi f_c h_k)), each row over (1 - alpha_k)."""
    h = np.diff(t)
    alpha = np.exp(-2 * np.pi * cutoff * h)
    scale = 1.0 / (1.0 - alpha)
    Yw = (Yr[1:] - alpha[:, None, None] * Yr[:-1]) * scale[:, None, None]
    ew = (e[1:] - alpha[:, None] * e[:-1]) * scale[:, None]
    return Yw, ew


def colored_noise(t, shape, cutoff, sigma, rng):
    """synthetic._disturbed's colored noise: white noise through a first-order
    low-pass of ``cutoff`` (Hz) on the stamps t, centred, scaled to sigma."""
    white = rng.standard_normal(shape)
    alpha = np.exp(-2 * np.pi * cutoff * np.diff(t, prepend=t[0]))
    out = np.empty_like(white)
    state = white[0]
    for k in range(shape[0]):
        state = alpha[k] * state + (1.0 - alpha[k]) * white[k]
        out[k] = state
    out -= out.mean(axis=0)
    return sigma * out / out.std(axis=0)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", default="baxter,panda")
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--draws", type=int, default=0)
    parser.add_argument("--identify", action="store_true")
    args = parser.parse_args()
    print("| robot | case | estimator (exact regressor) | base error (draw) "
          "| expected error |")  # fmt: skip
    print("|---|---|---|---|---|")
    for robot in args.robots.split(","):
        model = IdentificationModel(robot)
        for case, change in CASES.items():
            config = SyntheticConfig(duration=args.duration, **change)
            s = simulate_log(robot, config, model=model)
            q, v, a, tau = s.exact
            t = s.log.t
            k = int(np.searchsorted(t, t[0] + 0.7 * (t[-1] - t[0])))
            Yr = model.base_regressor_batch(q[:k], v[:k], a[:k])
            y = s.log.tau[:k]
            e = y - tau[:k]  # the noise (colored, spikes) the log carries
            norm = np.linalg.norm(s.theta_base)
            theta, Ginv = fit(Yr, y)
            # expected error of OLS under the noise's own covariance is
            # reported only where the noise is white (per joint variance)
            s2 = float(np.mean(e * e))
            rows = [("OLS", theta, np.sqrt(s2 * np.trace(Ginv)))]
            if config.tau_noise_cutoff > 0:
                Yw, ew = whitened(t[:k], Yr, e, config.tau_noise_cutoff)
                yw = Yw @ s.theta_base + ew
                theta_w, Gw = fit(Yw, yw)
                # Also include the model residual (none here: exact model)
                sw2 = float(np.mean(ew * ew))
                rows = [
                    ("OLS", theta, np.nan),
                    ("GLS (Cramer-Rao)", theta_w, np.sqrt(sw2 * np.trace(Gw))),
                ]
            if config.tau_noise_cutoff > 0 and args.draws:
                rng = np.random.default_rng(123)
                e_ols, e_gls = [], []
                for _ in range(args.draws):
                    noise = colored_noise(
                        s.log.t, s.log.tau.shape, config.tau_noise_cutoff,
                        config.tau_noise, rng,
                    )[:k]  # fmt: skip
                    y_d = Yr @ s.theta_base + noise
                    e_ols.append(fit(Yr, y_d)[0])
                    Yw, ew = whitened(t[:k], Yr, noise, config.tau_noise_cutoff)
                    e_gls.append(fit(Yw, Yw @ s.theta_base + ew)[0])
                for name, ths in (("OLS", e_ols), ("GLS", e_gls)):
                    errs = [np.linalg.norm(x - s.theta_base) / norm for x in ths]
                    rms = 100 * float(np.sqrt(np.mean(np.square(errs))))
                    rows.append((f"{name}, RMS of {args.draws} draws", None, rms))
            if args.identify:
                from drakeft.identification import identify

                dut = identify(
                    s.log, robot, model=model,
                    robust="huber" if config.spike_fraction else None,
                )  # fmt: skip
                for m_name, m in dut.methods.items():
                    rows.append((f"drakeft {m_name}", m.fit.values, np.nan))
            for name, th, expected in rows:
                if th is None:  # a Monte-Carlo row: expected is the RMS in %
                    print(f"| {robot} | {case} | {name} | - | {expected:.2f} % |")
                    continue
                err = np.linalg.norm(th - s.theta_base) / norm
                print(
                    f"| {robot} | {case} | {name} | {100 * err:.2f} % | "
                    f"{100 * expected / norm:.2f} % |",
                    flush=True,
                )


if __name__ == "__main__":
    main()
