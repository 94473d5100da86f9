"""Benchmark of the FT closed loop of the dynamic experiment (issue 5).

Runs the FT experiment of drakeft.experiments.dynamic (the paper's setup, 2 kHz
control, 250 Hz estimator, continuous plant with fixed-step RK2) several times
and prints the median realtime factor and wall-time breakdown:

- regressor: controller + estimator calls x the compiled regressor's in-kernel
  time per call (it runs inside the update kernels and is not timed apart);
- controller / estimator: their discrete updates (Python side, port reads and
  the kernel) excluding the regressor;
- Drake: the rest (plant dynamics and RK2, event dispatch, loggers, source).

Yardsticks measured in the same process:

- the same diagram with the model-free PID controller and no estimator;
- the bare plant under a constant torque with the same integrator and step
  (the floor of Drake's share);
- the bare plant driven by a do-nothing Python LeafSystem (one periodic
  discrete update per step that reads the plant state and writes the torque
  into its state): the floor of any controller written in Python, i.e. what
  pybind11's dispatch and Drake's per-event work cost before any law runs;
- MultibodyPlant.CalcInverseDynamics per call, against the regressor;
- the FT run's own wall time without the controller's and estimator's updates
  (the "drake" part above) over the floor: the least FT/floor that faster
  controller and estimator blocks can give in this diagram.

Run: python benchmarks/bench_closed_loop.py [--rounds 3] [--duration 30] [--json FILE]

--json FILE writes the medians: realtime_factor, per_step_us,
bare_plant_per_step_us, ratio_to_bare_plant, pid_per_step_us, ratio_to_pid,
python_floor_per_step_us, ratio_python_floor_to_bare_plant,
ratio_to_python_floor, rest_of_diagram_per_step_us (the FT diagram's wall time
per step without the controller's and estimator's updates),
ratio_rest_of_diagram_to_python_floor, controller_update_us,
estimator_update_us, inverse_dynamics_call_us, load averages before/after.
"""

from __future__ import annotations

import argparse
import json
import os

# Single-threaded BLAS (a user's setting is kept): numpy's OpenBLAS threads
# spin after each small call and would count as this process's CPU time.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
import time

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import MultibodyForces
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource

from drakeft.experiments.dynamic import load_dynamic_config, run_dynamic_experiment
from drakeft.models import add_baxter


def _breakdown(m: dict) -> dict:
    """Seconds of wall time per part of one run (see the module docstring)."""
    return {
        "wall": m["wall_time_s"],
        "regressor": m["controller_regressor_s"] + m["estimator_regressor_s"],
        "controller excl. regressor": m["controller_update_s"]
        - m["controller_regressor_s"],
        "estimator excl. regressor": m["estimator_update_s"]
        - m["estimator_regressor_s"],
        "drake": m["drake_overhead_s"],
    }


class _DoNothingController(LeafSystem):
    """Reads the state and holds a zero torque, every period: the cost of a
    Python controller before its law."""

    def __init__(self, num_joints: int, period: float):
        super().__init__()
        self._x = self.DeclareVectorInputPort("x", BasicVector(2 * num_joints))
        self._tau = self.DeclareDiscreteState(num_joints)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareStateOutputPort("tau", self._tau)

    def _update(self, context, discrete_state):
        self._x.Eval(context)
        discrete_state.get_mutable_value(self._tau)[:] = 0.0


def _bare_plant_step(config, duration: float, python_controller=False) -> float:
    """Wall time (s) per step of the plant alone under a constant torque (or
    under _DoNothingController)."""
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", MultibodyPlant(0.0))
    add_baxter(builder)
    plant.Finalize()
    n = plant.num_actuators()
    if python_controller:
        source = builder.AddSystem(_DoNothingController(n, config.time_step))
        builder.Connect(plant.get_state_output_port(), source.get_input_port())
    else:
        source = builder.AddSystem(ConstantVectorSource(np.zeros(n)))
    builder.Connect(source.get_output_port(), plant.get_actuation_input_port())
    simulator = Simulator(builder.Build())
    ApplySimulatorConfig(
        SimulatorConfig(
            integration_scheme=config.integration_scheme,
            max_step_size=config.time_step,
            use_error_control=False,
            publish_every_time_step=False,
        ),
        simulator,
    )
    simulator.Initialize()
    t0 = time.perf_counter()
    simulator.AdvanceTo(duration)
    return (time.perf_counter() - t0) / round(duration / config.time_step)


def _inverse_dynamics_call(config, q, v, calls: int = 2000) -> float:
    """Median over 5 rounds of the time (s) of CalcInverseDynamics per call."""
    plant = MultibodyPlant(0.0)
    add_baxter(plant)
    plant.Finalize()
    context = plant.CreateDefaultContext()
    forces = MultibodyForces(plant)
    vdot = np.zeros(plant.num_velocities())
    k = len(q)
    rounds = []
    for _ in range(5):
        t0 = time.perf_counter()
        for i in range(calls):
            plant.SetPositionsAndVelocities(
                context, np.concatenate([q[i % k], v[i % k]])
            )
            plant.CalcInverseDynamics(context, vdot, forces)
        rounds.append((time.perf_counter() - t0) / calls)
    return float(np.median(rounds))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3, help="runs per median")
    parser.add_argument(
        "--duration", type=float, default=30.0, help="simulated time per run (s)"
    )
    parser.add_argument("--json", default=None, help="write the medians to FILE")
    args = parser.parse_args(argv)
    config = load_dynamic_config(duration=args.duration)
    load_before = os.getloadavg()[0]
    steps = round(config.duration / config.time_step)
    print(f"load average before: {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)")

    parts, rtf, per_call, result = [], [], [], None
    for _ in range(args.rounds):
        result = run_dynamic_experiment(config)
        m = result.metrics
        parts.append(_breakdown(m))
        rtf.append(m["realtime_factor"])
        per_call.append(
            (
                m["controller_update_s"] / m["controller_updates"],
                m["estimator_update_s"] / max(m["estimator_updates"], 1),
                m["regressor_call_s"],
            )
        )
    med = {k: float(np.median([p[k] for p in parts])) for k in parts[0]}
    ctrl_us, est_us, reg_us = (1e6 * x for x in np.median(per_call, axis=0))
    m = result.metrics
    print(
        f"\nFT closed loop, {config.duration:g} s simulated, {steps} control steps "
        f"of {1e3 * config.time_step:g} ms, estimator every "
        f"{1e3 * config.estimator.time_step:g} ms, {config.integration_scheme}"
    )
    print(
        f"  realtime factor: median {np.median(rtf):.2f}x "
        f"(runs: {', '.join(f'{r:.2f}' for r in rtf)})"
    )
    print("  wall-time breakdown (medians over runs):")
    for k, v in med.items():
        share = "" if k == "wall" else f"  {100 * v / med['wall']:5.1f} %"
        print(f"    {k:28s} {v:7.3f} s  {1e6 * v / steps:7.1f} us/step{share}")
    print(
        f"  per call: controller update {ctrl_us:.1f} us, estimator update "
        f"{est_us:.1f} us, regressor (in kernel) {reg_us:.2f} us"
    )
    print(
        f"  results: tracking RMSE {m['tracking_rmse_overall']:.4g} rad, final "
        f"relative parameter error {m['final_rel_error']:.3g}, "
        f"{m['num_outside_tolerance']} base parameters outside tolerance"
    )

    print("\nyardsticks (same process):")
    pid = [
        run_dynamic_experiment(load_dynamic_config(duration=10.0, controller="pid"))
        for _ in range(args.rounds)
    ]
    pid_step = np.median([r.metrics["wall_time_s"] for r in pid]) / round(
        10.0 / config.time_step
    )
    bare, floor = np.median(
        [
            (_bare_plant_step(config, 5.0), _bare_plant_step(config, 5.0, True))
            for _ in range(args.rounds)
        ],
        axis=0,
    )
    ft_step = med["wall"] / steps
    print(
        f"  same diagram, PID controller, no estimator: {1e6 * pid_step:6.1f} "
        f"us/step ({config.time_step / pid_step:.2f}x realtime); "
        f"FT/PID {ft_step / pid_step:.2f}"
    )
    print(
        f"  bare plant, {config.integration_scheme}, constant torque: "
        f"{1e6 * bare:6.1f} us/step ({config.time_step / bare:.2f}x realtime); "
        f"FT/bare {ft_step / bare:.2f}"
    )
    print(
        f"  bare plant + do-nothing Python controller (floor of a Python law): "
        f"{1e6 * floor:6.1f} us/step; floor/bare {floor / bare:.2f}, FT/floor "
        f"{ft_step / floor:.2f}"
    )
    # What the controller and estimator blocks can reach at best: the FT
    # diagram's wall time without their updates (plant, integrator, sources,
    # sensors, loggers, event dispatch), against the same floor.
    rest_step = med["drake"] / steps
    print(
        f"  FT diagram without the controller's and estimator's updates: "
        f"{1e6 * rest_step:6.1f} us/step; rest/floor {rest_step / floor:.2f} (the "
        f"least FT/floor that faster controller and estimator blocks can give)"
    )
    t_id = _inverse_dynamics_call(config, result.q[::50], result.v[::50])
    print(
        f"  MultibodyPlant.CalcInverseDynamics: {1e6 * t_id:.2f} us/call; "
        f"regressor/CalcInverseDynamics {reg_us * 1e-6 / t_id:.2f}"
    )
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    if args.json:
        summary = dict(
            duration_s=config.duration,
            time_step_s=config.time_step,
            rounds=args.rounds,
            realtime_factor=float(np.median(rtf)),
            per_step_us=1e6 * ft_step,
            bare_plant_per_step_us=1e6 * float(bare),
            ratio_to_bare_plant=float(ft_step / bare),
            python_floor_per_step_us=1e6 * float(floor),
            ratio_python_floor_to_bare_plant=float(floor / bare),
            pid_per_step_us=1e6 * float(pid_step),
            ratio_to_pid=float(ft_step / pid_step),
            ratio_to_python_floor=float(ft_step / floor),
            rest_of_diagram_per_step_us=1e6 * float(rest_step),
            ratio_rest_of_diagram_to_python_floor=float(rest_step / floor),
            controller_update_us=ctrl_us,
            estimator_update_us=est_us,
            inverse_dynamics_call_us=1e6 * t_id,
            load_average_before=load_before,
            load_average_after=os.getloadavg()[0],
        )
        with open(args.json, "w") as f:
            json.dump(summary, f, indent=2)
            f.write("\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
