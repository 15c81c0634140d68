"""What the emulation itself costs a robot per basic time step, apart from the world.

``epuck-swarm bench --webots-costs`` times, in CPU microseconds (the best of several
rounds, so other processes on a shared machine weigh as little as they can):

- ``switch``: a greenlet switch into a script and back (the lockstep's price);
- ``step``: a robot's whole basic step for a script that only calls ``robot.step`` (its
  wheels in velocity control): the samples due, the switch, the emulated ``controller``
  module put in place and taken away, the commands gathered into an Action;
- ``get_value`` and ``set_velocity``: one ``DistanceSensor.getValue`` and one
  ``Motor.setVelocity``;
- ``avoider``: a robot's basic step running the shipped obstacle avoider (8 ``getValue``,
  2 ``setVelocity`` and its own Python);

each on one Perception of a real trial, so that the world's own costs (sensing, physics)
are left out: ``bench --webots`` times those with them.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from greenlet import greenlet

#: Rounds timed per figure; the least is kept.
ROUNDS = 7
#: Calls per round.
CALLS = 2000

_NULL = """from controller import Robot
robot = Robot()
for name in ("left wheel motor", "right wheel motor"):
    robot.getDevice(name).setPosition(float("inf"))
while robot.step(32) != -1:
    pass
"""


def _best(fn: Callable[[], object], calls: int = CALLS) -> float:
    """CPU microseconds per call of ``fn``, the least of :data:`ROUNDS` rounds."""
    best = float("inf")
    for _ in range(ROUNDS):
        t0 = time.process_time()
        for _ in range(calls):
            fn()
        best = min(best, (time.process_time() - t0) / calls)
    return best * 1e6


def _robot(script: str) -> tuple[object, object]:
    """A one-robot trial of ``script``, its controller, and one Perception to act on."""
    from ..runspec import RunSpec
    from ..trial import Trial

    spec = RunSpec(algorithm="webots", size=20, swarm_density=0.05, steps=1, record_every=1)
    spec = spec.replace(params={"webots": {"script": script}})
    trial = Trial.build(spec, 0)
    perception = trial.backend.sense()[0]
    assert perception is not None
    controller = trial.controllers[0]
    controller.act(perception)  # the script's start: up to its first step
    return controller, perception


def measure(tmp: str | Path) -> dict[str, float]:
    """The emulation's costs (CPU us) as in the module docstring; ``tmp``: a folder for a script."""
    from .params import DEFAULT_SCRIPT

    def bounce() -> None:
        while True:
            main.switch()

    main = greenlet.getcurrent()
    g = greenlet(bounce)
    g.switch()
    out = {"switch": _best(g.switch)}
    null = Path(tmp) / "null_controller.py"
    null.write_text(_NULL)
    robot, p = _robot(str(null))
    out["step"] = _best(lambda: robot.act(p))  # type: ignore[attr-defined]
    avoider, q = _robot(DEFAULT_SCRIPT)
    link = avoider.link  # type: ignore[attr-defined]
    sensor = link.devices["ps0"]
    motor = link.devices["left wheel motor"]
    out["get_value"] = _best(sensor.getValue)
    out["set_velocity"] = _best(lambda: motor.setVelocity(3.14))
    out["avoider"] = _best(lambda: avoider.act(q))  # type: ignore[attr-defined]
    return out
