"""The desert-ant state machine (algorithms.md §4.2), driven with hand-built Perceptions."""

import math

import pytest
from epuck_swarm.controllers.desert_ant import DesertAnt, DesertAntParams, build_swarm

from epuck_swarm.contract import STOP, Action, Kind
from epuck_swarm.errors import ConfigError
from epuck_swarm.testing import feed, perceive, rng, seen, sink

PARAMS = DesertAntParams()

#: Where an ant's PI frame puts both sinks when its first step reads the default beacons
#: (straight behind it, 20 cells) from the origin, heading 0.
NEST = (-20.0, 0.0)


def ant(kind=Kind.P, **changes) -> DesertAnt:
    from dataclasses import replace

    return DesertAnt(replace(PARAMS, **changes), rng(1), kind)


def loaded_at_site(kind=Kind.P, site=(12.0, 5.0), **changes) -> DesertAnt:
    """An ant that gripped an item at ``site`` on its last step (state load, grip pending)."""
    a = ant(kind, **changes)
    a.act(perceive(camera=[seen(kind)]))  # explore sees it: load from the next step
    a.act(perceive(camera=[seen(kind, distance=1.0)], loadable=[kind], position=site))
    return a


def homing(kind=Kind.P, site=(12.0, 5.0), **changes) -> DesertAnt:
    """An ant whose grip took: it carries an item and is in state home."""
    a = loaded_at_site(kind, site, **changes)
    assert a.act(perceive(carrying=kind, position=site)) == STOP
    assert a.state == "home"
    return a


def test_starts_exploring_as_a_forager_with_its_type():
    swarm = build_swarm(PARAMS, [Kind.P, Kind.NP], [rng(1), rng(2)])
    assert [(a.state, a.role, a.item_type) for a in swarm] == [
        ("explore", "forager", Kind.P),
        ("explore", "forager", Kind.NP),
    ]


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
    view = perceive(camera=[seen(Kind.P, 0.1), seen(Kind.NP, 0.7, 4.0)])
    act = a.act(view)
    assert a.state == "load"
    assert act.heading is not None and act.avoid  # this step still walks (one state a step)
    assert a.act(view) == Action(heading=0.7, avoid=False, target=4.0)


def test_a_state_change_takes_effect_on_the_next_step_only():
    """algorithms.md §4: a state runs once per step, so seeing, reaching and gripping are 3
    steps."""
    a = ant(Kind.P)
    near = perceive(camera=[seen(Kind.P, distance=1.0)], loadable=[Kind.P])
    assert a.act(near).grip == Kind.NOTHING  # explore: sees it
    assert a.act(near) == Action(heading=None, grip=Kind.P)  # load: grips
    assert a.act(perceive(carrying=Kind.P)) == STOP  # load: the grip took, home next
    assert a.state == "home"


def test_load_grips_and_memorises_the_pi_vector():
    a = ant(Kind.P)
    a.act(perceive(camera=[seen(Kind.P)]))
    act = a.act(
        perceive(camera=[seen(Kind.P, distance=1.0)], loadable=[Kind.P], position=(7.0, -3.0))
    )
    assert act == Action(heading=None, grip=Kind.P)
    assert a.site == (7.0, -3.0)
    assert a.state == "load"


def test_load_to_home_when_the_grip_took():
    a = homing(Kind.NP, site=(0.0, 0.0))
    act = a.act(perceive(carrying=Kind.NP, sink_p=sink(0.2), sink_np=sink(-0.4), position=NEST))
    assert act == Action(heading=-0.4)  # at the remembered nest: the carried type's beacon


def test_home_by_pi_heads_for_the_sink_where_its_first_step_saw_it():
    a = ant(Kind.P)
    a.act(perceive(camera=[seen(Kind.P)], sink_p=sink(math.pi / 2, 10.0)))
    assert a.nest[Kind.P] == pytest.approx((0.0, 10.0))
    a.act(perceive(camera=[seen(Kind.P, distance=1.0)], loadable=[Kind.P], position=(12.0, 5.0)))
    a.act(perceive(carrying=Kind.P, position=(12.0, 5.0)))
    assert a.state == "home"
    act = a.act(perceive(carrying=Kind.P, position=(10.0, 10.0), sink_p=sink(0.5)))
    assert abs(act.heading) == pytest.approx(math.pi)  # the PI vector west to (0, 10)
    act = a.act(perceive(carrying=Kind.P, position=(PARAMS.pi_handover, 10.0), sink_p=sink(0.5)))
    assert act == Action(heading=0.5)  # within pi_handover the beacon finishes the trip


def test_home_by_pi_heads_for_where_it_last_delivered_that_kind():
    a = _locating(Kind.P, nest=(-4.0, 3.0))
    assert a.nest[Kind.P] == (-4.0, 3.0) and a.nest[Kind.NP] == pytest.approx(NEST)
    a.act(perceive(position=(12.0, 5.0), camera=[seen(Kind.P, distance=1.0)]))  # load next
    a.act(perceive(position=(12.0, 5.0), camera=[seen(Kind.P, distance=1.0)], loadable=[Kind.P]))
    a.act(perceive(carrying=Kind.P, position=(12.0, 5.0)))
    assert a.state == "home"
    act = a.act(perceive(carrying=Kind.P, position=(12.0, 3.0), sink_p=sink(0.5)))
    assert abs(act.heading) == pytest.approx(math.pi)


def test_home_by_beacon_ignores_the_pi_vector():
    a = homing(Kind.P, home_by="beacon")
    act = a.act(perceive(carrying=Kind.P, position=(10.0, 0.0), sink_p=sink(0.5)))
    assert act == Action(heading=0.5)


def test_load_to_explore_when_the_item_is_gone():
    a = ant(Kind.P)
    a.act(perceive(camera=[seen(Kind.P)]))
    assert a.act(perceive()) == STOP
    assert a.state == "explore"
    act = a.act(perceive())
    assert act.heading is not None and act.grip == Kind.NOTHING


def test_load_gives_up_an_unreachable_item_after_t_load():
    a = ant(Kind.P, t_load=3)
    view = perceive(camera=[seen(Kind.P, 0.3)])
    a.act(view)  # explore sees it
    assert feed(a, view, 3) == Action(heading=0.3, avoid=False, target=3.0)
    assert a.state == "load"
    assert a.act(view) == STOP  # the t_load + 1-th step in load: the grip failed
    assert a.state == "explore"
    act = feed(a, view, 3)
    assert a.state == "explore" and act.avoid  # walks away, blind to the item for t_load steps
    a.act(view)
    assert a.state == "load"


def test_home_to_offload_at_the_sink_then_locate():
    a = homing(Kind.P, site=(12.0, 5.0))
    assert a.act(perceive(carrying=Kind.P, sink_p=sink(here=True))) == STOP
    assert a.state == "offload"
    act = a.act(perceive(carrying=Kind.P, sink_p=sink(here=True)))
    assert act == Action(heading=None, release=True)
    assert a.act(perceive(position=(0.0, 0.0), heading=math.pi / 2)) == STOP
    assert a.state == "locate"
    act = a.act(perceive(position=(0.0, 0.0), heading=math.pi / 2))
    assert act.heading == pytest.approx(math.atan2(5.0, 12.0) - math.pi / 2)
    assert act.avoid and act.grip == Kind.NOTHING


def test_home_ignores_the_other_sink():
    a = homing(Kind.P, site=(0.0, 0.0))
    act = a.act(perceive(carrying=Kind.P, sink_np=sink(here=True), sink_p=sink(1.0), position=NEST))
    assert (a.state, act) == ("home", Action(heading=1.0))


def test_offload_refused_goes_home_again():
    a = homing(Kind.P, site=(0.0, 0.0))
    a.act(perceive(carrying=Kind.P, sink_p=sink(here=True)))
    assert a.act(perceive(carrying=Kind.P, sink_p=sink(here=True))).release
    assert a.act(perceive(carrying=Kind.P, sink_p=sink(0.5))) == STOP  # still carrying
    assert a.state == "home"
    assert a.act(perceive(carrying=Kind.P, sink_p=sink(0.5), position=NEST)) == Action(heading=0.5)


def _locating(kind=Kind.P, site=(12.0, 5.0), nest=(0.0, 0.0), **changes) -> DesertAnt:
    """An ant that delivered at ``nest`` an item it gripped at ``site``: state locate."""
    a = homing(kind, site, **changes)
    here = sink(here=True)
    a.act(perceive(carrying=kind, sink_p=here, sink_np=here, position=nest))
    a.act(perceive(carrying=kind, sink_p=here, sink_np=here, position=nest))  # release
    a.act(perceive(position=nest))  # delivered
    assert a.state == "locate"
    return a


def test_locate_keeps_walking_until_arrived_even_past_items():
    a = _locating(Kind.P)
    act = a.act(perceive(position=(5.0, 5.0), camera=[seen(Kind.P)]))
    assert a.state == "locate"
    assert act == Action(heading=0.0)


def test_locate_arrived_with_an_item_there_loads_it():
    a = _locating(Kind.P)
    view = perceive(position=(11.0, 5.0), camera=[seen(Kind.P, -0.5, 2.0)])
    assert (a.act(view), a.state) == (STOP, "load")
    assert a.act(view) == Action(heading=-0.5, avoid=False, target=2.0)


def test_locate_arrived_with_nothing_there_explores():
    a = _locating(Kind.P)
    assert a.act(perceive(position=(12.0, 6.4), camera=[seen(Kind.NP)])) == STOP
    assert a.state == "explore"
    assert a.act(perceive(position=(12.0, 6.4))).heading is not None


def test_locate_arrival_radius_is_the_boundary():
    a = _locating(Kind.P)
    a.act(perceive(position=(12.0, 5.0 + PARAMS.arrival_radius + 0.01)))
    assert a.state == "locate"
    a.act(perceive(position=(12.0, 5.0 + PARAMS.arrival_radius)))
    assert a.state == "explore"


def test_locate_gives_up_after_t_forage_and_behaves_as_arrived():
    a = _locating(Kind.P, t_forage=4)
    far = perceive(position=(-30.0, 0.0))
    feed(a, far, 4)  # t_forage steps in locate
    assert a.state == "locate"
    a.act(perceive(position=(-30.0, 0.0), camera=[seen(Kind.P)]))
    assert a.state == "load"


def test_item_type_never_changes():
    a = _locating(Kind.NP)
    a.act(perceive(position=(12.0, 5.0), camera=[seen(Kind.P)]))
    assert (a.state, a.item_type) == ("explore", Kind.NP)
    feed(a, perceive(camera=[seen(Kind.P)]), 500)
    assert a.item_type == Kind.NP


@pytest.mark.parametrize(
    "change",
    [
        {"t_load": 0},
        {"arrival_radius": -1.0},
        {"walk_max_length": float("nan")},
        {"t_forage": 2.5},
        {"home_by": "compass"},
        {"pi_handover": 0.0},
        {"walk_wall_clarity": 1.5},
    ],
)
def test_bad_parameters_are_config_errors(change):
    from dataclasses import replace

    with pytest.raises(ConfigError, match="desert_ant"):
        replace(PARAMS, **change)


def test_the_continuous_backend_homes_by_beacon_unless_the_run_says_otherwise(capsys):
    import json

    from epuck_swarm.cli import main
    from epuck_swarm.runspec import RunSpec

    grid = RunSpec(algorithm="desert_ant", backend="grid")
    body = RunSpec(algorithm="desert_ant", backend="continuous")
    assert grid.controller_params().home_by == "pi" and grid.resolved()["backend_defaults"] == {}
    assert body.controller_params().home_by == "beacon"
    assert body.resolved()["backend_defaults"] == {"desert_ant.home_by": "beacon"}
    mine = RunSpec(
        algorithm="desert_ant", backend="continuous", params={"desert_ant": {"home_by": "pi"}}
    )
    assert mine.controller_params().home_by == "pi" and mine.resolved()["backend_defaults"] == {}
    assert (
        main(
            [
                "run",
                "--algorithm",
                "desert_ant",
                "--backend",
                "continuous",
                "--size",
                "12",
                "--steps",
                "3",
                "--json",
            ]
        )
        == 0
    )
    config = json.loads(capsys.readouterr().out)["config"]
    assert config["backend_defaults"] == {"desert_ant.home_by": "beacon"}
    assert config["desert_ant"]["home_by"] == "beacon"
