"""Benchmark of the kinematic experiment's loop speed (issue 19, item 8).

Runs drakeft.experiments.kinematic (the paper's setup: 1 ms plant and estimator
steps, Baxter, the FT estimator unless --estimator) for --duration simulated
seconds, --repeats times, and prints the median real-time factor (simulated s per
wall s of the simulation proper, ``simulate_wall_time_s``) and the wall time per
1-ms step.

Yardsticks measured in the same process, interleaved with the runs:

- bare loop: the experiment's control loop alone (MultibodyPlant,
  InverseDynamicsController, the TrajectorySource reference), without the
  sensor, the kinematic regressor, the filter, the estimator and the loggers;
- Python callback: the bare loop plus one do-nothing Python LeafSystem (a
  periodic discrete update per step that reads the plant state and writes it to
  its state): its extra cost per step is what pybind11's dispatch and Drake's
  event handling cost before any law runs. The experiment's Python blocks are
  counted in the diagram it builds (``python_blocks``: on Baxter's paper
  config the end-effector sensor, the regressor, the filter and the estimator,
  each evaluated once per step), so bare + python_blocks callbacks is the floor
  of this diagram with Python blocks.

Run: python benchmarks/bench_kinematic.py [--repeats 5] [--duration 4]
[--estimator ft] [--json FILE]. ``uptime``'s load averages are printed before and
after (2 cores shared: compare figures of one run only).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os

# Single-threaded BLAS (a user's setting is kept), as in bench_closed_loop.py.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
import time

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.controllers import InverseDynamicsController
from pydrake.systems.framework import DiagramBuilder, EventStatus, LeafSystem
from pydrake.systems.primitives import TrajectorySource

from drakeft.experiments.kinematic import (
    KinematicExperimentConfig,
    kinematic_chain,
    make_kinematic_diagram,
    resolve_config,
    run_kinematic_experiment,
)
from drakeft.experiments.robot import load_robot
from drakeft.systems.trajectories import (
    IntervalExcitationSource,
    interval_excitation_trajectory,
)


class _NullBlock(LeafSystem):
    """Reads the plant state and stores it every time_step: a Python callback
    that does no work."""

    def __init__(self, size: int, time_step: float):
        super().__init__()
        self._state = self.DeclareVectorInputPort("state", size)
        self._group = self.DeclareDiscreteState(size)
        self.DeclarePeriodicDiscreteUpdateEvent(time_step, 0.0, self._update)

    def get_input_port_state(self):
        return self._state

    def _update(self, context, discrete_state):
        discrete_state.get_mutable_vector(self._group).SetFromVector(
            self._state.Eval(context)
        )
        return EventStatus.Succeeded()


def bare_loop(config: KinematicExperimentConfig, python_blocks: int = 0):
    """(diagram, plant, instance, source) of the experiment's control loop alone,
    plus ``python_blocks`` do-nothing Python blocks."""
    model = load_robot(config.robot)
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", MultibodyPlant(config.plant_time_step))
    instance = model.add_to(plant)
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
    controller = builder.AddSystem(
        InverseDynamicsController(
            model.make_plant(),
            np.asarray(config.kp, float),
            np.asarray(config.ki, float),
            np.asarray(config.kd, float),
            True,
        )
    )
    spline = interval_excitation_trajectory(
        source, config.duration, config.reference_knot_spacing
    )
    reference = builder.AddSystem(TrajectorySource(spline, output_derivative_order=1))
    acceleration = builder.AddSystem(TrajectorySource(spline.derivative(2)))
    state = plant.get_state_output_port(instance)
    builder.Connect(
        reference.get_output_port(), controller.get_input_port_desired_state()
    )
    builder.Connect(
        acceleration.get_output_port(), controller.get_input_port_desired_acceleration()
    )
    builder.Connect(state, controller.get_input_port_estimated_state())
    builder.Connect(
        controller.get_output_port_control(), plant.get_actuation_input_port(instance)
    )
    for _ in range(python_blocks):
        block = builder.AddSystem(_NullBlock(state.size(), config.time_step))
        builder.Connect(state, block.get_input_port_state())
    return builder.Build(), plant, instance, source


def python_blocks(config: KinematicExperimentConfig) -> int:
    """The number of drakeft (Python) LeafSystems in the experiment's diagram."""
    diagram, _ = make_kinematic_diagram(config)
    return sum(type(s).__module__.startswith("drakeft.") for s in diagram.GetSystems())


def time_bare_loop(config: KinematicExperimentConfig, python_blocks: int = 0):
    """Wall seconds of AdvanceTo(duration) of bare_loop, started on the
    reference as the experiment is."""
    diagram, plant, instance, source = bare_loop(config, python_blocks)
    simulator = Simulator(diagram)
    ApplySimulatorConfig(config.integrator.to_simulator_config(), simulator)
    context = simulator.get_mutable_context()
    q0, qdot0, _ = source.evaluate(0.0)
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, instance, q0)
    plant.SetVelocities(plant_context, instance, qdot0)
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(config.duration)
    return time.perf_counter() - start


def _load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--duration", type=float, default=4.0)
    parser.add_argument("--estimator", default="ft")
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    config = dataclasses.replace(
        KinematicExperimentConfig(), duration=args.duration, estimator=args.estimator
    )
    resolved = resolve_config(config, kinematic_chain(config.robot))
    steps = round(args.duration / config.time_step)
    load_before = _load()
    # Warm-up: numba kernels loaded, the robot and chain cached.
    run_kinematic_experiment(dataclasses.replace(config, duration=0.05))
    time_bare_loop(dataclasses.replace(resolved, duration=0.05), 1)
    runs, bare, python = [], [], []
    for _ in range(args.repeats):
        runs.append(run_kinematic_experiment(config)["simulate_wall_time_s"])
        bare.append(time_bare_loop(resolved))
        python.append(time_bare_loop(resolved, 1))
    run_s, bare_s, python_s = (float(np.median(v)) for v in (runs, bare, python))
    callback_us = (python_s - bare_s) / steps * 1e6
    blocks = python_blocks(resolved)
    result = dict(
        estimator=args.estimator,
        duration_s=args.duration,
        repeats=args.repeats,
        realtime_factor=args.duration / run_s,
        per_step_us=run_s / steps * 1e6,
        bare_loop_realtime_factor=args.duration / bare_s,
        bare_loop_per_step_us=bare_s / steps * 1e6,
        ratio_to_bare_loop=run_s / bare_s,
        python_callback_us=callback_us,
        python_blocks=blocks,
        python_floor_per_step_us=bare_s / steps * 1e6 + blocks * callback_us,
        realtime_factors=[args.duration / s for s in runs],
        load_before=load_before,
        load_after=_load(),
    )
    for key, value in result.items():
        print(f"{key}: {value:.4g}" if isinstance(value, float) else f"{key}: {value}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=2)
    return result


if __name__ == "__main__":
    main()
