"""What the Rerun viewer draws where: entity paths, sizes (cells), colours and budgets."""

from __future__ import annotations

import math

from ..contract import Kind

APP_ID = "epuck-swarm"
TIMELINE = "step"
INSTALL_HINT = 'pip install "epuck-swarm[viz]"'
TARGETS = "spawn, serve or save=PATH.rrd"
COLOR_BY = ("state", "role")

#: Robot body radius in cells (one cell is one robot diameter).
ROBOT_RADIUS = 0.5
#: Drawn radius of an item (cells); an item fills most of its cell.
ITEM_RADIUS = 0.35
#: Drawn radius of a carried item (cells), shown at the robot's front.
CARRIED_RADIUS = 0.3
#: Heading arrow length (cells): from the centre to just past the body.
HEADING_LENGTH = 0.8
#: Lattice tiles per side: a change re-logs one tile of about (size / 8)^2 cells. The cost of
#: a log is mostly per call, not per point, so few large tiles are cheapest.
TILES_PER_SIDE = 8
#: Segments of a drawn circle (camera field, communication disc).
CIRCLE_SEGMENTS = 32
#: Line width of detail drawings (cells).
DETAIL_WIDTH = 0.04
#: Most robot frames gathered before they are sent as columns.
BUFFER_STEPS = 100
#: Longest wait before gathered frames are sent to a live viewer (s).
LIVE_LATENCY = 0.1
#: Longest wait for a live viewer to take a finished run's data (s).
LIVE_FLUSH_TIMEOUT = 5.0
#: Port of the web viewer started by ``serve``.
WEB_PORT = 9090
#: Polling period while ``serve`` waits for Ctrl-C (s).
SERVE_POLL = 0.5
#: A full circle, less a rounding allowance: a camera this wide is drawn as a disc.
FULL_CIRCLE = 2 * math.pi - 1e-9

KIND_COLORS = {Kind.P: (230, 57, 70), Kind.NP: (29, 120, 200)}
ARENA_COLOR = (120, 120, 120)
RAY_COLOR = (150, 150, 150, 110)
CAMERA_COLOR = (240, 190, 40, 70)
DANCE_COLOR = (200, 60, 200)
SITE_COLOR = (40, 170, 90)
#: Colours of the state (or role) classes, in order of first appearance (tab10).
PALETTE = (
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
)

WORLD, ARENA, SINKS, ITEMS = "/world", "/world/arena", "/world/sinks", "/world/items"
ROBOTS, HEADINGS, CARRIED = "/world/robots", "/world/robots/heading", "/world/carried"
RAYS, CAMERA = "/world/detail/rays", "/world/detail/camera"
DANCES, DANCE_SITES, SITES = (
    "/world/detail/dances",
    "/world/detail/dance_sites",
    "/world/detail/sites",
)
FORAGING, STATES = "/series/foraging", "/series/state"


#: The e-puck's LEDs as Webots names them: ``led0``-``led7`` round the ring from the front,
#: clockwise (rad from the heading), ``led8`` the body, ``led9`` the front; where each is
#: drawn (cells from the centre along that bearing) and its colour when lit.
LED_BEARINGS = tuple(-k * math.pi / 4 for k in range(8)) + (0.0, 0.0)
LED_DISTANCES = (0.42,) * 8 + (0.0, 0.3)
LED_COLORS = ((255, 40, 40),) * 8 + ((40, 200, 70), (255, 40, 40))
#: Drawn radius of a lit LED (cells).
LED_RADIUS = 0.09
LEDS = "/world/robots/leds"


def lit_leds(controllers, xy, heading):
    """Where the lit LEDs of the robots whose controllers have LEDs are, and their colours.

    A controller with LEDs (a Webots script's robot) reports them as ``leds``, ten values
    of ``led0``-``led9`` (0: off); others have none.

    Returns:
        ``(points, colors)``: ``(m, 2)`` float positions (cells) and ``(m, 3)`` uint8 RGB.
    """
    import numpy as np

    points, colors = [], []
    for i, c in enumerate(controllers):
        leds = getattr(c, "leds", None)
        if not leds:
            continue
        for k, value in enumerate(leds):
            if value:
                a = heading[i] + LED_BEARINGS[k]
                d = LED_DISTANCES[k]
                points.append((xy[i][0] + d * math.cos(a), xy[i][1] + d * math.sin(a)))
                colors.append(LED_COLORS[k])
    return (
        np.array(points, dtype=np.float32).reshape(-1, 2),
        np.array(colors, dtype=np.uint8).reshape(-1, 3),
    )
