"""The acceleration-free FT closed loop against the paper's FT loop (issue 11).

Builds Baxter + AdaptiveFiniteTimeController (paper gains, 2 kHz) +
FilteredRegressor (momentum form, 1/(l s + 1), every control period) +
EstimatorSystem(FiniteTimeEstimator) (250 Hz), optionally with viscous and
Coulomb friction and armature in both the plant and the model, and runs it next
to the current FT loop (drakeft.experiments.dynamic, which reads the plant's
acceleration) in the same process. Prints the final relative base-parameter
error, the count outside max(1 %, 1e-4), and the wall time per control step with
the ratio new/current (CPU time per step, time.process_time, which a loaded
machine distorts less than wall time; both are printed).

``make_filtered_diagram`` is the demo diagram (also used by
tests/test_filtered_loop.py); the experiment builders wire the same blocks.

Run: python benchmarks/bench_filtered_loop.py [--duration 30] [--rounds 3]
     [--friction]
"""

from __future__ import annotations

import argparse
import os
import time

# Single-threaded BLAS (a user's setting is kept): numpy's OpenBLAS threads
# spin after each small call and would count as this process's CPU time.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, MatrixGain, Saturation

from drakeft.dynamics import (
    BaseParameters,
    DynamicRegressor,
    InertialRegressor,
    JointModel,
)
from drakeft.excitation import FourierExcitation
from drakeft.experiments.dynamic import (
    excitation_path,
    load_dynamic_config,
    make_dynamic_diagram,
    resolve_gains,
    robot_of,
)
from drakeft.experiments.dynamic.auto import resolve_auto_settings
from drakeft.models import add_baxter
from drakeft.online.estimators import FiniteTimeEstimator
from drakeft.systems.controllers import AdaptiveFiniteTimeController
from drakeft.systems.estimators import EstimatorSystem
from drakeft.systems.excitation import FourierTrajectorySource
from drakeft.systems.friction import CoulombFriction, set_joint_terms
from drakeft.systems.regressors import FilteredRegressor

#: Joint terms of the friction/armature runs (Baxter left arm, s0..w2).
VISCOUS = [1.0, 1.0, 0.5, 0.5, 0.2, 0.2, 0.05]  # N m s/rad
COULOMB = [0.5, 0.5, 0.3, 0.3, 0.1, 0.1, 0.05]  # N m
COULOMB_VELOCITY = 0.05  # rad/s
ARMATURE = [0.05, 0.05, 0.02, 0.02, 0.005, 0.005, 0.005]  # kg m^2 (reflected)


def make_filtered_diagram(config, *, friction: bool = False, time_constant=0.02):
    """The FT closed loop on (S_f, tau_f); returns (diagram, parts).

    parts: plant, controller, regressor_block, estimator, model (DynamicRegressor),
    base (its BaseParameters), phi_r (true base parameters of the model),
    selection (controller base <- model base), logs "estimate_log",
    "parameter_log", "state_log", "desired_log".
    """
    h = config.time_step
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", MultibodyPlant(0.0))
    add_baxter(plant)
    names = [
        plant.get_joint_actuator(a).joint().name()
        for a in plant.GetJointActuatorIndices()
    ]
    if friction:
        set_joint_terms(plant, names, viscous=VISCOUS, armature=ARMATURE)
    plant.Finalize()
    n = plant.num_actuated_dofs()
    inertial = InertialRegressor(plant)
    joint_model = (
        JointModel(
            viscous=True,
            coulomb=True,
            armature=True,
            coulomb_velocity=COULOMB_VELOCITY,
        )
        if friction
        else JointModel()
    )
    model = DynamicRegressor(inertial, joint_model)
    kw = dict(num_samples=config.base_samples, seed=config.base_seed)
    base = BaseParameters.from_regressor(model, **kw)
    base_c = BaseParameters.from_regressor(inertial, **kw)  # the controller's
    coulomb = np.asarray(COULOMB) if friction else None
    phi = model.parameters(plant.CreateDefaultContext(), coulomb=coulomb)
    phi_r = base.project(phi)
    # The controller's base parameters are the inertial ones: the same greedy
    # columns (the joint-term columns come after them); a combined one may carry
    # an armature term (e.g. "... + Ia(left_s0)"), which is its Slotine-Li value.
    where = {int(c): k for k, c in enumerate(base.column_indices)}
    selection = np.zeros((base_c.num_base, base.num_base))
    for k, c in enumerate(base_c.column_indices):
        selection[k, where[int(c)]] = 1.0

    excitation = FourierExcitation.load(excitation_path(config))
    source = builder.AddNamedSystem("excitation", FourierTrajectorySource(excitation))
    # The experiment's gains for its robot (K1, K2, Gamma_d left empty there).
    gains = resolve_gains(config, robot_of(config))
    ft = config.controller
    controller = builder.AddNamedSystem(
        "controller",
        AdaptiveFiniteTimeController(
            inertial,
            base_c,
            K1=gains.K1,
            K2=gains.K2,
            lambda_=config.lambda_,
            time_step=h,
            adaptation_gain=gains.adaptation_gain,
            robust=ft.robust_term,
            boundary_layer=ft.boundary_layer,
            leakage=ft.leakage,
        ),
    )
    effort = np.array(
        [
            plant.get_joint_actuator(a).effort_limit()
            for a in plant.GetJointActuatorIndices()
        ]
    )
    saturation = builder.AddNamedSystem("saturation", Saturation(-effort, effort))
    builder.Connect(controller.get_output_port_actuation(), saturation.get_input_port())
    applied = saturation.get_output_port()
    if friction:
        coulomb_block = builder.AddNamedSystem(
            "coulomb",
            CoulombFriction(
                COULOMB,
                COULOMB_VELOCITY,
                num_positions=plant.num_positions(),
                num_velocities=plant.num_velocities(),
            ),
        )
        builder.Connect(applied, coulomb_block.get_input_port_actuation())
        builder.Connect(
            plant.get_state_output_port(),
            coulomb_block.get_input_port_estimated_state(),
        )
        builder.Connect(
            coulomb_block.get_output_port_actuation(), plant.get_actuation_input_port()
        )
    else:
        builder.Connect(applied, plant.get_actuation_input_port())
    builder.Connect(
        plant.get_state_output_port(), controller.get_input_port_estimated_state()
    )
    builder.Connect(
        source.get_output_port_desired_state(),
        controller.get_input_port_desired_state(),
    )
    builder.Connect(
        source.get_output_port_desired_acceleration(),
        controller.get_input_port_desired_acceleration(),
    )
    regressor_block = builder.AddNamedSystem(
        "filtered_regressor",
        FilteredRegressor(model, base, time_constant=time_constant, time_step=h),
    )
    builder.Connect(
        plant.get_state_output_port(), regressor_block.get_input_port_estimated_state()
    )
    builder.Connect(applied, regressor_block.get_input_port_actuation())
    # The config's estimator with its unset fields resolved (the paper's values
    # for the paper's config: drakeft.experiments.dynamic.auto).
    settings = resolve_auto_settings(config)[0].estimator
    estimator = builder.AddNamedSystem(
        "estimator",
        EstimatorSystem(
            FiniteTimeEstimator(
                base.num_base,
                n,
                forgetting=settings.forgetting,
                initial_information=settings.initial_information,
            ),
            config.estimator.time_step,
        ),
    )
    builder.Connect(
        regressor_block.get_output_port_regressor(),
        estimator.get_input_port_regressor(),
    )
    builder.Connect(
        regressor_block.get_output_port_torque(), estimator.get_input_port_torque()
    )
    if base.num_base == base_c.num_base:
        target = estimator.get_output_port_estimated_parameters()
        assert np.array_equal(selection, np.eye(base.num_base))
    else:
        gain = builder.AddNamedSystem("selection", MatrixGain(selection))
        builder.Connect(
            estimator.get_output_port_estimated_parameters(), gain.get_input_port()
        )
        target = gain.get_output_port()
    builder.Connect(target, controller.get_input_port_estimator())
    lp = config.log_period
    parts = dict(
        plant=plant,
        controller=controller,
        regressor_block=regressor_block,
        estimator=estimator,
        model=model,
        base=base,
        controller_base=base_c,
        phi_r=phi_r,
        selection=selection,
    )
    parts["estimate_log"] = LogVectorOutput(
        estimator.get_output_port_estimated_parameters(), builder, lp
    )
    parts["parameter_log"] = LogVectorOutput(
        controller.get_output_port_estimated_parameters(), builder, lp
    )
    parts["state_log"] = LogVectorOutput(plant.get_state_output_port(), builder, lp)
    parts["desired_log"] = LogVectorOutput(
        source.get_output_port_desired_state(), builder, lp
    )
    return builder.Build(), parts


def errors(estimate, truth) -> tuple[float, int]:
    """(||e|| / ||truth||, number of entries outside max(1 % |truth|, 1e-4))."""
    e = np.abs(estimate - truth)
    tol = np.maximum(0.01 * np.abs(truth), 1e-4)
    return float(np.linalg.norm(e) / np.linalg.norm(truth)), int(np.sum(e > tol))


def simulate(diagram, config):
    """Runs diagram for config.duration as the experiments do (fixed-step
    integrator, one step per control period); returns (context, wall s, CPU s)."""
    simulator = Simulator(diagram)
    ApplySimulatorConfig(
        SimulatorConfig(
            integration_scheme=config.integration_scheme,
            max_step_size=config.time_step,
            use_error_control=False,
            target_realtime_rate=0.0,
            publish_every_time_step=False,
        ),
        simulator,
    )
    simulator.Initialize()
    t0, c0 = time.perf_counter(), time.process_time()
    simulator.AdvanceTo(config.duration)
    return simulator.get_context(), time.perf_counter() - t0, time.process_time() - c0


def run_filtered(config, *, friction=False, time_constant=0.02) -> dict:
    """Simulates make_filtered_diagram; returns metrics (and the logs)."""
    diagram, parts = make_filtered_diagram(
        config, friction=friction, time_constant=time_constant
    )
    context, wall, cpu = simulate(diagram, config)
    est = parts["estimate_log"].FindLog(context)
    ctrl = parts["parameter_log"].FindLog(context)
    phi_r = parts["phi_r"]
    rel, outside = errors(est.data()[:, -1], phi_r)
    rel_c, outside_c = errors(ctrl.data()[:, -1], parts["selection"] @ phi_r)
    x = parts["state_log"].FindLog(context).data()
    xd = parts["desired_log"].FindLog(context).data()
    t = parts["state_log"].FindLog(context).sample_times()
    k = min(x.shape[1], xd.shape[1])
    n = parts["plant"].num_positions()
    window = t[:k] >= min(5.0, 0.5 * config.duration)
    rmse = float(np.sqrt(np.mean((x[:n, :k] - xd[:n, :k])[:, window] ** 2)))
    rejected = (
        parts["estimator"]
        .get_output_port_status()
        .Eval(parts["estimator"].GetMyContextFromRoot(context))[0]
    )
    return dict(
        num_base=parts["base"].num_base,
        rel_error=rel,
        outside=outside,
        controller_rel_error=rel_c,
        controller_outside=outside_c,
        tracking_rmse=rmse,
        rejected=int(rejected),
        wall_time_s=wall,
        cpu_time_s=cpu,
        step_s=wall / round(config.duration / config.time_step),
        cpu_step_s=cpu / round(config.duration / config.time_step),
        t=est.sample_times(),
        estimate=est.data().T,
        phi_r=phi_r,
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3, help="runs per median")
    parser.add_argument("--duration", type=float, default=30.0, help="simulated s")
    parser.add_argument("--friction", action="store_true", help="also friction run")
    parser.add_argument("--time-constant", type=float, default=0.02, help="l (s)")
    args = parser.parse_args(argv)
    config = load_dynamic_config(duration=args.duration)
    steps = round(config.duration / config.time_step)
    print(f"load average before: {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)")
    cur, new, fric = [], [], []
    last = {}
    for _ in range(args.rounds):  # interleaved, so all see the same load
        diagram, parts = make_dynamic_diagram(config)
        context, wall, cpu = simulate(diagram, config)
        cur.append((wall / steps, cpu / steps))
        qb = parts["estimate_log"].FindLog(context).data()[:, -1]
        last["current"] = errors(qb, parts["phi_r"])
        m = run_filtered(config, time_constant=args.time_constant)
        new.append((m["step_s"], m["cpu_step_s"]))
        last["filtered"] = m
        if args.friction:
            m = run_filtered(config, friction=True, time_constant=args.time_constant)
            fric.append((m["step_s"], m["cpu_step_s"]))
            last["friction"] = m
    print(
        f"\n{config.duration:g} s simulated, {steps} steps of "
        f"{1e3 * config.time_step:g} ms, estimator every "
        f"{1e3 * config.estimator.time_step:g} ms, l = {args.time_constant:g} s, "
        f"{args.rounds} interleaved rounds (medians)"
    )
    print(
        "| loop | base params | final rel. error (estimator) | outside "
        "max(1%, 1e-4) | wall us/step | CPU us/step | CPU ratio |"
    )
    print("|---|---|---|---|---|---|---|")
    cw, cc = np.median(cur, axis=0)
    rel, out = last["current"]
    print(
        f"| current FT (reads qddot) | 43 | {rel:.3g} | {out} | {1e6 * cw:.1f} | "
        f"{1e6 * cc:.1f} | 1 |"
    )
    rows = [("filtered FT (no qddot)", new, last["filtered"])]
    if args.friction:
        rows.append(("filtered FT, friction + armature", fric, last["friction"]))
    for name, times, m in rows:
        w, c = np.median(times, axis=0)
        print(
            f"| {name} | {m['num_base']} | {m['rel_error']:.3g} | {m['outside']} | "
            f"{1e6 * w:.1f} | {1e6 * c:.1f} | {c / cc:.2f} |"
        )
    for name, _, m in rows:
        print(
            f"{name}: controller's Phi_hat rel. error {m['controller_rel_error']:.3g} "
            f"({m['controller_outside']} outside), tracking RMSE after 5 s "
            f"{m['tracking_rmse']:.3g} rad, rejected samples {m['rejected']}"
        )
    for name, times in (("current", cur), ("filtered", new), ("friction", fric)):
        if times:
            print(
                f"  {name} per round (wall/CPU us/step): "
                + ", ".join(f"{1e6 * w:.1f}/{1e6 * c:.1f}" for w, c in times)
            )
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
