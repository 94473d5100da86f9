"""Position-level kinematic estimation under noise: online vs the batch LS floor.

Builds the kinematic experiment's diagram as drakeft/experiments/kinematic.py
does (discrete 1-ms Baxter plant, InverseDynamicsController on the paper's
interval-excitation reference, EndEffectorPositionSensor with 1-dBW Gaussian noise
drawn every 1 ms, KinematicRegressor), with the estimator swapped: the FT law on
positions (PositionKinematicEstimator), kinematic RLS, or today's filtered FT.
The batch least-squares floor is computed from the estimator's own inputs, logged
every step.

    PYTHONPATH=$PWD python benchmarks/kinematic_position_noise.py \
        --estimators position rls --sigmas 0 0.005 0.01 0.02 --seeds 10 --jobs 2

Prints one row per (estimator, sigma): mean and std over seeds of the final
max |theta_hat - theta| and of the batch-LS floor (mm). --out writes a JSON.

    PYTHONPATH=$PWD python benchmarks/kinematic_position_noise.py --floor-analysis

prints the floor's statistics without simulating (floor_analysis): on the
paper's reference at 1 ms, the covariance of plain least squares, the seed-0
draw of NOTES.md (numpy default_rng, unit variance), and the expected final
max |error| of the 1-dBW noise model over seeds.
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.controllers import InverseDynamicsController
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (
    LogVectorOutput,
    TrajectorySource,
    ZeroOrderHold,
)

from drakeft import models
from drakeft.experiments.kinematic import KinematicExperimentConfig, resolve_config
from drakeft.kinematics import BAXTER_DH, JointFrameChain, batch_least_squares
from drakeft.systems.kinematic import (
    FiniteTimeKinematicEstimator,
    KinematicFilter,
    KinematicRegressor,
    KinematicRLSEstimator,
    PositionKinematicEstimator,
)
from drakeft.systems.sensors import EndEffectorPositionSensor, add_position_noise
from drakeft.systems.trajectories import (
    IntervalExcitationSource,
    interval_excitation_trajectory,
)


def make_chain(name: str):
    if name == "dh":
        return BAXTER_DH
    return JointFrameChain(models.make_baxter_plant(), models.DH_FRAME_0, "left_hand")


def build(config: KinematicExperimentConfig, estimator: str, chain):
    """The experiment's diagram with ``estimator`` in place of its estimator.

    make_kinematic_diagram returns a built diagram without its builder, so the
    same wiring is rebuilt here (_wire), then the estimator is connected.
    """
    # Empty arm-dependent fields (gains, trajectory, initial estimate) take the
    # robot's values, as make_kinematic_diagram does.
    config = resolve_config(config, chain)
    builder = DiagramBuilder()
    parts = _wire(builder, config, chain)
    h = chain.num_parameters
    theta0 = np.asarray(config.initial_estimate, float)
    regressor = parts["regressor"]
    measured = parts["measured"]
    if estimator == "position":
        est = PositionKinematicEstimator(
            h, config.gain, config.forgetting, theta0, config.time_step
        )
    elif estimator == "rls":
        est = KinematicRLSEstimator(h, config.forgetting, theta0, config.time_step)
    elif estimator == "ft":
        est = FiniteTimeKinematicEstimator(
            h, config.gain, config.forgetting, theta0, config.time_step
        )
    else:
        raise ValueError(f"unknown estimator {estimator!r}")
    builder.AddNamedSystem("estimator", est)
    if estimator == "ft":
        filt = builder.AddNamedSystem(
            "filter", KinematicFilter(h, config.filter_time_constant, config.time_step)
        )
        builder.Connect(
            regressor.get_output_port_position_regressor(),
            filt.get_input_port_position_regressor(),
        )
        builder.Connect(measured, filt.get_input_port_measured_position())
        builder.Connect(
            filt.get_output_port_filtered_regressor(),
            est.get_input_port_filtered_regressor(),
        )
        builder.Connect(
            filt.get_output_port_filtered_velocity(),
            est.get_input_port_filtered_velocity(),
        )
    else:
        builder.Connect(
            regressor.get_output_port_position_regressor(),
            est.get_input_port_position_regressor(),
        )
        builder.Connect(measured, est.get_input_port_measured_position())
    dt = config.time_step
    # The estimator's inputs as its update at t_k reads them: a ZeroOrderHold
    # updating at the same instants samples them the same way, and a logger at
    # t_k+1 shows that sample (a logger on the ports themselves sees the
    # discrete plant one step later than the discrete blocks do, and the noise
    # source not; measured with drake 1.51).
    samples = {}
    for name, port in (
        ("regressor", regressor.get_output_port_position_regressor()),
        ("measured", measured),
    ):
        hold = builder.AddNamedSystem(f"{name}_sample", ZeroOrderHold(dt, port.size()))
        builder.Connect(port, hold.get_input_port())
        samples[name] = LogVectorOutput(hold.get_output_port(), builder, dt)
    logs = dict(
        estimate=LogVectorOutput(
            est.get_output_port_estimated_parameters(), builder, dt
        ),
        information=LogVectorOutput(est.get_output_port_information(), builder, dt),
        rejected=LogVectorOutput(est.get_output_port_rejected_count(), builder, dt),
        **samples,
    )
    diagram = builder.Build()
    return diagram, parts, logs


def _wire(builder, config, chain):
    """Plant, controller, reference, sensor (+ noise) and regressor, wired exactly
    as make_kinematic_diagram wires them (checked by run(..., "ft") reproducing
    run_kinematic_experiment's estimate bitwise; see --check)."""
    plant = builder.AddNamedSystem("plant", MultibodyPlant(config.plant_time_step))
    instance = models.add_baxter(plant)
    if not config.enforce_joint_limits:
        for index in plant.GetJointIndices(instance):
            joint = plant.get_mutable_joint(index)
            if joint.num_positions() == 1:
                joint.set_position_limits([-np.inf], [np.inf])
    plant.Finalize()
    traj = config.trajectory
    source = IntervalExcitationSource(
        traj.amplitude,
        traj.phase,
        traj.offset,
        traj.frequency,
        [tuple(i) for i in traj.moving_intervals],
    )
    controller = builder.AddNamedSystem(
        "controller",
        InverseDynamicsController(
            models.make_baxter_plant(),
            np.asarray(config.kp, float),
            np.asarray(config.ki, float),
            np.asarray(config.kd, float),
            True,
        ),
    )
    spline = interval_excitation_trajectory(
        source, config.duration, config.reference_knot_spacing
    )
    reference = builder.AddNamedSystem(
        "reference", TrajectorySource(spline, output_derivative_order=1)
    )
    reference_acceleration = builder.AddNamedSystem(
        "reference_acceleration", TrajectorySource(spline.derivative(2))
    )
    builder.Connect(
        plant.get_state_output_port(), controller.get_input_port_estimated_state()
    )
    builder.Connect(
        reference.get_output_port(), controller.get_input_port_desired_state()
    )
    builder.Connect(
        reference_acceleration.get_output_port(),
        controller.get_input_port_desired_acceleration(),
    )
    builder.Connect(
        controller.get_output_port_control(), plant.get_actuation_input_port()
    )
    sensor = builder.AddNamedSystem(
        "sensor",
        EndEffectorPositionSensor(plant, models.DH_FRAME_0, models.END_EFFECTOR),
    )
    builder.Connect(plant.get_state_output_port(), sensor.get_input_port_state())
    measured = sensor.get_output_port_position()
    if config.noise_sigma > 0:
        measured, _ = add_position_noise(
            builder, measured, config.noise_sigma, config.noise_sample_period
        )
    regressor = builder.AddNamedSystem("regressor", KinematicRegressor(chain))
    builder.Connect(
        plant.get_state_output_port(), regressor.get_input_port_estimated_state()
    )
    return dict(plant=plant, source=source, regressor=regressor, measured=measured)


def run(
    config: KinematicExperimentConfig,
    estimator: str,
    chain_name: str = "dh",
    keep_samples: bool = False,
):
    """Simulates one run; returns final errors (m) and the batch-LS floor (m)
    (and with keep_samples the estimator's samples (W_a, x) and final
    information [vec(D); T])."""
    chain = make_chain(chain_name)
    start = time.perf_counter()
    diagram, parts, logs = build(config, estimator, chain)
    simulator = Simulator(diagram)
    ApplySimulatorConfig(config.integrator.to_simulator_config(), simulator)
    context = simulator.get_mutable_context()
    diagram.SetRandomContext(context, RandomGenerator(int(config.noise_seed)))
    plant = parts["plant"]
    q0, qdot0, _ = parts["source"].evaluate(0.0)
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, q0)
    plant.SetVelocities(plant_context, qdot0)
    simulator.Initialize()
    simulator.AdvanceTo(config.duration)
    wall = time.perf_counter() - start

    def data(name):
        return logs[name].FindLog(context).data().T

    theta_hat = data("estimate")
    theta = chain.theta
    h = chain.num_parameters
    # Row k >= 1 of the sample logs is what the estimator's update k - 1 read.
    Wa = data("regressor")[1:].reshape(-1, 3, h + 1)
    x = data("measured")[1:]
    theta_ls = batch_least_squares(Wa[:, :, :h], x - Wa[:, :, h])
    err = np.abs(theta_hat - theta)
    norm = np.linalg.norm(theta_hat - theta, axis=1)
    below = np.flatnonzero(norm < 1e-3)
    return dict(
        estimator=estimator,
        chain=chain_name,
        sigma=config.noise_sigma,
        seed=config.noise_seed,
        final_abs_error=err[-1].tolist(),
        final_max_abs_error=float(err[-1].max()),
        batch_ls_final_abs_error=np.abs(theta_ls - theta).tolist(),
        batch_ls_max_abs_error=float(np.abs(theta_ls - theta).max()),
        time_to_1mm=float(below[0] * config.time_step) if below.size else None,
        rejected_count=int(data("rejected")[-1, 0]),
        wall_time_s=wall,
        theta_hat=theta_hat[-1].tolist(),
        samples=(Wa, x) if keep_samples else None,
        information=data("information")[-1] if keep_samples else None,
    )


def _job(args):
    overrides, estimator, chain_name = args
    return run(
        KinematicExperimentConfig(**overrides)
        if overrides
        else KinematicExperimentConfig(),
        estimator,
        chain_name,
    )


def floor_analysis(
    sigmas=(0.005, 0.01, 0.02),
    duration: float = 40.0,
    time_step: float = 1e-3,
    draws: int = 1_000_000,
    seeds: int = 10,
    forgettings=(0.015, 0.001),
    ratio_draws: int = 2000,
) -> dict:
    """The batch-LS floor of the position form, from the regressor alone.

    Plain least squares on K = duration / time_step samples of
    y_k = W(q_k) theta + d_k, d_k white with std s per coordinate, has error
    e ~ N(0, s^2 G^-1), G = sum_k W_k^T W_k, whatever the estimator. q_k is the
    paper's reference q_d(t_k) (the simulated arm tracks it closely enough
    that sqrt(diag G^-1) agrees to 4 digits). Returns G's condition number,
    sqrt(diag G^-1) (m per m of noise std), corr(a1, d3), and per sigma: the
    seed-0 draw of NOTES.md (numpy default_rng(0), unit variance: 0.24 mm at
    0.005), the mean over seeds 0..seeds-1 of those draws, and with the 1-dBW
    variance 10^0.1 the expected max_j |e_j| (Monte Carlo over ``draws``), the
    standard deviation of a mean over ``seeds`` seeds, and the probability
    that such a mean is at most the issue's target 0.1 sigma (0.5 mm at 0.005).
    Per forgetting vartheta: the exponentially weighted least squares (the
    online estimate's fixed point) against plain least squares on the same
    noise, as the ratio of their expected max |e| (covariance
    D^-1 (sum w_k^2 W_k^T W_k) D^-1 against G^-1) and the mean and standard
    deviation of the per-draw ratio over ``ratio_draws`` joint draws.
    """
    from drakeft.systems.sensors import NOISE_POWER_1DBW_VARIANCE
    from drakeft.systems.trajectories import PAPER_INTERVAL_EXCITATION as P

    source = IntervalExcitationSource(
        P["amplitude"], P["phase"], P["offset"], P["frequency"], P["moving_intervals"]
    )
    K = int(round(duration / time_step))
    h = BAXTER_DH.num_parameters
    W = np.empty((K, 3, h))
    for k in range(K):
        q = np.ascontiguousarray(source.evaluate(k * time_step)[0])
        W[k] = BAXTER_DH.position_regressor(q)[0]
    A = W.reshape(-1, h)
    G = A.T @ A
    C = np.linalg.inv(G)
    std = np.sqrt(np.diag(C))
    rng = np.random.default_rng(12345)
    Z = rng.standard_normal((draws, h))
    unit = np.abs(Z @ np.linalg.cholesky(C).T)
    unit_max = unit.max(axis=1)
    ten = unit_max[: draws // seeds * seeds].reshape(-1, seeds).mean(axis=1)
    theta = BAXTER_DH.theta
    rows = []
    for sigma in sigmas:
        notes = []
        for seed in range(seeds):
            noise = np.random.default_rng(seed).standard_normal((K, 3))
            y = (W @ theta + sigma * noise).ravel()
            notes.append(np.abs(np.linalg.lstsq(A, y, rcond=None)[0] - theta).max())
        s = sigma * np.sqrt(NOISE_POWER_1DBW_VARIANCE)
        rows.append(
            dict(
                sigma=sigma,
                notes_seed0_unit_variance=float(notes[0]),
                notes_mean_unit_variance=float(np.mean(notes)),
                expected_max_abs_error=float(s * unit_max.mean()),
                std_of_mean_over_seeds=float(s * unit_max.std() / np.sqrt(seeds)),
                p_mean_below_target=float(np.mean(s * ten <= 0.1 * sigma)),
            )
        )
    plain = np.linalg.solve(G, A.T)
    forgetting_rows = []
    for vartheta in forgettings:
        w = np.repeat(np.exp(-vartheta * time_step * np.arange(K - 1, -1, -1)), 3)
        Aw = A * w[:, None]
        weighted = np.linalg.solve(Aw.T @ A, Aw.T)
        Cw = weighted @ weighted.T
        # The same draws Z as for plain least squares: the ratio's Monte Carlo
        # error is much smaller than either mean's.
        e_w = np.abs(Z @ np.linalg.cholesky(Cw).T)
        ratio = []
        for start in range(0, ratio_draws, 250):
            noise = rng.standard_normal((3 * K, min(250, ratio_draws - start)))
            ratio.append(
                np.abs(weighted @ noise).max(axis=0) / np.abs(plain @ noise).max(axis=0)
            )
        ratio = np.concatenate(ratio)
        forgetting_rows.append(
            dict(
                forgetting=vartheta,
                expected_ratio=float(e_w.max(axis=1).mean() / unit_max.mean()),
                ratio_mean=float(ratio.mean()),
                ratio_std=float(ratio.std()),
            )
        )
    return dict(
        samples=K,
        forgetting=forgetting_rows,
        cond=float(np.linalg.cond(G)),
        std_per_unit_noise=std.tolist(),
        corr_a1_d3=float(C[0, 3] / (std[0] * std[3])),
        expected_max_per_unit_noise=float(unit_max.mean()),
        rows=rows,
    )


def print_floor_analysis(result: dict) -> None:
    print(
        f"{result['samples']} samples, cond(sum W^T W) = {result['cond']:.3g}, "
        f"corr(a1, d3) = {result['corr_a1_d3']:.4f}, sqrt(diag G^-1) = "
        + ", ".join(f"{x:.4f}" for x in result["std_per_unit_noise"])
        + " (m per m of noise std)"
    )
    print(
        f"{'sigma':>6} {'NOTES seed 0 (var 1) mm':>24} {'mean 10 (var 1) mm':>19} "
        f"{'E[max|e|] 1 dBW mm':>19} {'std of 10-mean':>15} {'P(10-mean<=target)':>19}"
    )
    for r in result["rows"]:
        print(
            f"{r['sigma']:6.3f} {1e3 * r['notes_seed0_unit_variance']:24.3f} "
            f"{1e3 * r['notes_mean_unit_variance']:19.3f} "
            f"{1e3 * r['expected_max_abs_error']:19.3f} "
            f"{1e3 * r['std_of_mean_over_seeds']:15.3f} "
            f"{r['p_mean_below_target']:19.4f}"
        )
    for r in result["forgetting"]:
        print(
            f"forgetting {r['forgetting']:g} 1/s: E[max|e|] / plain LS's "
            f"{r['expected_ratio']:.4f}; per-draw ratio {r['ratio_mean']:.4f} "
            f"+- {r['ratio_std']:.4f}"
        )


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--estimators", nargs="+", default=["position", "rls"])
    parser.add_argument(
        "--sigmas", nargs="+", type=float, default=[0, 0.005, 0.01, 0.02]
    )
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--duration", type=float, default=40.0)
    parser.add_argument("--chain", choices=["dh", "urdf"], default="dh")
    parser.add_argument(
        "--forgetting", type=float, default=None, help="vartheta (1/s); paper 0.015"
    )
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--out", default=None)
    parser.add_argument(
        "--floor-analysis",
        action="store_true",
        help="print the floor's statistics (floor_analysis) and exit",
    )
    args = parser.parse_args(argv)
    if args.floor_analysis:
        print_floor_analysis(floor_analysis())
        return
    jobs = []
    for estimator in args.estimators:
        for sigma in args.sigmas:
            seeds = range(args.seeds) if sigma > 0 else [0]
            for seed in seeds:
                overrides = dict(
                    duration=args.duration, noise_sigma=sigma, noise_seed=seed
                )
                if args.forgetting is not None:
                    overrides["forgetting"] = args.forgetting
                if args.chain == "urdf":
                    overrides["initial_estimate"] = list(
                        make_chain("urdf").theta + 0.05
                    )
                jobs.append((overrides, estimator, args.chain))
    if args.jobs > 1:
        with ProcessPoolExecutor(args.jobs) as pool:
            results = list(pool.map(_job, jobs))
    else:
        results = [_job(j) for j in jobs]
    print(
        f"{'estimator':>9} {'sigma':>6} {'runs':>4} {'online max|err| mm':>22} "
        f"{'batch LS mm':>18} {'ratio':>6} {'t<1mm s':>8} {'wall s':>7}"
    )
    for estimator in args.estimators:
        for sigma in args.sigmas:
            rows = [
                r
                for r in results
                if r["estimator"] == estimator and r["sigma"] == sigma
            ]
            e = np.array([r["final_max_abs_error"] for r in rows]) * 1e3
            b = np.array([r["batch_ls_max_abs_error"] for r in rows]) * 1e3
            t1 = [r["time_to_1mm"] for r in rows if r["time_to_1mm"] is not None]
            print(
                f"{estimator:>9} {sigma:6.3f} {len(rows):4d} "
                f"{e.mean():10.4g} +- {e.std():<8.2g} "
                f"{b.mean():8.4g} +- {b.std():<6.2g} "
                f"{(e / b).mean() if sigma > 0 else float('nan'):6.3f} "
                f"{(np.mean(t1) if t1 else float('nan')):8.2f} "
                f"{np.mean([r['wall_time_s'] for r in rows]):7.1f}"
            )
    if args.out:
        with open(args.out, "w") as f:
            json.dump(results, f, indent=1)


if __name__ == "__main__":
    main()
