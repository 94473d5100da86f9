"""The natural adaptive law as the dynamic experiment's whole-arm controller
(issue 23 item 2): the Lyapunov check in its discrete form, and the tracking and
estimation figures of a config.

For each gamma (``--gamma``, several allowed) it builds the config's diagram
(``controller: !NaturalAdaptive``, drakeft.experiments.dynamic), simulates it
in chunks of ``--check-period`` s and at the end of every chunk t_k reads

- V_k = s^T M(q) s / 2 + gamma sum_i d(P_i || P_hat_i), with M from
  MultibodyPlant.CalcMassMatrix (the numerics plant: the oracle), P_i the true
  pseudo-inertias of the plant's links and P_hat_i the controller's state;
- W_k = sum_j h s_j^T K s_j, the energy the damping dissipated (the block's
  own accumulator);
- with declared friction or armature (the controller's joint terms), V_k also
  has gamma_f sum_j d(theta_j || theta_hat_j) (d(x || y) = x/y - log(x/y) - 1,
  theta the plant's values) and M + diag(armature) in place of M; V + W <= V_0
  then (the plant's friction dissipates on top of K);

and reports: the number of chunks in which V increased, max_k (V_k + W_k -
V_0) / V_0 (<= 0 up to the sampling error of the zero-order hold: the
continuous law has V + W = V_0 exactly), V_end / V_0, the smallest
pseudo-inertia eigenvalue seen, the tracking RMSE over t >= 5 s (the
experiment's window; its second half for shorter runs) and the relative error
of the base parameters base.project(Phi(P_hat)) at the end.

Run (figures in docs/natural.md):

    python benchmarks/natural_controller.py diagrams/natural_baxter.yaml \\
        --duration 10 --gamma 0.5 2 5
    python benchmarks/natural_controller.py diagrams/natural_friction_baxter.yaml \\
        --joint-gain-ratio 0.001 0.01 0.1

``--joint-gain-ratio`` sets gamma_f / gamma (drakeft.experiments.dynamic.blocks.
NATURAL_JOINT_GAIN_RATIO) for each run; the joint-term columns give the
estimates' relative error ||theta_hat - theta|| / ||theta|| and the smallest
theta_hat seen.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np
from pydrake.systems.analysis import Simulator

from drakeft.configs import load_config
from drakeft.experiments.dynamic import blocks
from drakeft.experiments.dynamic.build import make_dynamic_diagram
from drakeft.online.natural import natural_lyapunov, pseudo_inertia
from drakeft.online.natural_joint_terms import NaturalJointTerms


def run(config, check_period: float) -> dict:
    diagram, parts = make_dynamic_diagram(config)
    sim = Simulator(diagram)
    root = sim.get_mutable_context()
    plant, inst = parts.plant, parts.instance
    q0, v0, _ = parts.excitation.evaluate(0.0)
    q0 = np.where(np.abs(q0) < 1e-12, 0.0, q0)
    v0 = np.where(np.abs(v0) < 1e-12, 0.0, v0)
    pc = plant.GetMyMutableContextFromRoot(root)
    plant.SetPositions(pc, inst, q0)
    plant.SetVelocities(pc, inst, v0)
    ctrl = parts.controller
    num = parts.numerics_plant
    nc = num.CreateDefaultContext()
    n = parts.robot.num_joints
    P_true = pseudo_inertia(np.asarray(parts.phi).reshape(n, 10))
    gamma = ctrl.numerics.law.gamma
    lam = ctrl.numerics.lambda_
    base = parts.robot.base
    phi_r = base.project(np.asarray(parts.phi))
    jt = ctrl.numerics.joint_terms
    armature = np.zeros(n)
    if jt is not None:
        theta = np.asarray(parts.joint_terms.phi)[10 * n :]
        if "armature" in jt.terms:
            armature = theta[jt.terms.index("armature") * n :][:n]
    times, V, W, err = [], [], [], []
    t_end = config.duration
    t = 0.0
    wall = time.perf_counter()
    while True:
        cc = ctrl.GetMyContextFromRoot(root)
        q = plant.GetPositions(pc, inst)
        v = plant.GetVelocities(pc, inst)
        q_d, v_d, _ = parts.excitation.evaluate(t)
        s = v - (v_d - lam * (q - q_d))
        num.SetPositions(nc, q)
        M = num.CalcMassMatrix(nc) + np.diag(armature)
        V.append(natural_lyapunov(s, M, P_true, ctrl.pseudo_inertias(cc), gamma))
        if jt is not None:
            theta_hat = ctrl.get_output_port_joint_term_estimates().Eval(cc)
            V[-1] += float(jt.gamma @ NaturalJointTerms.divergence(theta, theta_hat))
        W.append(float(ctrl.get_output_port_natural_status().Eval(cc)[0]))
        times.append(t)
        err.append(q - q_d)
        if t >= t_end - 1e-12:
            break
        t = min(t + check_period, t_end)
        sim.AdvanceTo(t)
    wall = time.perf_counter() - wall
    times, V, W, err = map(np.asarray, (times, V, W, err))
    metrics = ctrl.run_metrics(ctrl.GetMyContextFromRoot(root))
    phi_hat = ctrl.get_output_port_standard_parameters().Eval(
        ctrl.GetMyContextFromRoot(root)
    )
    joint = {}
    if jt is not None:
        theta_hat = ctrl.get_output_port_joint_term_estimates().Eval(
            ctrl.GetMyContextFromRoot(root)
        )
        joint = dict(
            joint_rel_error=float(
                np.linalg.norm(theta_hat - theta) / np.linalg.norm(theta)
            ),
            joint_min=metrics["natural_min_joint_term"],
            joint_estimates=dict(zip(ctrl.joint_term_names, theta_hat, strict=True)),
            joint_truth=dict(zip(ctrl.joint_term_names, theta, strict=True)),
        )
    start = min(5.0, 0.5 * t_end)
    win = times >= start - 1e-9
    return dict(
        V0=V[0],
        V_end=V[-1],
        V_increases=int(np.sum(np.diff(V) > 0)),
        chunks=len(V) - 1,
        max_energy_excess=float(np.max(V + W - V[0]) / V[0]),
        min_eig=metrics["min_pseudo_inertia_eigenvalue"],
        consistent=metrics["physically_consistent_every_step"],
        tracking_rmse=float(np.sqrt(np.mean(err[win] ** 2))),
        base_rel_error=float(
            np.linalg.norm(base.project(phi_hat) - phi_r) / np.linalg.norm(phi_r)
        ),
        wall_s=wall,
        **joint,
    )


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("config")
    p.add_argument("--duration", type=float, default=None)
    p.add_argument("--gamma", type=float, nargs="+", default=None)
    p.add_argument("--step", choices=("exponential", "mirror"), default=None)
    p.add_argument("--check-period", type=float, default=0.01)
    p.add_argument("--joint-gain-ratio", type=float, nargs="+", default=None)
    p.add_argument("--print-joint-terms", action="store_true")
    a = p.parse_args(argv)
    _, base_cfg = load_config(a.config)
    if a.duration is not None:
        base_cfg = dataclasses.replace(base_cfg, duration=a.duration)
    gammas = a.gamma or [base_cfg.controller.adaptation_gain]
    print(
        "gamma  step  V_end/V0  V-increases/chunks  max(V+W-V0)/V0  min_eig  "
        "consistent  tracking_rmse  base_rel_error  wall_s  [gamma_f/gamma  "
        "joint_rel_error  min_theta_hat]"
    )
    ratios = a.joint_gain_ratio or [blocks.NATURAL_JOINT_GAIN_RATIO]
    for g, ratio in ((g, r) for g in gammas for r in ratios):
        blocks.NATURAL_JOINT_GAIN_RATIO = ratio
        c = dataclasses.replace(base_cfg.controller, adaptation_gain=g)
        if a.step:
            c = dataclasses.replace(c, step=a.step)
        try:
            r = run(dataclasses.replace(base_cfg, controller=c), a.check_period)
        except (RuntimeError, ValueError, np.linalg.LinAlgError) as e:
            # a diverged run is a failure, reported as such
            print(f"{g:g}  {c.step}  FAILED: {type(e).__name__}: {e}", flush=True)
            continue
        print(
            f"{g:g}  {c.step}  {r['V_end'] / r['V0']:.4g}  "
            f"{r['V_increases']}/{r['chunks']}  {r['max_energy_excess']:.3g}  "
            f"{r['min_eig']:.3g}  {r['consistent']}  {r['tracking_rmse']:.3g}  "
            f"{r['base_rel_error']:.3g}  {r['wall_s']:.1f}"
            + (
                f"  {ratio:g}  {r['joint_rel_error']:.3g}  {r['joint_min']:.3g}"
                if "joint_rel_error" in r
                else ""
            ),
            flush=True,
        )
        if a.print_joint_terms and "joint_rel_error" in r:
            for k, v in r["joint_estimates"].items():
                print(f"    {k}: {v:.4g} (plant {r['joint_truth'][k]:.4g})")


if __name__ == "__main__":
    main()
