"""``Drive``: drakeft's controller and estimator on a robot driver's LCM status.

The controller, the estimator chain and the joint-term selection are the blocks
``drakeft run`` builds from the same config (drakeft.experiments.registry,
resolve_gains, joint_terms); the plant, the sensors and the excitation source
are replaced by four diagram inputs fed from each status message:

    status (q, v, tau_measured) --> estimated_state, measured_torque
    reference(t_robot)          --> desired_state, desired_acceleration
    controller --actuation--> clip + rate limit --(- g(q))--> command

The law steps on each new status message: every accepted status advances the
diagram by exactly one control period (its periodic updates run once, with that
status as input); a dropped status is a skipped period, never a repeated
sample. The diagram is advanced by a stepper of drakeft.drive.fused: by
default its blocks' plain laws on preallocated buffers (bitwise equal to
Drake's Simulator); with ``path="diagram"``, or for a config the fused
stepper does not cover, the Simulator itself.
The reference is evaluated at the robot's stamp (time since the first
status), blended from the measured first pose into the excitation with a
quintic over ``blend`` seconds (position, velocity and acceleration are
continuous, so the reference never steps). The estimator reads the driver's
measured joint torque (the status's ``joint_torque``), gravity included.

What a real run reads that ``drakeft run`` does not: the sensors are the
driver's (the sim-driver applies the config's ``sensors`` block), so the
estimator reads the status's q and v directly (no delayed, window-centred
velocity), and a config whose estimator or controller needs the plant's exact
acceleration cannot be driven (DriveError).

Layer: builders (a diagram of drakeft's systems, stepped from Python).
"""

from __future__ import annotations

import time

import numpy as np

from drakeft.drive.diagram import build_drive_diagram
from drakeft.drive.drivable import (
    DEFAULT_WATCHDOG_PERIODS,
    GRAVITY_MODES,
    DriveError,
    check_drivable,
)
from drakeft.drive.fused import PATHS, make_stepper
from drakeft.drive.protocol import protocol_for_robot
from drakeft.drive.record import DriveLog, drive_metrics, log_arrays
from drakeft.drive.safety import (
    LimitGuard,
    StampFilter,
    TorqueShaper,
    Watchdog,
    divergence,
)

# check_drivable, DriveError and the defaults live in drakeft.drive.drivable,
# the diagram in drakeft.drive.diagram, the log and metrics in
# drakeft.drive.record; the names stay importable from here.
__all__ = [
    "DEFAULT_WATCHDOG_PERIODS",
    "Drive",
    "DriveError",
    "GRAVITY_MODES",
    "check_drivable",
]


def _smoothstep(x: float) -> tuple[float, float, float]:
    """Quintic s(x) = 10x^3 - 15x^4 + 6x^5 on [0, 1] and its two derivatives."""
    if x >= 1.0:
        return 1.0, 0.0, 0.0
    x = max(x, 0.0)
    return (
        x**3 * (10 - 15 * x + 6 * x * x),
        30 * x * x * (1 - x) ** 2,
        60 * x * (1 - x) * (1 - 2 * x),
    )


class Drive:
    """The drive loop: one command per accepted status message.

    Use: ``drive = Drive(config, lcm)`` (builds and warms every kernel), then
    ``status = drive.wait_for_status(timeout)`` or ``drive.pending_status()``,
    ``drive.start(status)``, then ``drive.poll(now)`` after each
    ``lcm.HandleSubscriptions``, until ``drive.stopped_by`` is set (or stop
    with ``drive.stop(reason)``); ``drive.finish()`` sends the final command.

    Args:
        config: a DynamicExperimentConfig (checked with check_drivable).
        lcm: a pydrake.lcm.DrakeLcm.
        prefix: channel prefix (default: the protocol's, e.g. PANDA).
        gravity: one of GRAVITY_MODES.
        watchdog: seconds without an accepted status before stopping
            (default DEFAULT_WATCHDOG_PERIODS periods).
        blend: duration of the reference's blend from the first pose (s).
        torque_rate: torque-rate limit (N m/s; default the protocol's).
        duration: stop after this much robot time (s); None: until stopped.
        clock: seconds, monotonic (the watchdog's time base).
        protocol: the driver protocol (default: the one of the robot's name).
        path: "fused" (default: the blocks' plain laws, drakeft.drive.fused;
            the diagram where it does not cover the config, said in
            ``path_note``) or "diagram" (Drake's Simulator).
    """

    def __init__(
        self,
        config,
        lcm,
        *,
        prefix: str | None = None,
        gravity: str = "robot",
        watchdog: float | None = None,
        blend: float = 2.0,
        torque_rate: float | None = None,
        duration: float | None = None,
        clock=time.monotonic,
        protocol=None,
        path: str = "fused",
    ):
        check_drivable(config, protocol)
        if gravity not in GRAVITY_MODES:
            raise DriveError(f"--gravity {gravity!r}: use one of {GRAVITY_MODES}")
        if path not in PATHS:
            raise DriveError(f"--path {path!r}: use one of {PATHS}")
        self._path = path
        self.config = config
        self.protocol = protocol or protocol_for_robot(config.robot.name)
        self.lcm = lcm
        self.gravity = gravity
        self.period = self.protocol.period
        self.blend = float(blend)
        self.duration = duration
        self.clock = clock
        self.status_channel, self.command_channel = self.protocol.channels(prefix)
        self.watchdog = Watchdog(
            watchdog
            if watchdog is not None
            else DEFAULT_WATCHDOG_PERIODS * self.protocol.period
        )
        self._build()
        n = self.num_joints
        model = self.robot.model
        self.shaper = TorqueShaper(
            model.effort_limit,
            torque_rate if torque_rate is not None else self.protocol.torque_rate_limit,
            self.period,
        )
        self.limits = LimitGuard(
            model.position_lower, model.position_upper, model.velocity_limit
        )
        self.stamps = StampFilter(round(self.period * 1e6))
        # drakeft run's divergence bounds (drakeft.experiments.dynamic.run).
        from drakeft.experiments.dynamic.run import (
            DIVERGENCE_TORQUE_FACTOR,
            DIVERGENCE_TRACKING_ERROR,
        )

        self._divergence_tracking = DIVERGENCE_TRACKING_ERROR
        self._divergence_torque = DIVERGENCE_TORQUE_FACTOR * self.shaper.effort
        self._gravity_plant = model.plant
        self._gravity_context = model.plant.CreateDefaultContext()
        self._nq = model.plant.num_positions()
        self._warm_up()
        self._pending = None
        self._pending_time = 0.0
        self.received = 0
        self.superseded = 0
        self.bad_messages = 0
        self.commands = 0
        self.stopped_by: str | None = None
        self.stop_reason: str | None = None
        self.log = DriveLog()
        self._last_q = np.zeros(n)
        self._started = False
        self._sub = lcm.Subscribe(self.status_channel, self._on_message)

    # ---------------------------------------------------------------- building

    def _build(self) -> None:
        built = build_drive_diagram(self.config)
        self.config = built.config
        self.auto_settings = built.auto_settings
        self.robot = built.robot
        self.num_joints = built.num_joints
        self.gains = built.gains
        self.excitation = built.excitation
        self.terms = built.terms
        self.controller = built.controller
        self.has_estimate = built.has_estimate
        self.diagram = built.diagram
        self.phi_r = built.phi_r
        self.estimator_phi_r = built.estimator_phi_r

    def _new_stepper(self):
        """(stepper, note) of the drive's path (drakeft.drive.fused)."""
        return make_stepper(self, self._path)

    def _warm_up(self) -> None:
        """Steps a throwaway stepper past the estimator's first updates, so
        that every numba kernel is compiled and called before the first
        command."""
        stepper, _ = self._new_stepper()
        q = np.asarray(self.robot.model.q_ready, float)
        n = self.num_joints
        steps = 2 + round(0.02 / self.period)
        for k in range(steps):
            stepper.x[:n], stepper.x[n:] = q, 0.0
            stepper.tau[:] = 0.0
            stepper.xd[:] = stepper.x
            stepper.ad[:] = 0.0
            stepper.advance_to((k + 1) * self.period)
            stepper.actuation()
            if self.has_estimate:
                stepper.estimate()
        self._gravity(q)
        self.protocol.encode_command(0, np.zeros(n), q)
        self.excitation.evaluate(0.0)
        self.stepper, self.path_note = self._new_stepper()
        self.path = self.stepper.name

    def _gravity(self, q) -> np.ndarray:
        """g(q) = -tau_g(q): the torque that holds the arm (N m)."""
        plant, context = self._gravity_plant, self._gravity_context
        plant.SetPositions(context, q)
        return -plant.CalcGravityGeneralizedForces(context)

    # ------------------------------------------------------------- messages

    def _on_message(self, data: bytes) -> None:
        """Keeps the status with the newest robot stamp; an older or repeated
        stamp is counted as stale and dropped here (never processed)."""
        self.received += 1
        try:
            status = self.protocol.decode_status(data)
        except (ValueError, RuntimeError):
            self.bad_messages += 1
            return
        pending = self._pending
        newest = pending.stamp_us if pending is not None else self.stamps.last
        if newest is not None and status.stamp_us <= newest:
            self.stamps.stale += 1
            return
        if pending is not None:
            self.superseded += 1
        self._pending = status
        self._pending_time = time.perf_counter()

    def pending_status(self):
        """The newest unprocessed status (or None), taken."""
        status, self._pending = self._pending, None
        return status

    def wait_for_status(self, timeout: float, stop=lambda: False):
        """The first status of a live stream within ``timeout`` s, or
        DriveError; None as soon as ``stop()`` is true.

        What queued up before (the socket holds statuses from the moment of
        subscribing, possibly seconds old: the kernel drops the newest
        datagrams once its buffer is full, not the oldest) is discarded, and a
        status is taken only when it follows the previous one taken here by
        one period: the drive then answers the stream as it runs, not a
        backlog (answering a stale status made the first answers land
        tens of milliseconds late)."""
        deadline = time.monotonic() + timeout
        while self.lcm.HandleSubscriptions(0) > 0:
            pass
        self._pending = None
        previous = first = None
        period_us = self.period * 1e6
        # The driver's start guard (the iiwa's 0.25 s): statuses only, then.
        guard_us = getattr(self.protocol, "start_guard", 0.0) * 1e6
        while not stop():
            left = deadline - time.monotonic()
            if left <= 0:
                raise DriveError(
                    f"no status on {self.status_channel} within the start timeout "
                    f"{timeout:g} s (is the driver running on this --lcm URL?)"
                )
            self.lcm.HandleSubscriptions(max(1, min(100, int(left * 1000))))
            status = self.pending_status()
            if status is None:
                continue
            self._check_size(status)  # the wrong robot: bad input at once
            first = status if first is None else first
            if (
                previous is not None
                and abs(status.stamp_us - previous.stamp_us - period_us)
                < 0.5 * period_us
                and status.stamp_us - first.stamp_us >= guard_us
            ):
                return status
            previous = status
        return None

    def _check_size(self, status) -> None:
        n = self.num_joints
        for label, x in (("position", status.q), ("velocity", status.v)):
            if x.shape != (n,):
                raise DriveError(
                    f"status on {self.status_channel} has {x.size} joint {label}s, "
                    f"robot {self.robot.model.name} has {n}"
                )
        if status.tau.shape != (n,):
            raise DriveError(
                f"status on {self.status_channel} has {status.tau.size} joint "
                f"torques, robot {self.robot.model.name} has {n}"
            )

    # ----------------------------------------------------------------- loop

    def start(self, status) -> None:
        """Checks the first status and takes its pose as the blend's start.
        Raises DriveError (before anything is commanded) on a size mismatch or
        a pose outside the joint limits."""
        self._check_size(status)
        reason = self.limits.check(status.q, status.v)
        if reason is not None:
            raise DriveError(f"first status: {reason}")
        self.q0 = status.q.copy()
        # The rate limit starts from what the arm applies now (it holds itself).
        self.shaper.reset(status.tau)
        self.stamp0 = status.stamp_us
        e0 = self.excitation.evaluate(0.0)[0]
        self._offset = self.q0 - np.asarray(e0, float)
        self._started = True
        self._step = 0
        self._status = status
        self._process(status, self._pending_time or time.perf_counter())

    def reference(self, t: float):
        """(q_d, v_d, a_d) at robot time t: the excitation plus the fading
        offset (1 - s(t / blend)) (q0 - q_exc(0))."""
        qd, vd, ad = self.excitation.evaluate(t)  # (float arrays)
        if self.blend > 0 and t < self.blend:  # (after it: the excitation)
            s, ds, dds = _smoothstep(t / self.blend)
            qd = qd + (1 - s) * self._offset
            vd = vd - ds / self.blend * self._offset
            ad = ad - dds / self.blend**2 * self._offset
        return qd, vd, ad

    def poll(self, now: float | None = None) -> None:
        """Processes the newest status, if any; checks the watchdog."""
        if self.done:
            return
        now = self.clock() if now is None else now
        received = self._pending_time
        status = self.pending_status()
        previous = self.stamps.last
        if status is not None and self.stamps.accept(status.stamp_us):
            if status.q.shape != (self.num_joints,):
                self.bad_messages += 1
            else:
                gap = (status.stamp_us - previous) * 1e-6
                if gap > self.watchdog.timeout:
                    # The robot ran this long on an old command (the drive or
                    # the transport stalled): the watchdog's case, seen late.
                    self.stop(
                        "watchdog",
                        f"{gap:.3g} s of robot time between two statuses on "
                        f"{self.status_channel} (watchdog "
                        f"{self.watchdog.timeout:g} s)",
                    )
                    return
                self.watchdog.feed(now)
                self._process(status, received)
                return
        if self.watchdog.expired(now):
            self.stop(
                "watchdog",
                f"no new status on {self.status_channel} for "
                f"{now - self.watchdog.last:.3g} s (watchdog {self.watchdog.timeout:g}"
                " s)",
            )

    def _process(self, status, received: float) -> None:
        if self._step == 0:
            self.stamps.accept(status.stamp_us)
            self.watchdog.feed(self.clock())
        t = (status.stamp_us - self.stamp0) * 1e-6
        q, v = status.q, status.v
        reason = self.limits.check(q, v)
        if reason is not None:
            self.stop("limit", reason)
            return
        qd, vd, ad = self.reference(t)
        n = self.num_joints
        stepper = self.stepper
        x, xd = stepper.x, stepper.xd
        x[:n] = q
        x[n:] = v
        xd[:n] = qd
        xd[n:] = vd
        stepper.tau[:] = status.tau
        stepper.ad[:] = ad
        # The diagram's time follows the robot's: after a gap of m missing
        # periods its periodic updates run m + 1 times on this status, held
        # (the filters keep their time constants; no stale message is used).
        self._step = max(self._step + 1, round(t / self.period) + 1)
        stepper.advance_to(self._step * self.period)
        raw = stepper.actuation()
        reason = divergence(
            q, v, qd, raw, self._divergence_tracking, self._divergence_torque
        )
        if reason is not None:
            self.stop("diverged", reason)
            return
        tau = self.shaper(raw)
        sent = tau - self._gravity(q) if self.gravity == "robot" else tau
        self.lcm.Publish(
            self.command_channel,
            self.protocol.encode_command(status.utime, sent, q),
        )
        self.commands += 1
        latency = time.perf_counter() - received
        # The status's age when answered: the driver stamps utime with its
        # system clock (drake-franka-driver's PublishRobotState), so on the
        # same host this is transport + queueing + the drive's own time.
        age = time.time_ns() // 1000 - status.utime
        self._last_q = q
        log = self.log
        log.t.append(t)
        log.stamp.append(status.stamp_us)
        log.q.append(q)
        log.v.append(v)
        log.tau.append(status.tau)
        log.tau_cmd.append(tau)
        log.q_d.append(qd)
        log.latency.append(latency)
        log.age_us.append(age)
        if self.has_estimate and (
            self._step % max(1, round(self.config.log_period / self.period)) == 1
        ):
            log.t_estimate.append(t)
            log.estimate.append(stepper.estimate().copy())
        if self.duration is not None and t >= self.duration:
            self.stop(None, None)

    def stop(self, by: str | None, reason: str | None) -> None:
        """Ends the drive: ``by`` is None (duration reached), "watchdog",
        "signal", "limit" or "diverged"."""
        if not self.done:
            self._stopped = True
            self.stopped_by = by
            self.stop_reason = reason

    @property
    def started(self) -> bool:
        """True once :meth:`start` took the first status."""
        return self._started

    def estimate(self):
        """The controller's parameter target now (the diagram's ``estimate``
        output), or None without an estimator."""
        return self.stepper.estimate() if self.has_estimate else None

    @property
    def done(self) -> bool:
        return getattr(self, "_stopped", False)

    def finish(self) -> None:
        """Sends the final command: zero torque above gravity (zero with
        --gravity robot, the model's g(q) at the last pose with --gravity
        command), answering the last status's stamp."""
        if not self._started:
            return
        n = self.num_joints
        final = np.zeros(n) if self.gravity == "robot" else self._gravity(self._last_q)
        self.final_command = final
        self.lcm.Publish(
            self.command_channel,
            self.protocol.encode_command(self._status.utime, final, self._last_q),
        )

    # -------------------------------------------------------------- results

    def log_arrays(self) -> dict:
        """The NPZ log: t (robot time, s), q, v, tau (measured), tau_cmd
        (commanded, gravity included), q_d, stamp_us, latency_s, t_estimate,
        estimate, joint_names (``drakeft identify`` reads t, q, v, tau)."""
        return log_arrays(self)

    def metrics(self) -> dict:
        """metrics.json of the drive (drakeft.drive.record.drive_metrics)."""
        return drive_metrics(self)
