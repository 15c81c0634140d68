"""The conformance suite: :mod:`epuck_swarm.checks` on both backends and every controller.

As Gymnasium's env checker runs over every registered environment, the backend scenes run on
``grid`` and ``continuous`` alike, and the controller checks over ``registry.names()`` x both
backends, one test per scene or check so that a failure names it. The scenes and checks
themselves live in the package (``epuck_swarm/checks``), where a new backend's or
controller's author runs them too; the tests here also hold the checker to its own promises.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from epuck_swarm import registry
from epuck_swarm.backends.grid import GridBackend
from epuck_swarm.checks import (
    CONTROLLER_CHECKS,
    SCENE_NAMES,
    ConformanceError,
    check_backend,
    check_controller,
    place_robots,
)
from epuck_swarm.checks.scenes import hand_world
from epuck_swarm.config import Engine
from epuck_swarm.contract import STOP, Action

BACKENDS = ("grid", "continuous")
PER_BACKEND = [c for c in CONTROLLER_CHECKS if c != "parameters"]


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("scene", SCENE_NAMES)
def test_backend_scene(scene, backend):
    check_backend(backend, scenes=[scene])


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", registry.names())
@pytest.mark.parametrize("check", PER_BACKEND)
def test_controller_check(check, name, backend):
    check_controller(name, backends=[backend], checks=[check])


@pytest.mark.parametrize("name", registry.names())
def test_controller_validates_every_parameter(name):
    check_controller(name, checks=["parameters"])


# --------------------------------------------------------------------- the checker itself
class LateGrid(GridBackend):
    """The grid as it was: a broadcast is heard from the sender's cell after its move."""

    def step(self, actions):
        super().step(actions)
        sent = self._outbox
        if sent.senders.size:
            now = self.centres()[sent.senders]
            self._outbox = sent._replace(x=now[:, 0], y=now[:, 1])


def test_a_broken_backend_fails_the_named_scene_with_the_contract():
    check_backend(
        LateGrid, body="grid", scenes=["broadcast_heard_next_step_inside_the_radius_only"]
    )
    with pytest.raises(ConformanceError) as caught:
        check_backend(LateGrid, body="grid")  # every scene, in order: this one fails first
    e = caught.value
    assert isinstance(e, AssertionError)
    assert e.check == "broadcast_from_a_moving_sender" and e.where == "grid body"
    assert e.detail == "the robot 5 cells west heard 0 messages, expected 1"
    message = str(e)
    assert message.startswith("conformance check 'broadcast_from_a_moving_sender' failed")
    assert "contract: Message: a broadcast made in step t is heard once" in message
    assert "the sender's centre when it broadcast" in message


def test_a_variant_is_named_and_other_errors_say_where_they_came_from():
    class NoDiagonalGrip(GridBackend):
        def sense(self):
            return [p if p is None else p._replace(loadable=frozenset()) for p in super().sense()]

    scene = "gripper_reaches_round_on_the_grid_and_ahead_in_the_continuous_world"
    with pytest.raises(ConformanceError, match=rf"'{scene}\[behind\]' failed \(grid body\)"):
        check_backend(NoDiagonalGrip, body="grid", scenes=[scene])

    class Crashes(GridBackend):
        def poses(self):
            raise RuntimeError("no poses today")

    with pytest.raises(RuntimeError) as caught:
        check_backend(Crashes, body="grid", scenes=["stop_stands_still"])
    assert "in conformance scene 'stop_stands_still'" in caught.value.__notes__[0]


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="body"):
        check_backend(GridBackend)  # a callable must say which body it claims
    with pytest.raises(ValueError, match="no conformance scenes"):
        check_backend("grid", scenes=["no_such_scene"])
    with pytest.raises(ValueError, match="no built-in backend"):
        check_backend("hex")
    with pytest.raises(ValueError, match="no controller checks"):
        check_controller("naive", checks=["fast"])


def test_placement_protocol():
    world = hand_world()
    b = GridBackend(world, Engine(), 2, seed=0)
    place_robots(b, [(3.5, 4.5, math.pi / 2), (10.5, 10.5, -3 * math.pi / 4)])
    assert b.cells().tolist() == [[3, 4], [10, 10]] and b.headings().tolist() == [2, 5]
    assert b.sense()[0].position == (0.0, 0.0)  # the placed cell is the PI origin
    for off in [(3.7, 4.5, 0.0), (3.5, 4.5, 0.3)]:
        with pytest.raises(ValueError, match="cell centres"):
            place_robots(b, [off, (10.5, 10.5, 0.0)])
    with pytest.raises(TypeError, match="place_robots"):
        place_robots(object(), [(0.5, 0.5, 0.0)])
    placed = []

    class OneByOne:
        def place_robot(self, i, x, y, heading):
            placed.append((i, x, y, heading))

    place_robots(OneByOne(), [(0.5, 1.5, 0.0), (2.5, 3.5, 1.0)])
    assert placed == [(0, 0.5, 1.5, 0.0), (1, 2.5, 3.5, 1.0)]


def test_an_unregistered_spec_is_checked_and_forgotten_again():
    naive = registry.get("naive")
    copy = dataclasses.replace(naive, name="naive_copy")
    assert "naive_copy" not in registry.names()
    check_controller(copy, backends=["grid"], checks=["acts"])
    assert "naive_copy" not in registry.names()
    lying = dataclasses.replace(naive, name="naive_liar", states=("explore",))
    with pytest.raises(ConformanceError, match=r"'acts' failed \(naive_liar on grid\): states"):
        check_controller(lying, backends=["grid"], checks=["acts"])
    assert "naive_liar" not in registry.names()


def test_the_shared_delivery_is_what_the_grid_uses():
    """The moving sender on the grid, by hand: heard from its cell before the move."""
    b = GridBackend(hand_world(), Engine(), 2, seed=0)
    b.place(np.array([(10, 10), (5, 10)]), [0, 0])
    b.sense()
    b.step([Action(heading=0.0, avoid=False, broadcast="here"), STOP])
    assert b.cells()[0].tolist() == [11, 10]  # it moved: 6 cells from the listener now
    (m,) = b.sense()[1].messages
    assert (m.payload, m.distance, m.bearing) == ("here", 5.0, 0.0)
