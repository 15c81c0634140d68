"""The naive forager (algorithms.md §4.1), driven with hand-built Perceptions."""

from dataclasses import replace

import pytest
from epuck_swarm.controllers.naive import Naive, NaiveParams, build_swarm

from epuck_swarm.contract import STOP, Action, Kind
from epuck_swarm.errors import ConfigError
from epuck_swarm.testing import feed, perceive, rng, seen, sink

PARAMS = NaiveParams()


def robot(kind=Kind.P, **changes) -> Naive:
    return Naive(replace(PARAMS, **changes), rng(1), kind)


def test_starts_exploring_as_a_forager_with_its_type():
    swarm = build_swarm(PARAMS, [Kind.P, Kind.NP], [rng(1), rng(2)])
    assert [(r.state, r.role, r.item_type) for r in swarm] == [
        ("explore", "forager", Kind.P),
        ("explore", "forager", Kind.NP),
    ]


def test_explore_walks_past_other_types_and_keeps_walking_on_the_step_it_sees_its_own():
    r = robot(Kind.P)
    act = r.act(perceive(camera=[seen(Kind.NP), seen(Kind.ROBOT)]))
    assert r.state == "explore" and act.avoid and act.heading is not None
    act = r.act(perceive(camera=[seen(Kind.P, 0.4, 2.0)]))
    assert r.state == "approach"
    assert act.avoid and act.heading is not None  # the walk's step, not yet the approach
    assert r.act(perceive(camera=[seen(Kind.P, 0.4, 2.0)])) == Action(
        heading=0.4, avoid=False, target=2.0
    )


def test_one_state_per_step_from_sighting_to_delivery():
    """See, grip, note the grip took, home, offload, note the delivery: one step each."""
    r = robot(Kind.NP)
    near = perceive(camera=[seen(Kind.NP, distance=1.0)], loadable=[Kind.NP])
    r.act(near)
    assert r.act(near) == Action(heading=None, grip=Kind.NP)
    assert r.act(perceive(carrying=Kind.NP)) == STOP
    assert r.state == "home"
    assert r.act(perceive(carrying=Kind.NP, sink_np=sink(-0.3))) == Action(heading=-0.3)
    assert r.act(perceive(carrying=Kind.NP, sink_np=sink(here=True))) == Action(
        heading=None, release=True
    )
    assert r.act(perceive()) == STOP
    assert r.state == "explore"


def test_home_follows_the_carried_items_sink_not_its_own_type():
    r = robot(Kind.P)
    r.act(perceive(carrying=Kind.NP))  # holding an item it never put down
    assert r.state == "home"
    act = r.act(perceive(carrying=Kind.NP, sink_p=sink(here=True), sink_np=sink(1.0)))
    assert act == Action(heading=1.0)


def test_an_unreachable_item_is_given_up_after_t_load_then_ignored_as_long():
    r = robot(Kind.P, t_load=3)
    view = perceive(camera=[seen(Kind.P, 0.3)])
    r.act(view)
    assert feed(r, view, 3) == Action(heading=0.3, avoid=False, target=3.0)
    assert r.act(view) == STOP
    assert r.state == "explore"
    act = feed(r, view, 3)
    assert r.state == "explore" and act.avoid
    r.act(view)
    assert r.state == "approach"


def test_an_item_taken_by_another_robot_sends_it_back_to_explore():
    r = robot(Kind.P)
    r.act(perceive(camera=[seen(Kind.P)]))
    assert r.act(perceive()) == STOP
    assert r.state == "explore"


def test_the_same_seed_walks_the_same_way():
    a, b = robot(Kind.P), robot(Kind.P)
    assert [a.act(perceive()).heading for _ in range(50)] == [
        b.act(perceive()).heading for _ in range(50)
    ]


@pytest.mark.parametrize(
    "change", [{"t_load": 0}, {"t_load": 1.5}, {"walk_max_length": -1.0}, {"walk_wall_window": 4.0}]
)
def test_bad_parameters_are_config_errors(change):
    with pytest.raises(ConfigError, match="naive"):
        replace(PARAMS, **change)
