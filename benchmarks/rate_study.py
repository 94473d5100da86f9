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

The controller option is passed by wrapping the builder's controller class
(until the experiment config carries ``discretization``).

Run: python benchmarks/rate_study.py [--parts runs,radius,sweep,transient]
     [--json FILE] [--duration 30]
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
from drakeft.systems.controllers import AdaptiveFiniteTimeController


@contextlib.contextmanager
def controller_options(**options):
    """Builds the experiment's FT controller with extra constructor options."""
    original = dyn.AdaptiveFiniteTimeController
    made = []

    def make(*args, **kwargs):
        c = AdaptiveFiniteTimeController(*args, **{**kwargs, **options})
        made.append(c)
        return c

    dyn.AdaptiveFiniteTimeController = make
    try:
        yield made
    finally:
        dyn.AdaptiveFiniteTimeController = original


def config_at(h: float, duration: float, **overrides) -> dyn.DynamicExperimentConfig:
    base = dyn.DynamicExperimentConfig()
    est = base.estimator_time_step
    if abs(est / h - round(est / h)) > 1e-9:
        est = 4 * h
    return dataclasses.replace(
        base, time_step=h, duration=duration, estimator_time_step=est, **overrides
    )


def run(h, duration, discretization, prior=False, k1_scale=1.0, floor=None) -> dict:
    """One run; ``prior``: M_hat from the URDF's inertias (nominal_parameters);
    ``floor``: inertia_floor (None: the controller's default, 1/2)."""
    config = config_at(h, duration)
    if k1_scale != 1.0:
        config = dataclasses.replace(config, K1=[k1_scale * k for k in config.K1])
    options = dict(discretization=discretization)
    if discretization == "sample_rate_aware" and floor is not None:
        options["inertia_floor"] = floor
    if prior:
        options["nominal_parameters"] = dyn._model(config).phi_r
    t0 = time.perf_counter()
    with controller_options(**options) as made:
        try:
            m = dyn.run_dynamic_experiment(config).metrics
            out = dict(
                stable=bool(
                    np.isfinite(m["tracking_rmse_overall"])
                    and m["tracking_rmse_overall"] < 1e-2
                ),  # fmt: skip
                final_rel_error=m["final_rel_error"],
                tracking_rmse=m["tracking_rmse_overall"],
                saturation_clips=m["saturation_clips"],
                num_outside_tolerance=m["num_outside_tolerance"],
            )
        except (RuntimeError, ValueError) as e:  # NaN actuation / state
            out = dict(stable=False, error=str(e).splitlines()[0][:80])
    out.update(
        rate_hz=round(1 / h, 3),
        discretization=discretization,
        prior=prior,
        k1_scale=k1_scale,
        inertia_floor=floor,
        duration=duration,
        floor_fallbacks=made[0].law.floor_fallbacks if made else None,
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
    base = r["explicit_2kHz"]["tracking_rmse"]
    for v in r.values():
        if v.get("tracking_rmse") is not None and base:
            v["rmse_ratio_to_2kHz_explicit"] = v["tracking_rmse"] / base
    return r


def part_radius():
    print("spectral radius along the trajectory:")
    config = dyn.DynamicExperimentConfig()
    out = {}
    for h in (5e-4, 1e-3, 2e-3, 4e-3, 8e-3):
        row = dict(
            explicit=dyn.closed_loop_spectral_radius(config, h),
            sample_rate_aware_exact_inertia=dyn.closed_loop_spectral_radius(
                config, h, discretization="sample_rate_aware"
            ),
            sample_rate_aware_exact_inertia_no_floor=dyn.closed_loop_spectral_radius(
                config, h, discretization="sample_rate_aware", inertia_floor=0.0
            ),
            sample_rate_aware_floor_only=dyn.closed_loop_spectral_radius(
                config, h, discretization="sample_rate_aware", inertia="none"
            ),
        )
        out[f"{1 / h:g}Hz"] = row
        print(f"   {1 / h:6g} Hz " + json.dumps(row))
    for label, kw in (
        ("explicit", dict()),
        ("sample_rate_aware_exact_inertia",
         dict(discretization="sample_rate_aware")),
        ("sample_rate_aware_exact_inertia_no_floor",
         dict(discretization="sample_rate_aware", inertia_floor=0.0)),
        ("sample_rate_aware_floor_only",
         dict(discretization="sample_rate_aware", inertia="none")),
    ):  # fmt: skip
        scales = {}
        for s in (0.1, 0.5, 1, 1.25, 1.5, 2, 4, 8, 16):
            c = dataclasses.replace(config, K1=[s * k for k in config.K1])
            scales[s] = dyn.closed_loop_spectral_radius(c, 2e-3, **kw)
        out[f"500Hz_{label}_by_K1_scale"] = scales
        print(f"   500 Hz, {label}, by K1 scale: " + json.dumps(scales))
    return out


def part_sweep():
    print("rate and K1-scale sweeps (10-s runs):")
    out = dict(no_prior=[], prior=[], k1_scale_500Hz_prior=[], k1_scale_500Hz=[])
    for h in (1e-3, 1.25e-3, 1.4e-3, 1.5e-3, 2e-3):
        out["no_prior"].append(run(h, 10.0, "sample_rate_aware"))
    for h in (2e-3, 2.25e-3, 2.5e-3):
        out["prior"].append(run(h, 10.0, "sample_rate_aware", True))
    for s in (0.5, 0.25, 0.1):
        out["k1_scale_500Hz"].append(run(2e-3, 10.0, "sample_rate_aware", False, s))
    for s in (1.25, 1.5, 2.0):
        out["k1_scale_500Hz_prior"].append(
            run(2e-3, 10.0, "sample_rate_aware", True, s)
        )
    out["k1_scale_500Hz_prior_no_floor"] = []
    for s in (1.0, 2.0, 4.0, 8.0):
        out["k1_scale_500Hz_prior_no_floor"].append(
            run(2e-3, 10.0, "sample_rate_aware", True, s, floor=0.0)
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
        from pydrake.multibody.plant import MultibodyPlant
        from pydrake.systems.analysis import (
            ApplySimulatorConfig,
            Simulator,
            SimulatorConfig,
        )

        from drakeft.models import add_baxter

        plant = MultibodyPlant(0.0)
        add_baxter(plant)
        plant.Finalize()
        self.plant, self.law, self.h = plant, law, config.time_step
        self.sim = Simulator(plant)
        ApplySimulatorConfig(
            SimulatorConfig(integration_scheme=config.integration_scheme,
                            max_step_size=self.h, use_error_control=False,
                            publish_every_time_step=False), self.sim)  # fmt: skip
        self.context = self.sim.get_mutable_context()
        self.port = plant.get_actuation_input_port()
        self.effort = np.array([
            plant.get_joint_actuator(i).effort_limit()
            for i in plant.GetJointActuatorIndices()])  # fmt: skip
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
    label = "with" if prior else "without"
    print(f"transient at {1 / h:g} Hz {label} prior:")
    config = config_at(h, duration, log_period=h)
    model = dyn._model(config)
    plant = model.plant
    context = plant.CreateDefaultContext()
    from pydrake.systems.analysis import (
        ApplySimulatorConfig,
        Simulator,
        SimulatorConfig,
    )

    options = dict(discretization="sample_rate_aware")
    if prior:
        options["nominal_parameters"] = model.phi_r
    with controller_options(**options) as made:
        diagram, parts = dyn.make_dynamic_diagram(config)
        sim = Simulator(diagram)
        ApplySimulatorConfig(
            SimulatorConfig(integration_scheme=config.integration_scheme,
                            max_step_size=h, use_error_control=False,
                            publish_every_time_step=False), sim)  # fmt: skip
        sim.Initialize()
        with contextlib.suppress(RuntimeError, ValueError):
            sim.AdvanceTo(duration)
    fallbacks = made[0].law.floor_fallbacks
    law = AdaptiveFiniteTimeController(
        model.regressor, model.base, K1=config.K1, K2=config.K2,
        adaptation_gain=config.adaptation_gain, lambda_=config.lambda_,
        time_step=h, boundary_layer=config.boundary_layer, **options).law  # fmt: skip
    loop = SampledLoop(config, law)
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
    K1, K2 = np.asarray(config.K1), np.asarray(config.K2)
    excitation = parts["excitation"]
    rows = []
    for i in range(0, k, 2):
        q, v = x[i, :n], x[i, n:]
        err = float(np.abs(q - xd[i, :n]).max())
        if not (np.all(np.isfinite(x[i])) and err < 1.0):
            break
        _, _, qdd_d = excitation.evaluate(t[i])
        _, v_r, vdot_r, e_s = law.errors(q, v, xd[i, :n], xd[i, n:], qdd_d)
        q_m, v_m, v_rm = q + h / 2 * v, v + h / 2 * vdot_r, v_r + h / 2 * vdot_r
        S = model.base.reduce(model.regressor.slotine_li(q_m, v_m, v_rm, vdot_r))
        plant.SetPositions(context, q_m)
        M = plant.CalcMassMatrix(context)
        M_hat = law.inertia(q_m, model.phi_r if prior else qb[i])
        mu = 0.5  # the controller's default inertia_floor
        floor = mu * h * np.diag(K1)
        if np.linalg.eigvalsh(M_hat + floor)[0] <= 0:
            M_hat = np.zeros_like(M)  # the controller's fallback: floor alone
        D = K1 + K2 / max(np.linalg.norm(e_s), config.boundary_layer)
        A = ft_sampled_closed_loop_matrix(
            M, S, D, config.adaptation_gain, h, "sample_rate_aware",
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
    parser.add_argument("--duration", type=float, default=30.0)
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
        results["sweep"] = part_sweep()
    if "transient" in parts:
        results["transient_500Hz_no_prior"] = part_transient(prior=False)
        results["transient_500Hz_prior"] = part_transient(prior=True)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
