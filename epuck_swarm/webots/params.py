"""A Webots run's parameters (``[params.webots]``) and the engine it needs.

Every field is a named parameter with its unit and the evidence for its default
(docs/webots.md, "Devices and their sources"); the script itself is one of them, so a run,
a sweep on any executor and a design file name a Webots controller by its path.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

from ..config import Engine
from ..errors import ConfigError
from ..validation import FILE, above, at_least, between, check
from ..world import DEFAULT_CELL_SIZE

SECTION = "webots"

#: The Webots scripts shipped with the package; a file name of one of them names it when no
#: such file exists where the run starts.
SCRIPTS = Path(__file__).with_name("scripts")
#: The script a run without ``webots.script`` runs: an obstacle avoider shipped with the
#: package, written in the style of Webots' e-puck tutorials.
DEFAULT_SCRIPT = str(SCRIPTS / "avoid_obstacles.py")

#: Webots' default basic time step (``WorldInfo.basicTimeStep``), which the e-puck sample
#: worlds keep (ms).
BASIC_TIME_STEP = 32


@dataclass(frozen=True)
class WebotsParams:
    """How a Webots controller script runs on the swarm.

    Attributes:
        script: the controller script (a Python file written against Webots' ``controller``
            module); every robot runs its own instance of it. Kept as its absolute path. A
            file name of a script shipped with the package (``epuck_swarm/webots/scripts``)
            names that script when no such file exists here; the default is the shipped
            obstacle avoider.
        basic_time_step: Webots' ``WorldInfo.basicTimeStep`` (ms): one physics tick of the
            continuous body. ``robot.step(ms)`` takes multiples of it. 32: Webots' default
            and the e-puck sample worlds'.
        stall_seconds: wall-clock seconds a script may run without calling ``step`` before
            its robot is stopped with a one-line error (a loop that never steps would
            otherwise hang the run). 10: far above any step of a sane controller.
        strict: a fault in a script (an exception, ``sys.exit``, a stall) ends the run with
            its one-line error instead of stopping that robot alone (``--webots-strict``).
        sink_channel_p: the channel on which the P sink emits its beacon (our extension:
            a receiver on it hears the sink's direction and strength every basic step).
            Webots' channel 0 talks to physics plugins and the e-puck's radio uses 1, so
            the sinks keep out of both.
        sink_channel_np: the NP sink's channel.
        camera_range: how far the camera sees (m); beyond it the image shows the
            background. 2: farther than the arenas' far walls at the default sizes' scale of
            a tabletop (the e-puck camera's image of a 3.5 cm item is under a pixel there).
        ambient_light: what every light sensor reads (counts): the e-puck model's reading
            with no light source near (the lookup table's first row, 4095); there is no
            lighting model (docs/webots.md).
        floor_grey: the floor's reflectance, 0 black to 1 white, as the ground sensors see
            it. 1: white, as the paper of the e-puck's line-following mats.
        sink_grey: the sinks' floor reflectance: dark, so that a robot can tell it is home.
            0.1: black tape.
        ground_height: the ground sensors' height above the floor (m). Ours, not a measured
            figure: 5 mm puts white floor at 781 counts and the sinks at the table's end
            (300) through Webots' infra-red reflection rule (docs/webots.md).
    """

    script: Annotated[str, FILE] = "avoid_obstacles.py"
    basic_time_step: Annotated[int, between(1, 1000, unit="ms")] = BASIC_TIME_STEP
    stall_seconds: Annotated[float, above(0, unit="s")] = 10.0
    strict: bool = False
    sink_channel_p: Annotated[int, between(1, 1 << 30)] = 101
    sink_channel_np: Annotated[int, between(1, 1 << 30)] = 102
    camera_range: Annotated[float, above(0, unit="m")] = 2.0
    ambient_light: Annotated[float, between(0, 4095, unit="counts")] = 4095.0
    floor_grey: Annotated[float, between(0, 1)] = 1.0
    sink_grey: Annotated[float, between(0, 1)] = 0.1
    ground_height: Annotated[float, at_least(0, unit="m")] = 0.005

    def __post_init__(self):
        check(self, SECTION)
        path = Path(self.script).expanduser()
        if not path.exists() and (SCRIPTS / path.name).is_file() and path.name == self.script:
            path = SCRIPTS / path.name
        if path.suffix != ".py" or not path.is_file():
            raise ConfigError(f"{SECTION}.script", self.script, "an existing Python file (.py)")
        object.__setattr__(self, "script", str(path.resolve()))
        if self.sink_channel_p == self.sink_channel_np:
            raise ConfigError(
                f"{SECTION}.sink_channel_np",
                self.sink_channel_np,
                f"a channel other than sink_channel_p ({self.sink_channel_p})",
            )

    @property
    def script_sha256(self) -> str:
        """The script's SHA-256 (hex), as its file holds it now."""
        return hashlib.sha256(Path(self.script).read_bytes()).hexdigest()

    @property
    def basic_seconds(self) -> float:
        """The basic time step (s)."""
        return self.basic_time_step / 1000.0


def ticks_per_step(basic_time_step: int) -> int:
    """Basic time steps in one source step: as many as fit the default step nearest.

    The default step is 0.845 s (``physics.step_cells`` at cruise speed, docs/continuous.md);
    at 32 ms that is 26 basic steps, a source step of 0.832 s.
    """
    default = Engine().step_seconds(DEFAULT_CELL_SIZE)
    return max(1, round(default / (basic_time_step / 1000.0)))


def provenance(params: WebotsParams) -> dict[str, Any]:
    """What a result records of the script a run ran: its SHA-256 (beside its path)."""
    return {"script_sha256": params.script_sha256}


def engine_needs(params: WebotsParams) -> dict[str, dict[str, Any]]:
    """The engine a Webots run needs: one tick per basic time step, the e-puck's senses.

    The e-puck preset gives the real ring and Webots' infrared table; its camera is
    rendered through the ``camera_image`` sense, so the Perception's own camera
    (detections) is narrowed to one short ray that costs nothing.
    """
    return {
        "sensors": {
            "model": "epuck",
            "ring": "epuck",
            "response": "ir",
            "camera_rays": 1,
            "camera_range": 0.5,
        },
        "physics": {
            "ticks_per_step": ticks_per_step(params.basic_time_step),
            "tick_seconds": params.basic_seconds,
            "replan_every": 1,
        },
    }
