"""The grid backend: the source's grid world as a body for the same controllers.

One object (robot or item) per cell; a robot moves to one of its 8 neighbours per step; an item
a robot does not grip is an obstacle. Time: one step is one cell move (``step_seconds`` 1.0).

Discretisation choices (each a documented default, see :class:`GridOptions`):

- **Heading.** A grid robot faces the direction of its last move (initially a random multiple
  of 45 degrees from the seed); bearings in the Perception are measured from it, and the
  controller's ``Action.heading`` bearing is turned back into an absolute direction with it.
- **Path integration** is exact by default: the position is the cell offset from the start
  cell and the heading the true one, in the shared compass frame (east = 0, counter-clockwise).
  With ``physics.odometry_noise`` = sigma > 0 each cell move is measured as the true move times
  (1 + N(0, sigma)), so the position estimate drifts as the continuous robot's does; the
  heading stays exact (the grid's compass directions).
- **Destroyed robots** (:meth:`GridBackend.disable`) stay on their cell as obstacles; a carried
  item is put down on the nearest free non-sink cell within 3 cells, by the rule both
  backends share (:func:`.mechanics.put_down_cell`); else the wreck keeps it.
- **Distance sensors.** Sensor j reads neighbour direction j relative to the heading
  (:data:`.grid_tables.SENSOR_DIRECTIONS`): k = 1 for an adjacent obstacle, falling linearly
  with the gap between the cells to 0 at ``sensors.proximity_range``.
- **Camera.** Items and robots whose cell centre is within ``sensors.camera_range`` and whose
  sight line (centre to centre) crosses no other occupied cell's interior; walls block sight.
- **Beacons.** Bearing and distance to the sink's centre; ``at_sink`` when the robot's cell is
  on or 8-adjacent to a cell of that sink.
- **Gripper.** ``loadable`` = kinds of items in the 8 adjacent cells; ``Action(grip=k)`` takes
  the adjacent item of kind k nearest the action's heading (the robot's own heading when the
  action has none); the cell becomes free. Releases follow :class:`~epuck_swarm.rules.ItemLedger`.
- **Avoidance** (``Action.avoid``): the flocking attractors over the 8 neighbour directions
  inside the field of view f around the global attractor: clarity kappa_q from the nearest
  obstacle along q within eta = ``navigation.depth``, directness iota_q = |offset| / (f/2),
  d_q = lambda kappa_q + (1 - lambda) iota_q, the minimum wins. ``avoid=False`` moves to the
  neighbour nearest the heading if it is free.
- **Conflicts.** Moves are resolved in rounds: every waiting robot whose target cell is free
  claims it, and of several claimants of one cell the first in this step's seeded random order
  wins; a robot whose target was vacated by a move of this round tries again in the next
  round, so a queue of robots advances together. Nothing ever shares a cell.
- **Broadcasts** made in a step are heard in the next ``sense()`` by every other robot within
  ``sensors.comm_radius`` of the centre of the cell the sender broadcast from (before its
  move), with that cell's bearing and distance (:func:`.mechanics.deliver`).
"""

from __future__ import annotations

import math
import time
from collections import defaultdict
from collections.abc import Sequence
from itertools import compress, pairwise
from typing import Any

import numpy as np

from .. import state
from ..angles import wrap, wrap_array
from ..config import Engine, GridOptions
from ..contract import ITEM_KINDS, Action, Kind, Perception
from ..errors import ConfigError
from ..rules import LEDGER_ROWS, ItemLedger
from ..seeding import BACKEND, stream
from ..state import GENERATOR, N_ROBOTS, SIZE, Field
from ..swarm import Commands, Senses
from ..world import World
from . import grid_kernels, mechanics
from .grid_perception import PerceptionBuilder, SwarmSensing
from .grid_tables import DIR_ANGLES, EDGE_EPS, N_DIR, GridTables

#: What a grid step is, for every result.
TIME_MAPPING = "grid: one step = one cell move"

_ROBOT = np.int8(Kind.ROBOT)
_DIR_ANGLE_LIST = DIR_ANGLES.tolist()
#: Each heading index's angle in [-pi, pi) (rad).
_HEADING_ANGLES = wrap_array(np.arange(N_DIR) * (math.pi / 4))
_NO_GRIP = Kind.NOTHING
_NAN = float("nan")
#: Added to d_q of an occupied neighbour under ``skip_blocked``: more than any free direction
#: can score (d_q <= 1 plus the tie-break), so a blocked one wins only when all are blocked.
_BLOCKED_PENALTY = 2.0

#: The two orthogonal directions beside each diagonal direction (an orthogonal direction,
#: which has no corner to cut, gets itself twice; ``_corner_blocked`` masks it out).
_SIDES = np.array(
    [((q - 1) % N_DIR, (q + 1) % N_DIR) if q % 2 else (q, q) for q in range(N_DIR)], dtype=np.int64
)


def _solid(codes: np.ndarray) -> np.ndarray:
    """Cells a body cannot squeeze past at a corner: items and walls (robots move on)."""
    return (codes != 0) & (codes != _ROBOT)


def _nearest_directions(angle: float) -> list[int]:
    """The 8 directions by angular distance from ``angle`` (rad), ties in direction order."""
    offset = [abs(wrap(a - angle)) for a in _DIR_ANGLE_LIST]
    return sorted(range(N_DIR), key=offset.__getitem__)


def _corner_blocked(first: np.ndarray) -> np.ndarray:
    """``(n, 8)``: diagonal directions whose two orthogonal sides are both solid.

    ``first`` holds each direction's neighbouring cell code (the rays' first cells, or the
    lattice at ``neighbour_offsets``).
    """
    out = _solid(first[:, _SIDES[:, 0]]) & _solid(first[:, _SIDES[:, 1]])
    out[:, 0::2] = False  # orthogonal moves have no corner to cut
    return out


class GridBackend:
    """The swarm's body on the grid (implements :class:`~epuck_swarm.backends.Backend`).

    Args:
        world: the arena; its item lattice is copied, never changed.
        engine: sensor ranges (``sensors``) and the avoidance (``navigation``); ``physics``
            and ``body`` are continuous-only and ignored here.
        n_robots: swarm size, at most the number of start cells.
        seed: the run's seed; every draw (start cells, headings, conflict order, noise)
            comes from its BACKEND stream.
        options: discretisation choices; ``engine.grid`` when not given.
    """

    time_mapping = TIME_MAPPING

    def __init__(
        self,
        world: World,
        engine: Engine,
        n_robots: int,
        seed: int,
        options: GridOptions | None = None,
    ):
        starts = np.asarray(world.start_cells)
        if (
            isinstance(n_robots, bool)
            or not isinstance(n_robots, int | np.integer)
            or not 1 <= n_robots <= len(starts)
        ):
            raise ConfigError(
                "robots", n_robots, f"an integer in [1, {len(starts)}] (the world's start cells)"
            )
        self.world = world
        self.engine = engine
        self.options = options or engine.grid
        self.n_robots = int(n_robots)
        self.step_seconds = 1.0
        self._rng = stream(seed, BACKEND)
        size = world.size
        t = self.tables = GridTables.build(size, engine.sensors, engine.avoid_depth)
        self._items = np.array(world.items, dtype=np.int8)
        occ = np.full((t.width, t.width), Kind.WALL, dtype=np.int8)
        occ[t.pad : t.pad + size, t.pad : t.pad + size] = self._items
        self._occ = occ
        self._flat = occ.reshape(-1)
        cells = starts[self._rng.choice(len(starts), size=self.n_robots, replace=False)]
        cells = cells.astype(np.int64)
        if self._items[cells[:, 0], cells[:, 1]].any():
            raise ConfigError("world start cells", "an item on a start cell", "free start cells")
        self._start = cells
        self._loc = (cells[:, 0] + t.pad) * t.width + (cells[:, 1] + t.pad)
        self._flat[self._loc] = _ROBOT
        #: This step's scan of all robots, kept from sense() for the avoidance until the
        #: occupancy changes (a grip, a move or a put-down); None when stale.
        self._scanned: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._h = self._rng.integers(0, N_DIR, size=self.n_robots).astype(np.int64)
        self._carry = np.zeros(self.n_robots, dtype=np.int8)
        self.ledger = ItemLedger({Kind.P: world.count(Kind.P), Kind.NP: world.count(Kind.NP)})
        self._sinks = {s.kind: s for s in world.sinks}
        self._outbox = mechanics.NO_BROADCASTS
        self._builder = PerceptionBuilder(self)
        self._arrays = SwarmSensing(self)
        #: Robots destroyed by :meth:`disable`.
        self.disabled = np.zeros(self.n_robots, dtype=bool)
        #: Seconds spent so far in sensing, avoidance and moves (the bench's split).
        self.timing: dict[str, float] = defaultdict(float)

    #: A restored grid is this grid exactly (it keeps no state but arrays and caches), so a
    #: run that checkpoints need not go on from the rebuilt trial (``Trial.checkpoint``).
    CHECKPOINT_EXACT = True
    #: What a checkpoint saves (``epuck_swarm.state``). ``start`` is the PI origin (whole
    #: cells, or shifted by odometry noise). The padded occupancy is the lattice with the
    #: robots on it, and the tables, sinks and Perception caches come from the
    #: configuration: all rebuilt.
    CHECKPOINT_STATE = (
        Field("rng", GENERATOR, attr="_rng"),
        Field("items", "int8", (SIZE, SIZE), attr="_items"),
        Field("ledger", "int64", (len(LEDGER_ROWS), len(ITEM_KINDS))),
        Field("start", "float64", (N_ROBOTS, 2)),
        Field("cell", "int64", (N_ROBOTS,), attr="_loc"),
        Field("heading", "int64", (N_ROBOTS,), attr="_h"),
        Field("carried", "int8", (N_ROBOTS,), attr="_carry"),
        Field("disabled", "bool", (N_ROBOTS,)),
    )
    _ATTRIBUTES = tuple(f for f in CHECKPOINT_STATE if f.name not in ("ledger", "start"))

    @property
    def outbox(self) -> mechanics.Broadcasts:
        """The broadcasts of the last step, to be heard in the next (a checkpoint saves them)."""
        return self._outbox

    @outbox.setter
    def outbox(self, sent: mechanics.Broadcasts) -> None:
        self._outbox = sent

    def checkpoint_state(self) -> dict[str, Any]:
        """The declared state now (``CHECKPOINT_STATE``)."""
        return {
            **state.read(self, self._ATTRIBUTES),
            "ledger": self.ledger.counts(),
            "start": self._start.astype(np.float64),
        }

    def restore_state(self, saved: dict[str, Any]) -> None:
        """Lay saved state over this fresh grid; rebuild the occupancy from it."""
        state.write(self, self._ATTRIBUTES, saved)
        self.ledger.set_counts(saved["ledger"])
        start = saved["start"]
        # whole cells until odometry noise shifts them (``_measure_moves``), as the run held them
        whole = np.array_equal(start, np.rint(start))
        self._start = start.astype(np.int64) if whole else start
        t = self.tables
        size = self._items.shape[0]
        self._occ[t.pad : t.pad + size, t.pad : t.pad + size] = self._items
        self._flat = self._occ.reshape(-1)
        self._flat[self._loc] = _ROBOT
        self._scanned = None

    def place(self, cells: np.ndarray, headings: Sequence[int]) -> None:
        """Put the robots on chosen free cells with chosen headings (for hand-built scenes).

        The cells become the robots' start cells, i.e. their path-integration origins.

        Args:
            cells: ``(n, 2)`` distinct item-free cells inside the arena.
            headings: ``n`` heading indices 0..7 (multiples of 45 degrees).
        """
        t = self.tables
        cells = np.asarray(cells, dtype=np.int64).reshape(self.n_robots, 2)
        loc = (cells[:, 0] + t.pad) * t.width + (cells[:, 1] + t.pad)
        self._occupy(self._loc, 0)
        if len(set(loc.tolist())) != loc.size or self._flat[loc].any():
            self._occupy(self._loc, _ROBOT)
            raise ValueError("robots need distinct free cells inside the arena")
        self._loc = loc
        self._occupy(loc, _ROBOT)
        self._start = cells.copy()
        self._h = np.asarray(headings, dtype=np.int64).reshape(self.n_robots) % N_DIR
        self._builder = PerceptionBuilder(self)
        self._arrays = SwarmSensing(self)

    def place_robots(self, poses: Sequence[tuple[float, float, float]]) -> None:
        """:meth:`place` in the contract's units (``epuck_swarm.checks.place_robots``).

        Each pose ``(x, y, heading)`` is a cell centre (cells) and a multiple of 45 degrees
        (rad); anything else, or cells :meth:`place` refuses, is a ValueError.
        """
        p = np.asarray(poses, dtype=float).reshape(self.n_robots, 3)
        cells = np.rint(p[:, :2] - 0.5)
        q = np.rint(p[:, 2] / (math.pi / 4))
        if np.abs(p[:, :2] - 0.5 - cells).max() > EDGE_EPS or (
            np.abs(p[:, 2] - q * (math.pi / 4)).max() > EDGE_EPS
        ):
            raise ValueError("grid poses are cell centres with headings in multiples of 45 deg")
        self.place(cells.astype(np.int64), (q.astype(np.int64) % N_DIR).tolist())

    # ----------------------------------------------------------------- geometry helpers
    def cells(self) -> np.ndarray:
        """``(n, 2)`` int cell of every robot."""
        return self.tables.cells(self._loc)

    def headings(self) -> np.ndarray:
        """``(n,)`` heading index (0..7, multiples of 45 degrees) of every robot."""
        return self._h.copy()

    def sink_zone(self, kind: Kind) -> tuple[int, int, int, int]:
        """Inclusive cell bounds ``(x_lo, x_hi, y_lo, y_hi)`` of the delivery zone of ``kind``.

        The zone is the sink's cells (``x0 <= x < x1``, likewise y) and their 8-neighbours.
        """
        s = self._sinks[kind]
        return s.x0 - 1, s.x1, s.y0 - 1, s.y1

    def at_sink(self, kind: Kind, cells: np.ndarray | None = None) -> np.ndarray:
        """Whether each robot is on or 8-adjacent to a cell of the sink of ``kind``."""
        c = self.cells() if cells is None else cells
        x_lo, x_hi, y_lo, y_hi = self.sink_zone(kind)
        return (c[:, 0] >= x_lo) & (c[:, 0] <= x_hi) & (c[:, 1] >= y_lo) & (c[:, 1] <= y_hi)

    def _occupy(self, cells, code) -> None:
        """Write ``code`` into flat occupancy cells, dropping the kept scan.

        Every change of the occupancy after construction goes through here, so the scan that
        :meth:`scan_all` keeps for the avoidance can never be stale.
        """
        self._flat[cells] = code
        self._scanned = None

    def scan_all(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every robot's eight directional scans, reused until the occupancy changes.

        Returns:
            ``(n, 8)`` steps to the first occupied cell along each absolute direction
            (0 = nothing within the scan), ``(n, 8)`` that cell's code and ``(n, 8)`` the
            adjacent cell's code (:func:`.grid_kernels.scan`).
        """
        if self._scanned is None:
            self._scanned = grid_kernels.scan(self._flat, self._loc, self.tables.ray_offsets)
        return self._scanned

    # ----------------------------------------------------------------- Backend protocol
    def sense(self) -> list[Perception | None]:
        """Every robot's Perception, computed for the whole swarm at once (None if destroyed)."""
        t0 = time.perf_counter()
        out = mechanics.mask_perceptions(self._builder.build(), self.disabled)
        self.timing["sensing"] += time.perf_counter() - t0
        return out

    def take_outbox(self) -> mechanics.Broadcasts:
        """The broadcasts of the last step with their senders' cell centres, emptied."""
        out, self._outbox = self._outbox, mechanics.NO_BROADCASTS
        return out

    def centres(self) -> np.ndarray:
        """``(n, 2)`` float cell centre (x + 0.5, y + 0.5) of every robot."""
        return self.cells() + 0.5

    def step(self, actions: Sequence[Action]) -> None:
        """Grips (seeded random order), releases, broadcasts, then motion."""
        if len(actions) != self.n_robots:
            raise ValueError(f"{len(actions)} actions for {self.n_robots} robots")
        actions = mechanics.mask_actions(actions, self.disabled)
        columns = list(zip(*actions, strict=True))  # one tuple per Action field, at C speed
        headings, speeds, avoids, grips, releases, broadcasts = columns[:6]
        wheeled = columns[7]
        if wheeled.count(None) != len(wheeled):
            raise ValueError("Action.wheels needs the continuous backend")
        # NOTHING and False are falsy; counting NOTHING skips Enum truthiness (slow). A
        # broadcast is anything but None, a falsy payload (0, "") included.
        silent = broadcasts.count(None) == len(broadcasts)
        if grips.count(_NO_GRIP) != len(grips) or any(releases):
            robots = range(len(actions))
            special = sorted({*compress(robots, grips), *compress(robots, releases)})
            self._special(special, grips, releases, headings)
        # The senders' cells before the move: a broadcast is heard from where it was made.
        self._outbox = (
            mechanics.NO_BROADCASTS
            if silent
            else mechanics.collect_broadcasts(actions, *self.centres().T)
        )
        bearing = np.array([_NAN if h is None else h for h in headings], dtype=float)
        self._move(bearing, np.array(speeds, dtype=float), np.array(avoids, dtype=bool))

    def step_columns(self, cmd: Commands) -> None:
        """:meth:`step` for actions as columns (the swarm path; ``epuck_swarm.swarm``)."""
        if len(cmd) != self.n_robots:
            raise ValueError(f"{len(cmd)} actions for {self.n_robots} robots")
        if cmd.wheeled.any():
            raise ValueError("Action.wheels needs the continuous backend")
        d = self.disabled
        grip, release, heading = cmd.grip, cmd.release, cmd.heading
        broadcast = cmd.broadcast
        if d.any():  # a wreck neither moves, grips, releases nor broadcasts
            grip = np.where(d, 0, grip)
            release = release & ~d
            heading = np.where(d, _NAN, heading)
            broadcast = broadcast & ~d
        special = np.flatnonzero((grip != 0) | release)
        if special.size:
            self._special(special.tolist(), grip.tolist(), release.tolist(), heading.tolist())
        if broadcast.any():
            senders = np.flatnonzero(broadcast)
            c = self.centres()
            self._outbox = mechanics.Broadcasts(
                senders, c[senders, 0], c[senders, 1], cmd.payload[senders]
            )
        else:
            self._outbox = mechanics.NO_BROADCASTS
        self._move(heading.copy(), cmd.speed, cmd.avoid)

    def sense_arrays(self) -> Senses:
        """Every robot's senses as arrays (the swarm path): what :meth:`sense` would give."""
        t0 = time.perf_counter()
        out = self._arrays.senses()
        self.timing["sensing"] += time.perf_counter() - t0
        return out

    def _special(
        self, special: list[int], grips: Sequence, releases: Sequence, headings: Sequence
    ) -> None:
        """The grips (in a seeded random order) and releases of the robots in ``special``.

        ``grips``, ``releases`` and ``headings`` are indexed by robot (a heading None or
        NaN: the action has none).
        """
        grippers = [i for i in special if grips[i] and not self._carry[i]]
        if len(grippers) > 1:
            grippers = [grippers[j] for j in self._rng.permutation(len(grippers)).tolist()]
        for i in grippers:
            self._grip(i, int(grips[i]), headings[i])
        cells = self.cells()  # grips move no robot
        for i in special:
            if releases[i] and self._carry[i]:
                carried = Kind(int(self._carry[i]))
                cell = cells[i : i + 1]
                here = next(
                    (k for k in (carried, _other(carried)) if self.at_sink(k, cell)[0]), None
                )
                if self.ledger.try_release(carried, here):
                    self._carry[i] = 0

    def _grip(self, i: int, kind: int, heading: float | None) -> None:
        """Take the adjacent item of the asked kind nearest the heading, if there is one."""
        q0 = int(self._h[i])
        bearing = heading if heading and heading == heading else 0.0  # None, NaN: none
        goal = q0 * math.pi / 4 + bearing
        for q in _nearest_directions(goal):
            cell = int(self._loc[i] + self.tables.neighbour_offsets[q])
            if self._flat[cell] == kind:
                self._occupy(cell, 0)
                t = self.tables
                self._items[cell // t.width - t.pad, cell % t.width - t.pad] = 0
                self.ledger.pick(Kind(kind))
                self._carry[i] = kind
                return

    def _move(self, bearing: np.ndarray, speeds: np.ndarray, avoids: np.ndarray) -> None:
        """Turn the bearings (NaN: stop), speeds and avoid flags into cell moves."""
        bearing[speeds <= 0] = _NAN
        idx = np.flatnonzero(~np.isnan(bearing))
        if idx.size == 0:
            return
        theta = self._h[idx] * (math.pi / 4) + bearing[idx]
        avoid = avoids[idx]
        q = np.rint(theta / (math.pi / 4)).astype(np.int64) % N_DIR
        t0 = time.perf_counter()
        if avoid.any():
            q[avoid] = self._attractor(idx[avoid], theta[avoid])
        t1 = time.perf_counter()
        self._resolve(idx, q)
        self.timing["avoidance"] += t1 - t0
        self.timing["moves"] += time.perf_counter() - t1

    def _attractor(self, idx: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """The local attractor (a direction 0..7) of each avoiding robot (algorithms.md §3)."""
        nav = self.engine.navigation
        opt = self.options
        all_steps, _, all_first = self.scan_all()
        return grid_kernels.attractors(
            theta,
            all_steps[idx],
            all_first[idx],
            DIR_ANGLES,
            self.tables.clarity_reading,
            nav.field_of_view / 2,
            EDGE_EPS,
            nav.avoid_weight,
            opt.tie_break,
            opt.skip_blocked,
            opt.cut_corners,
            _BLOCKED_PENALTY,
        )

    def _resolve(self, idx: np.ndarray, q: np.ndarray) -> None:
        """Carry out the moves in rounds, conflicts settled by a seeded random order."""
        priority = self._rng.permutation(self.n_robots)
        flat, loc = self._flat, self._loc
        if not self.options.cut_corners:  # items and walls stay put while robots move
            first = flat[loc[idx][:, None] + self.tables.neighbour_offsets[None, :]]
            keep = ~_corner_blocked(first)[np.arange(idx.size), q]
            idx, q = idx[keep], q[keep]
        target = loc[idx] + self.tables.neighbour_offsets[q]
        moved, delta, rounds, idx, target, q = grid_kernels.resolve(
            flat, loc, self._h, idx, q, target, priority
        )
        if moved.size:
            self._scanned = None
            for start, stop in pairwise([0, *np.cumsum(rounds).tolist()]):
                self._measure_moves(moved[start:stop], delta[start:stop])
        if idx.size and self.options.swap:
            self._swap(idx, target, q, priority)

    def _swap(
        self, idx: np.ndarray, target: np.ndarray, q: np.ndarray, priority: np.ndarray
    ) -> None:
        """Blocked robots pass the blocked robot they push against if it pushes back.

        Robot i wants the cell of robot j, and j, blocked too, wants to move towards i (its
        direction within 45 degrees of the one from j to i): they trade cells. Pairs are
        taken in this step's seeded priority order, each robot in one pair at most.
        """
        loc = self._loc
        si, sj, sq = grid_kernels.swap_pairs(loc, idx, target, q, priority, N_DIR)
        if not si.size:
            return
        li, lj = loc[si].copy(), loc[sj].copy()
        self._measure_moves(si, lj - li)
        self._measure_moves(sj, li - lj)
        loc[si], loc[sj] = lj, li
        self._h[si], self._h[sj] = sq, (sq + N_DIR // 2) % N_DIR
        self._scanned = None  # the same cells hold robots, but not the same robots

    def _measure_moves(self, robots: np.ndarray, delta: np.ndarray) -> None:
        """Odometry noise: each move is measured as the true one times (1 + N(0, sigma)).

        The error is kept as a shift of the robot's PI origin (``_start``), which is what
        the position estimate is measured from. Nothing is drawn when sigma is 0.
        """
        sigma = self.engine.physics.odometry_noise
        if sigma <= 0 or not robots.size:
            return
        w = self.tables.width
        step = np.stack([np.rint(delta / w), delta - np.rint(delta / w) * w], axis=1)
        if self._start.dtype.kind != "f":
            self._start = self._start.astype(float)
        self._start[robots] -= step * self._rng.normal(0.0, sigma, size=(robots.size, 1))

    def disable(self, ids: Sequence[int]) -> None:
        """Destroy robots: they stay on their cells as obstacles and never sense or move again.

        A carried item is put down on the nearest free non-sink cell within 3 cells, ties to
        the smaller x, then y (:func:`.mechanics.put_down_cell`, ``ItemLedger.lose_carried``);
        if there is none, the wreck keeps it (still counted as carried).

        Args:
            ids: robot indices; already destroyed ones are ignored.
        """
        for i in sorted({int(i) for i in ids}):
            if self.disabled[i]:
                continue
            self.disabled[i] = True
            kind = int(self._carry[i])
            if not kind:
                continue
            centre = tuple(self.centres()[i].tolist())
            cell = mechanics.put_down_cell(
                centre, self._items, self.world.sinks, reach=3, occupied=self.occupancy()
            )
            if cell is None:
                continue
            (x, y), t = cell, self.tables
            self._occupy((x + t.pad) * t.width + y + t.pad, kind)
            self._items[x, y] = kind
            self.ledger.lose_carried(Kind(kind))
            self._carry[i] = 0

    def poses(self) -> np.ndarray:
        """``(n, 3)``: cell centres (x + 0.5, y + 0.5) and heading (rad)."""
        t = self.tables
        return grid_kernels.poses(self._loc, t.width, t.pad, self._h, _HEADING_ANGLES)

    def carried(self) -> np.ndarray:
        """``(n,)`` Kind value carried by each robot (0 for none)."""
        return self._carry.copy()

    def lattice(self) -> np.ndarray:
        """The current item lattice, read-only."""
        v = self._items.view()
        v.setflags(write=False)
        return v

    def world_counts(self) -> dict[Kind, int]:
        """Items of each kind on the lattice, counted from the padded occupancy grid."""
        t = self.tables
        inner = self._occ[t.pad : -t.pad, t.pad : -t.pad]
        counts = {k: int(np.count_nonzero(inner == k)) for k in (Kind.P, Kind.NP)}
        if any(counts[k] != int(np.count_nonzero(self._items == k)) for k in counts):
            raise AssertionError("grid occupancy and item lattice disagree")
        return counts

    def occupancy(self) -> np.ndarray:
        """The ``(size, size)`` occupancy (items and robots, Kind values), read-only."""
        t = self.tables
        v = self._occ[t.pad : -t.pad, t.pad : -t.pad].view()
        v.setflags(write=False)
        return v


def _other(kind: Kind) -> Kind:
    return Kind.NP if kind == Kind.P else Kind.P
