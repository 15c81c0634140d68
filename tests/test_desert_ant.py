"""The desert-ant state machine (SPEC 4.2), driven with hand-built Perceptions."""

import math

import pytest
from perceptions import perceive, rng, run, seen, sink

from controllers.desert_ant import DesertAnt, DesertAntParams, build_swarm
from epuck_swarm.contract import Action, Kind
from epuck_swarm.errors import ConfigError

PARAMS = DesertAntParams()


def ant(kind=Kind.P, **changes) -> DesertAnt:
    from dataclasses import replace

    return DesertAnt(replace(PARAMS, **changes), rng(1), kind)


def loaded_at_site(kind=Kind.P, site=(12.0, 5.0)) -> DesertAnt:
    """An ant that gripped an item at ``site`` and now carries it (state home)."""
    a = ant(kind)
    a.act(perceive(camera=[seen(kind)]))
    a.act(perceive(camera=[seen(kind, distance=1.0)], loadable=[kind], position=site))
    return a


def test_starts_exploring_as_a_forager_with_its_type():
    swarm = build_swarm(PARAMS, [Kind.P, Kind.NP], [rng(1), rng(2)])
    assert [(a.state, a.role, a.item_type) for a in swarm] == [
        ("explore", "forager", Kind.P), ("explore", "forager", Kind.NP)]


def test_explore_is_a_random_walk_that_ignores_other_item_types():
    a = ant(Kind.P)
    act = a.act(perceive(camera=[seen(Kind.NP), seen(Kind.ROBOT)]))
    assert a.state == "explore"
    assert act.heading is not None and act.avoid and act.grip == Kind.NOTHING
    # the same seed walks the same way
    b = ant(Kind.P)
    assert b.act(perceive()).heading == act.heading


def test_explore_to_load_on_seeing_its_type_drives_straight_at_it():
    a = ant(Kind.NP)
    act = a.act(perceive(camera=[seen(Kind.P, 0.1), seen(Kind.NP, 0.7, 4.0)]))
    assert a.state == "load"
    assert act == Action(heading=0.7, avoid=False, target=4.0)


def test_load_grips_and_memorises_the_pi_vector():
    a = ant(Kind.P)
    a.act(perceive(camera=[seen(Kind.P)]))
    act = a.act(perceive(camera=[seen(Kind.P, distance=1.0)], loadable=[Kind.P],
                         position=(7.0, -3.0)))
    assert act == Action(heading=None, grip=Kind.P)
    assert a.site == (7.0, -3.0)
    assert a.state == "load"


def test_load_to_home_when_the_grip_took():
    a = loaded_at_site(Kind.NP)
    act = a.act(perceive(carrying=Kind.NP, sink_p=sink(0.2), sink_np=sink(-0.4)))
    assert a.state == "home"
    assert act == Action(heading=-0.4)  # the beacon of the carried type's sink


def test_load_to_explore_when_the_item_is_gone():
    a = ant(Kind.P)
    a.act(perceive(camera=[seen(Kind.P)]))
    act = a.act(perceive())
    assert a.state == "explore"
    assert act.heading is not None and act.grip == Kind.NOTHING


def test_load_gives_up_an_unreachable_item_after_t_load():
    a = ant(Kind.P, t_load=3)
    view = perceive(camera=[seen(Kind.P, 0.3)])
    assert run(a, view, 3) == Action(heading=0.3, avoid=False, target=3.0)
    assert a.state == "load"
    act = a.act(view)
    assert a.state == "explore" and act.avoid  # walks away, blind to the item for t_load steps
    run(a, view, 2)
    assert a.state == "explore"
    a.act(view)
    assert a.state == "load"


def test_home_to_offload_at_the_sink_then_locate():
    a = loaded_at_site(Kind.P, site=(12.0, 5.0))
    a.act(perceive(carrying=Kind.P))
    act = a.act(perceive(carrying=Kind.P, sink_p=sink(here=True)))
    assert (a.state, act) == ("offload", Action(heading=None, release=True))
    act = a.act(perceive(position=(0.0, 0.0), heading=math.pi / 2))
    assert a.state == "locate"
    assert act.heading == pytest.approx(math.atan2(5.0, 12.0) - math.pi / 2)
    assert act.avoid and act.grip == Kind.NOTHING


def test_home_ignores_the_other_sink():
    a = loaded_at_site(Kind.P)
    act = a.act(perceive(carrying=Kind.P, sink_np=sink(here=True), sink_p=sink(1.0)))
    assert (a.state, act) == ("home", Action(heading=1.0))


def test_offload_refused_goes_home_again():
    a = loaded_at_site(Kind.P)
    a.act(perceive(carrying=Kind.P, sink_p=sink(here=True)))
    act = a.act(perceive(carrying=Kind.P, sink_p=sink(0.5)))
    assert (a.state, act) == ("home", Action(heading=0.5))


def _locating(kind=Kind.P, site=(12.0, 5.0), **changes) -> DesertAnt:
    a = ant(kind, **changes)
    a.act(perceive(camera=[seen(kind)]))
    a.act(perceive(camera=[seen(kind, distance=1.0)], loadable=[kind], position=site))
    a.act(perceive(carrying=kind, sink_p=sink(here=True), sink_np=sink(here=True)))
    a.act(perceive())
    assert a.state == "locate"
    return a


def test_locate_keeps_walking_until_arrived_even_past_items():
    a = _locating(Kind.P)
    act = a.act(perceive(position=(5.0, 5.0), camera=[seen(Kind.P)]))
    assert a.state == "locate"
    assert act == Action(heading=0.0)


def test_locate_arrived_with_an_item_there_loads_it():
    a = _locating(Kind.P)
    act = a.act(perceive(position=(11.0, 5.0), camera=[seen(Kind.P, -0.5, 2.0)]))
    assert (a.state, act) == ("load", Action(heading=-0.5, avoid=False, target=2.0))


def test_locate_arrived_with_nothing_there_explores():
    a = _locating(Kind.P)
    act = a.act(perceive(position=(12.0, 6.4), camera=[seen(Kind.NP)]))
    assert a.state == "explore"
    assert act.heading is not None


def test_locate_arrival_radius_is_the_boundary():
    a = _locating(Kind.P)
    a.act(perceive(position=(12.0, 5.0 + PARAMS.arrival_radius + 0.01)))
    assert a.state == "locate"
    a.act(perceive(position=(12.0, 5.0 + PARAMS.arrival_radius)))
    assert a.state == "explore"


def test_locate_gives_up_after_t_forage_and_behaves_as_arrived():
    a = _locating(Kind.P, t_forage=4)
    far = perceive(position=(-30.0, 0.0))
    run(a, far, 3)
    assert a.state == "locate"
    a.act(perceive(position=(-30.0, 0.0), camera=[seen(Kind.P)]))
    assert a.state == "load"


def test_item_type_never_changes():
    a = _locating(Kind.NP)
    a.act(perceive(position=(12.0, 5.0), camera=[seen(Kind.P)]))
    assert (a.state, a.item_type) == ("explore", Kind.NP)
    run(a, perceive(camera=[seen(Kind.P)]), 500)
    assert a.item_type == Kind.NP


@pytest.mark.parametrize("change", [{"t_load": 0}, {"arrival_radius": -1.0},
                                    {"walk_max_length": float("nan")}, {"t_forage": 2.5}])
def test_bad_parameters_are_config_errors(change):
    from dataclasses import replace

    with pytest.raises(ConfigError, match="desert_ant"):
        replace(PARAMS, **change)
