"""The FT closed loop at the robot's own control rate (issue 14, item 1).

Baxter, the paper's gains (K1, K2, Gamma_d = 20, delta = 2), noise-free,
Phi_hat(0) = 0, the dynamic experiment of drakeft.experiments.dynamic built by
make_dynamic_diagram with dataclasses.replace(config, time_step=h). Parts:

- ``runs``: 30-s runs, explicit at 2 kHz (the reproduction), sample-rate-aware
  at 1 kHz and 500 Hz, and at 500 Hz with a nominal prior (M_hat from the URDF's
  inertias instead of the estimator's target; Phi_hat(0) = 0 still);
- ``radius``: the sampled closed loop's spectral radius along the trajectory
  (drakeft.experiments.dynamic.closed_loop_spectral_radius) for both schemes,
  with the exact inertia and with the floor alone;
- ``sweep``: the lowest stable rate (10-s runs) without and with the prior, and
  the largest stable K1 scale at 500 Hz;
- ``transient``: why 500 Hz fails without a prior: the spectral radius of the
  loop frozen at the states the run actually visits, with the M_hat the
  controller actually used (M(q; Q B_c) + floor), against the true M.

The controller options are fields of the experiment's AdaptiveFiniteTime
config (``discretization``, ``inertia_floor``, ``nominal_inertia: urdf`` for
the nominal prior), so every run is a plain DynamicExperimentConfig.

Run: python benchmarks/rate_study.py [--parts runs,radius,sweep,transient]
     [--json FILE] [--duration 30] [--sweep-duration 10] [--transient-duration 0.1]
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import time
from pathlib import Path

import numpy as np

import drakeft.experiments.dynamic as dyn
from drakeft.laws import ft_sampled_closed_loop_matrix
from drakeft.online.controllers import AdaptiveFiniteTimeController


def config_at(h: float, duration: float, **overrides) -> dyn.DynamicExperimentConfig:
    """The paper config (diagrams/dynamic_estimation.yaml) at control period
    ``h``; the estimator period stays 4 ms where it is a multiple of h, else 4 h."""
    base = dyn.load_dynamic_config()
    est = base.estimator.time_step
    if abs(est / h - round(est / h)) > 1e-9:
        est = 4 * h
    return dataclasses.replace(
        base,
        time_step=h,
        duration=duration,
        estimator=dataclasses.replace(base.estimator, time_step=est),
        **overrides,
    )


def ft_config(
    config, discretization, prior=False, k1_scale=1.0, floor=None
) -> dyn.DynamicExperimentConfig:
    """``config`` with the FT controller's options: ``prior``: M_hat from the
    URDF's inertias (nominal_inertia "urdf"); ``floor``: inertia_floor (None:
    the config's, 1/2); K1 scaled by ``k1_scale``."""
    options = dict(discretization=discretization)
    if discretization == "sample_rate_aware" and floor is not None:
        options["inertia_floor"] = floor
    if prior:
        options["nominal_inertia"] = "urdf"
    config = dataclasses.replace(
        config, controller=dataclasses.replace(config.controller, **options)
    )
    if k1_scale != 1.0:
        K1 = dyn.resolve_gains(config, dyn.robot_of(config)).K1
        config = dataclasses.replace(config, K1=(k1_scale * K1).tolist())
    return config


def run(h, duration, discretization, prior=False, k1_scale=1.0, floor=None) -> dict:
    """One run; see ft_config for the options."""
    config = ft_config(config_at(h, duration), discretization, prior, k1_scale, floor)
    simulators = []
    t0 = time.perf_counter()
    try:
        m = dyn.run_dynamic_experiment(config, monitor=simulators.append).metrics
        rmse = m["tracking_rmse_overall"]
        out = dict(
            stable=bool(
                "diverged" not in m
                and rmse is not None
                and np.isfinite(rmse)
                and rmse < 1e-2
            ),
            final_rel_error=m["final_rel_error"],
            tracking_rmse=rmse,
            saturation_clips=m["saturation_clips"],
            num_outside_tolerance=m["num_outside_tolerance"],
        )
        if "diverged" in m:  # stopped by the run's divergence monitor
            out["diverged"] = str(m["diverged"])[:80]
            out["diverged_at_s"] = m["sim_time_s"]
    except (RuntimeError, ValueError) as e:  # NaN actuation / state
        out = dict(stable=False, error=str(e).splitlines()[0][:80])
    fallbacks = None
    if simulators:
        controller = simulators[0].get_system().GetSubsystemByName("controller")
        fallbacks = controller.law.floor_fallbacks
    out.update(
        rate_hz=round(1 / h, 3),
        discretization=discretization,
        prior=prior,
        k1_scale=k1_scale,
        inertia_floor=floor,
        duration=duration,
        floor_fallbacks=fallbacks,
        wall_s=time.perf_counter() - t0,
    )
    print("  ", json.dumps(out), flush=True)
    return out


def part_runs(duration):
    print(f"{duration:g}-s runs:")
    r = dict(
        explicit_2kHz=run(5e-4, duration, "explicit"),
        sample_rate_aware_1kHz=run(1e-3, duration, "sample_rate_aware"),
        sample_rate_aware_500Hz=run(2e-3, duration, "sample_rate_aware"),
        sample_rate_aware_500Hz_prior=run(2e-3, duration, "sample_rate_aware", True),
    )
    base = r["explicit_2kHz"].get("tracking_rmse")
    for v in r.values():
        if v.get("tracking_rmse") is not None and base:
            v["rmse_ratio_to_2kHz_explicit"] = v["tracking_rmse"] / base
    return r


RADIUS_VARIANTS = (
    ("explicit", dict()),
    ("sample_rate_aware_exact_inertia", dict(discretization="sample_rate_aware")),
    ("sample_rate_aware_exact_inertia_no_floor",
     dict(discretization="sample_rate_aware", inertia_floor=0.0)),
    ("sample_rate_aware_floor_only",
     dict(discretization="sample_rate_aware", inertia="none")),
)  # fmt: skip


def part_radius(rates=(5e-4, 1e-3, 2e-3, 4e-3, 8e-3),
                scales=(0.1, 0.5, 1, 1.25, 1.5, 2, 4, 8, 16), num=100):  # fmt: skip
    print("spectral radius along the trajectory:")
    config = dyn.load_dynamic_config()
    K1 = dyn.resolve_gains(config, dyn.robot_of(config)).K1
    out = {}
    for h in rates:
        row = {
            label: dyn.closed_loop_spectral_radius(config, h, num=num, **kw)
            for label, kw in RADIUS_VARIANTS
        }
        out[f"{1 / h:g}Hz"] = row
        print(f"   {1 / h:6g} Hz " + json.dumps(row))
    for label, kw in RADIUS_VARIANTS:
        by_scale = {}
        for s in scales:
            c = dataclasses.replace(config, K1=(s * K1).tolist())
            by_scale[s] = dyn.closed_loop_spectral_radius(c, 2e-3, num=num, **kw)
        out[f"500Hz_{label}_by_K1_scale"] = by_scale
        print(f"   500 Hz, {label}, by K1 scale: " + json.dumps(by_scale))
    return out


def part_sweep(duration=10.0):
    print(f"rate and K1-scale sweeps ({duration:g}-s runs):")
    out = dict(no_prior=[], prior=[], k1_scale_500Hz_prior=[], k1_scale_500Hz=[])
    for h in (1e-3, 1.25e-3, 1.4e-3, 1.5e-3, 2e-3):
        out["no_prior"].append(run(h, duration, "sample_rate_aware"))
    for h in (2e-3, 2.25e-3, 2.5e-3):
        out["prior"].append(run(h, duration, "sample_rate_aware", True))
    for s in (0.5, 0.25, 0.1):
        out["k1_scale_500Hz"].append(run(2e-3, duration, "sample_rate_aware", False, s))
    for s in (1.25, 1.5, 2.0):
        out["k1_scale_500Hz_prior"].append(
            run(2e-3, duration, "sample_rate_aware", True, s)
        )
    out["k1_scale_500Hz_prior_no_floor"] = []
    for s in (1.0, 2.0, 4.0, 8.0):
        out["k1_scale_500Hz_prior_no_floor"].append(
            run(2e-3, duration, "sample_rate_aware", True, s, floor=0.0)
        )
    return out


class SampledLoop:
    """The actual sampled closed loop as a map z_k -> z_k+1, z = [q; qdot;
    Phi_hat]: the controller's step (drakeft.online, with the target Q B_c and
    the reference at t_k held) and Drake's fixed-step integration of the
    continuous plant under the held (saturated) torque over h, as in the
    experiment. Its Jacobian by central differences includes everything the
    frozen analysis leaves out (C, the state dependence of S_r (Phi_hat - Phi)
    far from Phi_hat = Phi, the lagged robust gain, the integrator)."""

    def __init__(self, config, law):
        from pydrake.systems.analysis import (
            ApplySimulatorConfig,
            Simulator,
            SimulatorConfig,
        )

        model = dyn.robot_of(config).model
        plant = model.make_plant(0.0)
        self.plant, self.law, self.h = plant, law, config.time_step
        self.sim = Simulator(plant)
        ApplySimulatorConfig(
            SimulatorConfig(integration_scheme=config.integration_scheme,
                            max_step_size=self.h, use_error_control=False,
                            publish_every_time_step=False), self.sim)  # fmt: skip
        self.context = self.sim.get_mutable_context()
        self.port = plant.get_actuation_input_port()
        self.effort = np.asarray(model.effort_limit, float)
        self.saturate = config.saturate

    def step(self, z, xd, qdd_d, qb):
        n = self.plant.num_positions()
        x = np.ascontiguousarray(z[: 2 * n])
        phi = np.array(z[2 * n :])
        tau = np.empty(n)
        self.law.step(x, xd, qdd_d, qb, phi, tau, self.h)
        if self.saturate:
            tau = np.clip(tau, -self.effort, self.effort)
        self.context.SetTime(0.0)
        self.plant.SetPositionsAndVelocities(self.context, x)
        self.port.FixValue(self.context, tau)
        self.sim.Initialize()
        self.sim.AdvanceTo(self.h)
        return np.concatenate([self.plant.GetPositionsAndVelocities(self.context), phi])

    def radius(self, z, xd, qdd_d, qb, rel=1e-7):
        m = z.shape[0]
        J = np.empty((m, m))
        for j in range(m):
            dz = np.zeros(m)
            dz[j] = rel * max(1.0, abs(z[j]))
            J[:, j] = (self.step(z + dz, xd, qdd_d, qb)
                       - self.step(z - dz, xd, qdd_d, qb)) / (2 * dz[j])  # fmt: skip
        return float(np.abs(np.linalg.eigvals(J)).max())


def part_transient(h=2e-3, duration=0.1, prior=False):
    """Over the first ``duration`` s of the run: the spectral radius of the
    frozen linear analysis at the visited states with the controller's own
    M_hat, and that of the actual sampled loop linearized there (SampledLoop)."""
    from pydrake.systems.analysis import (
        ApplySimulatorConfig,
        Simulator,
        SimulatorConfig,
    )

    label = "with" if prior else "without"
    print(f"transient at {1 / h:g} Hz {label} prior:")
    config = ft_config(config_at(h, duration, log_period=h), "sample_rate_aware", prior)
    robot = dyn.robot_of(config)
    settings = dyn.flat_settings(config)
    mu = config.controller.inertia_floor
    diagram, parts = dyn.make_dynamic_diagram(config)
    sim = Simulator(diagram)
    ApplySimulatorConfig(
        SimulatorConfig(integration_scheme=config.integration_scheme,
                        max_step_size=h, use_error_control=False,
                        publish_every_time_step=False), sim)  # fmt: skip
    sim.Initialize()
    with contextlib.suppress(RuntimeError, ValueError):
        sim.AdvanceTo(duration)
    fallbacks = parts.controller.law.floor_fallbacks
    law = AdaptiveFiniteTimeController(
        parts.regressor, parts.base, K1=settings.K1, K2=settings.K2,
        adaptation_gain=settings.adaptation_gain, lambda_=settings.lambda_,
        time_step=h, robust=settings.robust_term,
        boundary_layer=settings.boundary_layer, leakage=settings.leakage,
        discretization="sample_rate_aware", inertia_floor=mu,
        nominal_parameters=robot.phi_r if prior else None)  # fmt: skip
    loop = SampledLoop(config, law)
    plant = robot.model.plant
    context = plant.CreateDefaultContext()
    ctx = sim.get_context()

    def log(name):
        d = parts[name].FindLog(ctx)
        return d.sample_times(), d.data().T

    t, x = log("state_log")
    _, xd = log("desired_log")
    _, qb = log("estimate_log")
    _, phi = log("parameter_log")
    k = min(len(t), len(xd), len(qb), len(phi))
    n = plant.num_positions()
    K1, K2 = np.asarray(settings.K1), np.asarray(settings.K2)
    rows = []
    for i in range(0, k, 2):
        q, v = x[i, :n], x[i, n:]
        err = float(np.abs(q - xd[i, :n]).max())
        if not (np.all(np.isfinite(x[i])) and err < 1.0):
            break
        _, _, qdd_d = parts.excitation.evaluate(t[i])
        _, v_r, vdot_r, e_s = law.errors(q, v, xd[i, :n], xd[i, n:], qdd_d)
        q_m, v_m, v_rm = q + h / 2 * v, v + h / 2 * vdot_r, v_r + h / 2 * vdot_r
        S = parts.base.reduce(parts.regressor.slotine_li(q_m, v_m, v_rm, vdot_r))
        plant.SetPositions(context, q_m)
        M = plant.CalcMassMatrix(context)
        M_hat = law.inertia(q_m, robot.phi_r if prior else qb[i])
        floor = mu * h * np.diag(K1)
        if np.linalg.eigvalsh(M_hat + floor)[0] <= 0:
            M_hat = np.zeros_like(M)  # the controller's fallback: floor alone
        D = K1 + K2 / max(np.linalg.norm(e_s), settings.boundary_layer)
        A = ft_sampled_closed_loop_matrix(
            M, S, D, settings.adaptation_gain, h, "sample_rate_aware",
            inertia_model=M_hat, inertia_floor=mu, floor_damping=K1)  # fmt: skip
        z = np.concatenate([x[i], phi[i]])
        rows.append(dict(
            t=float(t[i]), max_abs_error=err,
            floor_alone=bool(not M_hat.any()),
            frozen_radius=float(np.abs(np.linalg.eigvals(A)).max()),
            sampled_loop_radius=loop.radius(z, xd[i], qdd_d, qb[i])))  # fmt: skip
        print("   " + json.dumps({a: round(b, 4) if isinstance(b, float) else b
                                  for a, b in rows[-1].items()}))  # fmt: skip
    return dict(floor_fallbacks=fallbacks, rows=rows)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--parts", default="runs,radius,sweep,transient")
    parser.add_argument("--duration", type=float, default=30.0,
                        help="length of the 'runs' part's runs (s)")  # fmt: skip
    parser.add_argument("--sweep-duration", type=float, default=10.0)
    parser.add_argument("--transient-duration", type=float, default=0.1)
    parser.add_argument("--json", help="write the results here")
    args = parser.parse_args(argv)
    parts = args.parts.split(",")
    unknown = set(parts) - {"runs", "radius", "sweep", "transient"}
    if unknown:
        raise SystemExit(f"unknown parts {sorted(unknown)}")
    results = {}
    if "runs" in parts:
        results["runs"] = part_runs(args.duration)
    if "radius" in parts:
        results["radius"] = part_radius()
    if "sweep" in parts:
        results["sweep"] = part_sweep(args.sweep_duration)
    if "transient" in parts:
        d = args.transient_duration
        results["transient_500Hz_no_prior"] = part_transient(duration=d, prior=False)
        results["transient_500Hz_prior"] = part_transient(duration=d, prior=True)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
