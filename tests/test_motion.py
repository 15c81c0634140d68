"""Motion measures (stuck robot-steps, grips, round trips) on hand-built scenes, both backends."""

import math

import numpy as np
import pytest

from epuck_swarm.backends.continuous import ContinuousBackend
from epuck_swarm.backends.grid import GridBackend
from epuck_swarm.config import Engine
from epuck_swarm.contract import STOP, Action, Kind
from epuck_swarm.motion import STUCK_DISTANCE
from epuck_swarm.plan import resolve
from epuck_swarm.recorder import Recorder
from epuck_swarm.runspec import RunSpec
from epuck_swarm.trial import Trial
from tests.helpers import hand_world, place


class Fixed:
    """A controller that asks for the same action every step (a test stand-in for a mind)."""

    role, item_type = "forager", Kind.P

    def __init__(self, action: Action, state: str):
        self.action, self.state = action, state

    def act(self, p):
        return self.action


def trial_of(backend, world, controllers, steps):
    spec = RunSpec(
        backend="grid" if isinstance(backend, GridBackend) else "continuous",
        size=world.size,
        steps=steps,
        record_every=steps,
    )
    return Trial(resolve(spec, 0, world=world, n_robots=len(controllers)), backend, controllers)


# Robot 0 drives into the east wall, robot 1 cruises north in the open, robot 2 stands still.
WORLD = hand_world(12)
PUSH, CRUISE = Action(heading=0.0, avoid=False), Action(heading=0.0, avoid=False)


def three_robots(backend_name):
    if backend_name == "grid":
        b = GridBackend(WORLD, Engine(), 3, seed=0)
        b.place(np.array([(11, 5), (3, 3), (6, 8)]), [0, 2, 0])  # east, north, east
    else:
        b = ContinuousBackend(WORLD, Engine(), 3, seed=0)
        place(b, 0, 11.49, 5.5, 0.0)  # touching the east wall, facing it
        place(b, 1, 3.5, 3.5, math.pi / 2)
        place(b, 2, 6.5, 8.5, 0.0)
    return b


@pytest.mark.parametrize("backend_name", ["grid", "continuous"])
def test_stuck_is_a_move_asked_for_and_not_made(backend_name):
    b = three_robots(backend_name)
    ctrl = [Fixed(PUSH, "push"), Fixed(CRUISE, "cruise"), Fixed(STOP, "rest")]
    tr = trial_of(b, WORLD, ctrl, 6)
    result = tr.run()
    m = result.motion
    # 6 steps: robot 0 is stuck in all of them, robot 1 in none (it has 8 cells of room),
    # robot 2 never asked to move, so its steps are neither stuck nor moving.
    assert m["stuck_share"] == pytest.approx(6 / 12)
    assert m["stuck_share_by_state"] == {"cruise": 0.0, "push": 1.0}
    assert m["moving_share_by_state"] == {"cruise": 0.5, "push": 0.5}
    assert sum(m["stuck_counts"]) == 6
    assert m["stuck_cells"] == [11 * WORLD.size + 5]
    assert result.series["stuck_share"][-1] == pytest.approx(0.5)
    assert math.isnan(result.series["stuck_share"][0])


def test_the_stuck_threshold_is_a_tenth_of_a_cell():
    assert STUCK_DISTANCE == 0.1


@pytest.mark.parametrize("backend_name", ["grid", "continuous"])
def test_a_grip_with_nothing_in_reach_is_a_failed_grip(backend_name):
    world = hand_world(12, {(6, 6): Kind.P})
    if backend_name == "grid":
        b = GridBackend(world, Engine(), 2, seed=0)
        b.place(np.array([(5, 6), (2, 9)]), [0, 0])  # robot 0 next to the item, facing it
    else:
        b = ContinuousBackend(world, Engine(), 2, seed=0)
        place(b, 0, 5.6, 6.5, 0.0)
        place(b, 1, 2.5, 9.5, 0.0)
    grip = Action(heading=None, grip=Kind.P)
    tr = trial_of(b, world, [Fixed(grip, "load"), Fixed(grip, "load")], 3)
    m = tr.run().motion
    # Step 1: robot 0 takes the item (an attempt that took), robot 1 reaches nothing. Steps
    # 2-3: robot 0 carries (a grip request while carrying is no grip); robot 1 holds its
    # request, the same attempt, which has taken nothing when the trial ends: one failure.
    assert (m["grips"], m["failed_grips"], m["pickups"]) == (2, 1, 1)
    assert m["pickups_per_robot_step"] == pytest.approx(1 / 6)


class Scripted:
    """A controller that plays a list of actions, one a step (the last one from then on)."""

    role, item_type, state = "forager", Kind.P, "script"

    def __init__(self, actions):
        self.actions, self.t = list(actions), 0

    def act(self, p):
        a = self.actions[min(self.t, len(self.actions) - 1)]
        self.t += 1
        return a


def test_an_attempt_begins_when_the_request_rises_and_a_held_flag_is_one_attempt():
    world = hand_world(12, {(8, 3): Kind.P})
    b = GridBackend(world, Engine(), 2, seed=0)
    b.place(np.array([(3, 3), (2, 9)]), [0, 0])  # robot 0 five cells west of the item, facing it
    reach = Action(heading=0.0, avoid=False, grip=Kind.P)  # drives east, asking all the way
    ask, rest = Action(heading=None, grip=Kind.P), STOP
    robot_1 = [ask, ask, rest, ask, rest, rest, ask, ask]  # three rises, nothing in reach
    tr = trial_of(b, world, [Fixed(reach, "reach"), Scripted(robot_1)], 8)
    m = tr.run().motion
    # Robot 0 asks on every step of its approach and takes the item: one attempt, no failure
    # (counting every step's request would have made its approach four failed grips).
    # Robot 1: attempts at steps 1, 4 and 7; the first two end when it stops asking, the
    # third is still open, empty-handed, at the end: three failures.
    assert m["pickups"] == 1
    assert (m["grips"], m["failed_grips"]) == (1 + 3, 3)


@pytest.mark.parametrize("backend", ["grid", pytest.param("continuous", marks=pytest.mark.slow)])
def test_round_trips_are_delivery_to_delivery_and_add_up(backend):
    spec = RunSpec(
        backend=backend, size=20, density=0.15, swarm_density=0.5, steps=300, algorithm="naive"
    )
    r = Trial.build(spec, 4).run()
    m = r.motion
    assert m["round_trips"] == r.delivered_P + r.delivered_NP > 0
    assert m["round_trip_steps"] == pytest.approx(m["trip_out_steps"] + m["trip_home_steps"])
    assert 0 < m["trip_home_steps"] < spec.steps and 0 < m["trip_out_steps"] < spec.steps
    assert m["pickups"] == len(r.series["pickup_t"])


def test_recorder_exposes_the_meter():
    assert hasattr(Recorder(), "motion")
