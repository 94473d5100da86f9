"""Scaffolding the tests/drive files share: the Panda drive config they start
from, a config loaded from YAML text, the deterministic memq:// loop (the
sim-driver stepped one period on a fake clock, then the drive answers), and
the bytes a Drake LCM command sender publishes.

A helper module, not a test file: pytest's default import mode puts this
folder on sys.path, so the test files here import it by name (as
tests/arm_plants.py is imported).
"""

from __future__ import annotations

from pydrake.lcm import DrakeLcm

#: The drive config the tests vary: Panda, the filtered FT estimator, 1 kHz.
PANDA_CONFIG = """\
robot:
  name: panda
controller: !AdaptiveFiniteTime {}
estimator: !DynamicFiniteTime
  regressor: filtered
  filter_time_constant: 0.02
duration: 5.0
time_step: 0.001
"""


def load_text(folder, text: str = PANDA_CONFIG, name: str = "panda.yaml"):
    """The experiment config of YAML ``text``, written to folder/name."""
    from drakeft.configs import load_config

    path = folder / name
    path.write_text(text)
    return load_config(path)[1]


class Clock:
    """The loop's fake clock: seconds for the drive, microseconds for the
    sim-driver's stamps."""

    def __init__(self):
        self.t = 0.0

    def s(self) -> float:
        return self.t

    def us(self) -> int:
        return int(round(self.t * 1e6))


def make_loop(config, faults=None, drive_options=None, driver_options=None):
    """(lcm, clock, driver, drive) on one memq:// DrakeLcm, not started."""
    from drakeft.drive.loop import Drive
    from drakeft.drive.sim_driver import SimDriver

    lcm = DrakeLcm("memq://")
    clock = Clock()
    driver = SimDriver(
        lcm, "panda", config, faults=faults, clock_us=clock.us, **(driver_options or {})
    )
    dut = Drive(config, lcm, clock=clock.s, **(drive_options or {}))
    return lcm, clock, driver, dut


def start_loop(lcm, clock, driver, dut):
    """Steps the driver until the drive has a status, and starts the drive on it."""
    driver.start()
    lcm.HandleSubscriptions(0)
    status = dut.pending_status()
    while status is None:
        driver.step()
        clock.t += driver.period
        lcm.HandleSubscriptions(0)
        status = dut.pending_status()
    dut.start(status)


def step_loop(lcm, clock, driver, dut, seconds: float) -> None:
    """``seconds`` of periods (the driver steps, the drive polls), or until the
    drive is done."""
    for _ in range(round(seconds / driver.period)):
        driver.step()
        clock.t += driver.period
        lcm.HandleSubscriptions(0)
        dut.poll()
        if dut.done:
            return


def run_loop(config, seconds, **kw):
    """make_loop (``kw``), start_loop, then step_loop for ``seconds``."""
    lcm, clock, driver, dut = make_loop(config, **kw)
    start_loop(lcm, clock, driver, dut)
    step_loop(lcm, clock, driver, dut, seconds)
    return lcm, clock, driver, dut


def published_bytes(sender, lcm_type, inputs: dict, time: float | None = None):
    """The message a Drake command ``sender`` system (e.g. PandaCommandSender)
    publishes through an LcmPublisherSystem of ``lcm_type``, with its input
    ports named in ``inputs`` fixed to those values (and the context's time
    set to ``time``, if given): the bytes of one forced publish."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.lcm import LcmPublisherSystem

    lcm = DrakeLcm("memq://")
    builder = DiagramBuilder()
    sender = builder.AddSystem(sender)
    pub = builder.AddSystem(
        LcmPublisherSystem.Make(
            channel="C",
            lcm_type=lcm_type,
            lcm=lcm,
            publish_period=0.0,
            use_cpp_serializer=True,
        )
    )
    builder.Connect(sender.get_output_port(), pub.get_input_port())
    for name in inputs:
        builder.ExportInput(sender.GetInputPort(name), name)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    if time is not None:
        context.SetTime(time)
    for name, value in inputs.items():
        diagram.GetInputPort(name).FixValue(context, value)
    got = []
    lcm.Subscribe("C", got.append)
    pub.ForcedPublish(pub.GetMyContextFromRoot(context))
    lcm.HandleSubscriptions(0)
    return got[0]
