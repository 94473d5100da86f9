"""``SimDriver``: a stand-in for drake-franka-driver, a simulated arm on LCM.

    command channel --(relay: expiry)--> LcmSubscriberSystem --> PandaCommandReceiver
    receiver torque + hold torque --> Saturation (effort) --> [CoulombFriction]
        --> MultibodyPlant (continuous, the config's viscous friction, armature)
    plant --[the config's sensors]--> PandaStatusSender --> LcmPublisherSystem
        --(relay: drop, delay, jitter, stall)--> status channel

The Drake blocks talk to a private ``memq://`` DrakeLcm; a small relay in
Python between it and the real one applies the driver's command expiry and the
injected faults, and stamps the status as the driver does (``utime`` = the
driver's clock, ``robot_utime`` = the simulated time).

Semantics of drake-franka-driver (torque mode) that are followed: each tick
publishes the status of the state now, then polls LCM for commands, then
applies the newest over the next period (DoTorqueControl's order), so the
answer to a status acts one period after it, as on the arm; a command is
taken only in torque mode with 7 torques (PandaCommandReceiver checks it too;
a bad one is counted and ignored); it expires once ``|now - utime| >
expire_sec`` (0.1 s default, the driver's), and before the first command and
after expiry the arm is held by gravity compensation plus the driver's joint
damping -kd v; libfranka adds gravity compensation to every command unless
``remove_gravity_compensation`` (the driver's flag) is set. Simplified: the
command is latched (no ``--latch`` flag), there is no libfranka torque-rate or
reflex check (drakeft drive limits the rate itself), the status's desired
fields are zero, ``joint_torque`` is the applied motor torque (gravity
included, before joint friction, through the config's torque sensor model),
a delay or jitter is quantized to the 1 ms step, and the driver's 30-Hz
``--low_pass_freq`` filter of libfranka's control call is not modelled. Before
its first tick it runs every path once on a copy of its state (warm-up).

Layer: builders.
"""

from __future__ import annotations

import dataclasses
import heapq
import time

import numpy as np
from pydrake.lcm import DrakeLcm
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.lcm import LcmPublisherSystem, LcmSubscriberSystem
from pydrake.systems.primitives import Adder, Demultiplexer, Saturation

from drakeft.drive.protocol import protocol_for_robot
from drakeft.drive.safety import FixedVector

__all__ = ["Faults", "SimDriver"]


@dataclasses.dataclass
class Faults:
    """Injected status faults.

    Attributes:
        drop_status: probability of dropping each status (0 <= P < 1).
        delay_ms: fixed delay of each status (ms).
        jitter_ms: extra delay uniform in [0, J] (ms), per status (may reorder).
        stall_at: stop publishing status from this simulated time on (s).
        seed: of the drop and jitter draws.
    """

    drop_status: float = 0.0
    delay_ms: float = 0.0
    jitter_ms: float = 0.0
    stall_at: float | None = None
    seed: int = 0


def _wall_us() -> int:
    return time.time_ns() // 1000


class SimDriver:
    """The simulated driver.

    Args:
        lcm: the DrakeLcm the drive talks on.
        robot: a drakeft robot name the protocol drives.
        config: a DynamicExperimentConfig (friction, armature, sensors,
            integration) or None (an ideal arm).
        prefix: channel prefix (default the protocol's).
        faults: Faults.
        expire_sec: command expiry (s), as the driver's --expire_sec.
        remove_gravity_compensation: as the driver's flag.
        clock_us: the driver's clock (us) for utime and expiry (default the
            system clock, as the real driver).
        q0: initial pose (default the robot's ready pose).
    """

    def __init__(
        self,
        lcm,
        robot: str = "panda",
        config=None,
        *,
        prefix: str | None = None,
        faults: Faults | None = None,
        expire_sec: float = 0.1,
        remove_gravity_compensation: bool = False,
        clock_us=_wall_us,
        q0=None,
    ):
        from drakeft.robots import load_robot

        self.protocol = protocol_for_robot(robot)
        self.lcm = lcm
        self.faults = faults or Faults()
        self.expire_us = int(round(expire_sec * 1e6))
        self.remove_gravity_compensation = bool(remove_gravity_compensation)
        self.clock_us = clock_us
        self.period = self.protocol.period
        self.status_channel, self.command_channel = self.protocol.channels(prefix)
        self.model = load_robot(robot) if config is None else None
        if config is not None:
            from drakeft.experiments.dynamic.gains import robot_of

            self._robot = robot_of(config)
            self.model = self._robot.model
        self.config = config
        self._rng = np.random.default_rng(self.faults.seed)
        self._private = DrakeLcm("memq://")
        self._build()
        q0 = self.model.q_ready if q0 is None else q0
        self.plant.SetPositions(self.plant_context, self.instance, np.asarray(q0))
        self._kd = np.asarray(self.protocol.hold_damping, float)
        self._command = None  # (utime, bytes) of the latched command
        self._new_command = False
        self._receiver_holds_command = False
        self.commands_received = 0
        self.commands_invalid = 0
        self.expired = 0
        self.holding = True
        self.published = 0
        self.dropped = 0
        self.overruns = 0
        self._queue: list = []
        self._seq = 0
        self._status_bytes = None
        self._private.Subscribe(self.status_channel, self._on_private_status)
        self._sub = lcm.Subscribe(self.command_channel, self._on_command)
        self._started = False

    def _build(self) -> None:
        config = self.config
        n = self.model.num_joints
        builder = DiagramBuilder()
        plant = builder.AddNamedSystem("plant", MultibodyPlant(0.0))
        instance = self.model.add_to(plant)
        if config is not None:
            from drakeft.experiments.dynamic.joint_terms import set_plant_joint_terms

            set_plant_joint_terms(plant, self.model, config)
        plant.Finalize()
        if plant.num_positions(instance) != n:
            raise ValueError(f"robot {self.model.name}: {n} joints expected")
        sub = builder.AddNamedSystem(
            "command_subscriber",
            LcmSubscriberSystem.Make(
                channel=self.command_channel,
                lcm_type=self.protocol.command_type,
                lcm=self._private,
                use_cpp_serializer=True,
            ),
        )
        receiver = builder.AddNamedSystem(
            "command_receiver", self.protocol.command_receiver()
        )
        builder.Connect(
            sub.get_output_port(), receiver.GetInputPort("lcmt_panda_command")
        )
        state = plant.get_state_output_port(instance)
        demux = builder.AddNamedSystem("state_demux", Demultiplexer([n, n]))
        builder.Connect(state, demux.get_input_port())
        builder.Connect(
            demux.get_output_port(0), receiver.GetInputPort("position_measured")
        )
        adder = builder.AddNamedSystem("torque_adder", Adder(2, n))
        builder.Connect(receiver.GetOutputPort("torque"), adder.get_input_port(0))
        builder.ExportInput(adder.get_input_port(1), "hold_torque")
        effort = np.asarray(self.model.effort_limit, float)
        saturation = builder.AddNamedSystem("saturation", Saturation(-effort, effort))
        builder.Connect(adder.get_output_port(), saturation.get_input_port())
        applied = saturation.get_output_port()
        coulomb = None
        # The plant's Coulomb friction, as drakeft run's: the config's
        # friction.coulomb, else the robot config's coulomb_friction (an
        # identified_robot.yaml's), else none.
        # The robot's Stribeck term (an identified_robot.yaml's) goes with it.
        fc = stribeck = None
        if config is not None:
            from drakeft.experiments.dynamic.joint_model import (
                coulomb_friction,
                stribeck_friction,
            )

            fc = coulomb_friction(config, self._robot)
            stribeck = stribeck_friction(config, self._robot)
        if fc is not None and (np.any(fc > 0) or stribeck is not None):
            from drakeft.systems.friction import CoulombFriction

            coulomb = builder.AddNamedSystem(
                "coulomb_friction",
                CoulombFriction(
                    fc,
                    config.friction.coulomb_velocity,
                    num_positions=n,
                    num_velocities=n,
                    stribeck=stribeck,
                ),
            )
            builder.Connect(applied, coulomb.get_input_port_actuation())
            builder.Connect(state, coulomb.get_input_port_estimated_state())
            builder.Connect(
                coulomb.get_output_port_actuation(),
                plant.get_actuation_input_port(instance),
            )
        else:
            builder.Connect(applied, plant.get_actuation_input_port(instance))
        q_port, v_port, tau_port = (
            demux.get_output_port(0),
            demux.get_output_port(1),
            applied,
        )
        if config is not None and not config.sensors.is_ideal():
            from drakeft.systems.sensors import add_sensors

            measured = add_sensors(
                builder,
                plant,
                config.sensors,
                self.period,
                torque_port=applied,
                model_instance=instance,
            )
            q_port, v_port = measured.position, measured.velocity
            tau_port = measured.torque
        sender = builder.AddNamedSystem("status_sender", self.protocol.status_sender())
        builder.Connect(q_port, sender.GetInputPort("position_measured"))
        builder.Connect(v_port, sender.GetInputPort("velocity_measured"))
        builder.Connect(tau_port, sender.GetInputPort("torque_measured"))
        builder.Connect(
            receiver.GetOutputPort("torque"), sender.GetInputPort("torque_commanded")
        )
        publisher = builder.AddNamedSystem(
            "status_publisher",
            LcmPublisherSystem.Make(
                channel=self.status_channel,
                lcm_type=self.protocol.status_type,
                lcm=self._private,
                publish_period=0.0,
                use_cpp_serializer=True,
            ),
        )
        builder.Connect(sender.get_output_port(), publisher.get_input_port())
        self.diagram = builder.Build()
        self.diagram.set_name("sim_driver")
        self.plant, self.instance = plant, instance
        self._publisher = publisher
        self.simulator = Simulator(self.diagram)
        self.context = self.simulator.get_mutable_context()
        self.plant_context = plant.GetMyMutableContextFromRoot(self.context)
        self._hold = FixedVector(
            self.diagram.GetInputPort("hold_torque"), self.context, n
        )
        if config is not None:
            from pydrake.systems.analysis import ApplySimulatorConfig

            from drakeft.experiments.dynamic.config import simulator_config

            ApplySimulatorConfig(simulator_config(config, self.period), self.simulator)
        self.simulator.get_mutable_integrator().set_maximum_step_size(self.period)

    # ---------------------------------------------------------------- relay

    def _on_command(self, data: bytes) -> None:
        try:
            cmd = self.protocol.decode_command(data)
        except (ValueError, RuntimeError):
            self.commands_invalid += 1
            return
        if not cmd.valid:
            self.commands_invalid += 1
            return
        self.commands_received += 1
        self._command = (cmd.utime, data)
        self._new_command = True

    def _on_private_status(self, data: bytes) -> None:
        self._status_bytes = data

    def _gravity(self) -> np.ndarray:
        return -self.plant.CalcGravityGeneralizedForces(self.plant_context)

    def _apply_command(self) -> None:
        """Expiry and the hold torque, for the step about to be taken."""
        now = self.clock_us()
        if self._command is not None and abs(now - self._command[0]) > self.expire_us:
            self._command = None
            self.expired += 1
        if self._command is None:
            if self._receiver_holds_command:
                self._private.Publish(
                    self.command_channel, self.protocol.zero_command_message().encode()
                )
                self._receiver_holds_command = False
            v = self.plant.GetVelocities(self.plant_context, self.instance)
            self._hold.SetFromVector(self._gravity() - self._kd * v)
            self.holding = True
        else:
            if self._new_command:
                self._private.Publish(self.command_channel, self._command[1])
                self._receiver_holds_command = True
                self._new_command = False
            hold = (
                np.zeros(self.model.num_joints)
                if self.remove_gravity_compensation
                else self._gravity()
            )
            self._hold.SetFromVector(hold)
            self.holding = False
        self._private.HandleSubscriptions(0)

    def _publish_status(self) -> None:
        # One status per step, of the state at the step's end (a forced
        # publish: a periodic one can land twice or not at all on a step
        # boundary in floating point).
        self._publisher.ForcedPublish(
            self._publisher.GetMyContextFromRoot(self.context)
        )
        self._private.HandleSubscriptions(0)
        data, self._status_bytes = self._status_bytes, None
        if data is None:
            return
        t = self.context.get_time()
        f = self.faults
        if f.stall_at is not None and t >= f.stall_at:
            return
        if f.drop_status > 0 and self._rng.random() < f.drop_status:
            self.dropped += 1
            return
        msg = self.protocol.status_type.decode(data)
        now = self.clock_us()
        stamped = self.protocol.status_message(msg, now, round(t * 1e6))
        delay = f.delay_ms + (self._rng.uniform(0, f.jitter_ms) if f.jitter_ms else 0)
        if delay <= 0:
            self.lcm.Publish(self.status_channel, stamped)
            self.published += 1
            return
        self._seq += 1
        heapq.heappush(self._queue, (now + delay * 1e3, self._seq, stamped))

    def _flush(self) -> None:
        now = self.clock_us()
        while self._queue and self._queue[0][0] <= now:
            _, _, data = heapq.heappop(self._queue)
            self.lcm.Publish(self.status_channel, data)
            self.published += 1

    # ----------------------------------------------------------------- steps

    def _warm_up(self, steps: int = 20) -> None:
        """Runs every path of a step once on the initial state (a command
        through the private subscriber and PandaCommandReceiver, the hold, the
        integrator, the sensors, the status sender), then restores the initial
        context: the first real ticks then cost what the others do (a cold
        first step took tens of milliseconds, longer than the drive's
        watchdog)."""
        saved = self.context.Clone()
        self.simulator.Initialize()
        n = self.model.num_joints
        msg = self.protocol.zero_command_message()
        for k in range(steps):
            msg.joint_torque = [0.0 if k % 2 else 1e-3] * n
            self._private.Publish(self.command_channel, msg.encode())
            self._private.HandleSubscriptions(0)
            self._hold.SetFromVector(self._gravity())
            self.simulator.AdvanceTo(self.context.get_time() + self.period)
            self._publisher.ForcedPublish(
                self._publisher.GetMyContextFromRoot(self.context)
            )
            self._private.HandleSubscriptions(0)
            if self._status_bytes is not None:
                self.protocol.status_type.decode(self._status_bytes)
        self._private.Publish(
            self.command_channel, self.protocol.zero_command_message().encode()
        )
        self._private.HandleSubscriptions(0)
        self._status_bytes = None
        self.context.SetTimeStateAndParametersFrom(saved)

    def start(self) -> None:
        """Warms every path up, then initializes the simulation (the hold
        torque applies until the first command); the first :meth:`step`
        publishes the status at t = 0."""
        self._warm_up()
        self._receiver_holds_command = False
        self._apply_command()
        self.simulator.Initialize()
        self._started = True

    def step(self) -> None:
        """One control tick, in drake-franka-driver's order (DoTorqueControl):
        publish the status of the state now (t_k), take the commands that have
        arrived (this calls lcm.HandleSubscriptions(0)), apply the newest over
        [t_k, t_k + h] and advance the plant. A command answering the status
        of t_k is published after that status, so it is applied from the next
        tick on: the loop has the one-period delay of the real driver."""
        if not self._started:
            self.start()
        self._publish_status()
        self._flush()
        self.lcm.HandleSubscriptions(0)
        self._apply_command()
        self.simulator.AdvanceTo(self.context.get_time() + self.period)

    def state(self) -> np.ndarray:
        return self.plant.GetPositionsAndVelocities(self.plant_context, self.instance)

    def run(self, duration: float | None = None, stop=lambda: False) -> None:
        """Steps in real time (one period per period of the monotonic clock)
        until ``duration`` simulated seconds or ``stop()``. A step later than
        one period slips the time base (counted in ``overruns``)."""
        self.start()
        t0 = time.monotonic()
        k = -1
        while duration is None or self.context.get_time() < duration - 1e-9:
            if stop():
                return
            k += 1
            target = t0 + k * self.period
            wait = target - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            elif wait < -self.period:
                # Late by more than a period: slip the time base rather than
                # step in a burst (a burst would apply one command for
                # several steps before the drive could answer).
                self.overruns += 1
                t0 -= wait
            self.step()
