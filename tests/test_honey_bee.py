"""The honey-bee state machine (algorithms.md §4.3, §10 edge cases) driven by hand-built
Perceptions.

One state runs per step: the step on which a state hands over returns STOP (except explore,
which keeps walking on the step it sees an item), and the new state first acts on the next
step. The tests below therefore feed one perception per step and assert on every step.
"""

import math
from dataclasses import replace

import pytest
from epuck_swarm.controllers import moves
from epuck_swarm.controllers.honey_bee import (
    QUALITY_MODELS,
    SPEC,
    Dance,
    HoneyBee,
    HoneyBeeParams,
    Role,
    State,
    build_swarm,
    swarm_measures,
)
from hypothesis import given
from hypothesis import strategies as st

from epuck_swarm import registry
from epuck_swarm.contract import STOP, Action, Kind, Message
from epuck_swarm.errors import ConfigError
from epuck_swarm.seeding import UniformDraws
from epuck_swarm.testing import feed, heard, perceive, rng, seen, sink

PARAMS = HoneyBeeParams()


def dance_heard(offset=(10.0, 0.0), quality=0.9, kind=Kind.P, bearing=0.0, distance=2.0) -> Message:
    """A dance broadcast heard from a sender at (bearing, distance)."""
    return heard(Dance(site_offset=offset, quality=quality, kind=kind), bearing, distance)


AT_P = {"sink_p": sink(here=True)}
AT_NP = {"sink_np": sink(here=True)}
RELEASE = Action(heading=None, release=True)

#: Proximity readings of a rich P site: seven sensors on P items, the rear one on a robot.
#: "front" (the default) rates it 1.0 (all three front sensors touch P), "linear" 7/8.
RICH = {"proximity": (1.0,) * 8, "proximity_kinds": (Kind.P,) * 4 + (Kind.ROBOT,) + (Kind.P,) * 3}

#: Sensor indices by bearing (PROXIMITY_BEARINGS: j * 45 degrees, counter-clockwise).
FRONT = (0, 1, 7)  # 0 and +-45 degrees: inside the default quality_fov of pi/2
SIDES_AND_REAR = (2, 3, 4, 5, 6)


def bee(kind=Kind.P, role=Role.SCOUT, seed=1, **changes) -> HoneyBee:
    return HoneyBee(replace(PARAMS, **changes), rng(seed), kind, role)


def put(b: HoneyBee, state: State, role: Role, site=None, kind=None) -> HoneyBee:
    """Set up a robot in a given state (the transitions into it are tested elsewhere)."""
    b._state, b._steps = state, 0
    b._set_role(role)
    if site is not None:
        b.site = site
    if kind is not None:
        b.item_type = kind
    return b


def view_of(kind, sensors, reading=1.0, rest=Kind.NOTHING):
    """Proximity readings: ``sensors`` see ``kind`` at ``reading``, the others nothing."""
    prox = [0.0] * 8
    kinds = [rest] * 8
    for j in sensors:
        prox[j], kinds[j] = reading, kind
    return {"proximity": prox, "proximity_kinds": kinds}


def scout_loaded(kind=Kind.P, site=(8.0, 6.0), view=RICH, **changes) -> HoneyBee:
    """A scout that found an item at ``site`` (with ``view`` around it) and carries it."""
    b = bee(kind, **changes)
    act = b.act(perceive(camera=[seen(kind)]))  # explore sees it: keeps walking, -> load
    assert b.state == "load" and act.heading is not None and act.grip == Kind.NOTHING
    act = b.act(perceive(camera=[seen(kind, distance=1.0)], loadable=[kind], position=site, **view))
    assert act == Action(heading=None, grip=kind)
    assert b.act(perceive(carrying=kind)) == STOP  # the grip took: -> homing
    assert (b.state, b.role) == ("homing", "scout")
    return b


def deliver(b: HoneyBee, kind: Kind, at: dict, after: dict | None = None) -> None:
    """Homing's end: at the sink (-> offload), release, delivered (-> the next state)."""
    assert b.act(perceive(carrying=kind, **at)) == STOP
    assert b.state == "offload"
    assert b.act(perceive(carrying=kind, **at)) == RELEASE
    assert b.state == "offload"
    assert b.act(perceive(**(at if after is None else after))) == STOP


# -- initial roles ---------------------------------------------------------------------------


def test_swarm_starts_with_x_scouts_exploring_and_the_rest_waiting():
    n = 20
    swarm = build_swarm(PARAMS, [Kind.P] * n, [rng(i) for i in range(n)])
    roles = [b.role for b in swarm]
    assert roles.count("scout") == 18 and roles.count("unemployed") == 2
    assert "employed" not in roles
    assert {(b.role, b.state) for b in swarm} == {("scout", "explore"), ("unemployed", "wait")}
    assert all(b.item_type == Kind.P for b in swarm)


@pytest.mark.parametrize(("share", "scouts"), [(0.0, 0), (1.0, 7), (0.5, 3)])
def test_scout_share_edges(share, scouts):
    swarm = build_swarm(
        replace(PARAMS, scout_share=share), [Kind.NP] * 7, [rng(i) for i in range(7)]
    )
    assert [b.role for b in swarm].count("scout") == scouts


# -- one state per step ----------------------------------------------------------------------


def test_explore_load_grip_homing_takes_one_step_each():
    """Even with the item in reach from the first step, no step chains two states."""
    b = bee(Kind.P)
    here = perceive(camera=[seen(Kind.P, 0.0, 1.0)], loadable=[Kind.P], position=(2.0, 3.0))
    act = b.act(here)  # explore: sees the item, walks on, loads from the next step
    assert b.state == "load"
    assert act.grip == Kind.NOTHING and act.heading is not None and act.avoid
    assert b.site is None and b.qualities == []  # load's grip has not run yet
    act = b.act(here)
    assert act == Action(heading=None, grip=Kind.P) and b.site == (2.0, 3.0)
    act = b.act(perceive(carrying=Kind.P, sink_p=sink(0.9)))
    assert (b.state, act) == ("homing", STOP)  # not homing's step towards the sink
    assert b.act(perceive(carrying=Kind.P, sink_p=sink(0.9))) == Action(heading=0.9)


def _at_wait_timeout():
    b = bee(Kind.NP, Role.UNEMPLOYED, t_wait=2)
    b.act(perceive())
    return b, perceive(), "explore"


def _at_accept():
    return bee(Kind.P, Role.UNEMPLOYED, alpha=1.0), perceive(messages=[dance_heard()]), "locate"


def _at_arrival():
    b = put(bee(Kind.P), State.LOCATE, Role.EMPLOYED, site=(1.0, 0.0))
    return b, perceive(camera=[seen(Kind.P)]), "load"


def _at_empty_site():
    return put(bee(Kind.P), State.LOAD, Role.EMPLOYED, site=(1.0, 0.0)), perceive(), "local_search"


def _at_scout_grip_failed():
    return put(bee(Kind.P), State.LOAD, Role.SCOUT), perceive(), "explore"


def _at_grip_took():
    return (
        put(bee(Kind.P), State.LOAD, Role.EMPLOYED, site=(1.0, 0.0)),
        perceive(carrying=Kind.P),
        "homing",
    )


def _at_search_timeout():
    b = put(bee(Kind.P, t_ls=1), State.LOCAL_SEARCH, Role.EMPLOYED, site=(1.0, 0.0))
    b.act(perceive())
    return b, perceive(), "homing"


def _at_sink_loaded():
    return (
        put(bee(Kind.P), State.HOMING, Role.EMPLOYED, site=(1.0, 0.0)),
        perceive(carrying=Kind.P, **AT_P),
        "offload",
    )


def _at_sink_empty():
    return put(bee(Kind.P), State.HOMING, Role.EMPLOYED, site=(1.0, 0.0)), perceive(**AT_P), "wait"


def _at_delivered():
    return put(bee(Kind.P), State.OFFLOAD, Role.EMPLOYED, site=(5.0, 0.0)), perceive(), "locate"


def _at_release_refused():
    b = put(bee(Kind.P), State.OFFLOAD, Role.EMPLOYED, site=(5.0, 0.0))
    b.act(perceive(carrying=Kind.P))
    return b, perceive(carrying=Kind.P), "homing"


def _at_dance_end():
    b = put(bee(Kind.P, t_dance=1, rho=0.0), State.DANCE, Role.SCOUT, site=(5.0, 0.0))
    b.act(perceive())
    return b, perceive(**AT_P), "explore"


def _at_t_explore():
    b = bee(Kind.NP, t_explore=2, f_max=1)
    feed(b, perceive(), 2)
    return b, perceive(), "homing"


@pytest.mark.parametrize(
    "setup",
    [
        _at_wait_timeout,
        _at_accept,
        _at_arrival,
        _at_empty_site,
        _at_scout_grip_failed,
        _at_grip_took,
        _at_search_timeout,
        _at_sink_loaded,
        _at_sink_empty,
        _at_delivered,
        _at_release_refused,
        _at_dance_end,
        _at_t_explore,
    ],
    ids=lambda f: f.__name__[4:],
)
def test_a_step_that_changes_state_stops_and_the_new_state_starts_next_step(setup):
    b, p, new_state = setup()
    old = b.state
    assert b.act(p) == STOP
    assert b.state != old and b.state == new_state
    assert b._steps == 0  # the new state has not had its first step yet
    b.act(p)
    assert b._steps == 1


# -- scout: explore --------------------------------------------------------------------------


def test_scout_explore_random_walk_then_load_on_its_type():
    b = bee(Kind.P)
    act = b.act(perceive(camera=[seen(Kind.NP)]))
    assert b.state == "explore" and act.heading is not None and act.avoid
    view = perceive(camera=[seen(Kind.NP, 0.1, 1.5), seen(Kind.P, -0.6, 4.0)])
    drive = Action(heading=-0.6, avoid=False, target=4.0)
    act = b.act(view)  # sees P: keeps walking this step
    assert (b.state, b.role) == ("load", "scout")
    assert act.avoid and act.heading is not None and act != drive
    act = b.act(view)  # load: drives at the nearest P
    assert (b.state, b.role, act) == ("load", "scout", drive)


def test_rule1_p_scout_turns_np_after_f_max_steps_exactly():
    b = bee(Kind.P, f_max=10, t_explore=30)
    feed(b, perceive(), 10)
    assert (b.state, b.item_type) == ("explore", Kind.P)
    b.act(perceive())
    assert (b.state, b.item_type) == ("explore", Kind.NP)


def test_np_scout_stays_np_and_homes_after_t_explore_exactly():
    b = bee(Kind.NP, f_max=10, t_explore=30)
    feed(b, perceive(), 30)
    assert (b.state, b.item_type) == ("explore", Kind.NP)
    far = perceive(sink_p=sink(0.3), sink_np=sink(-0.3))
    assert b.act(far) == STOP
    assert (b.state, b.role) == ("homing", "scout")
    assert b.act(far) == Action(heading=-0.3)


@pytest.mark.parametrize(("model", "mu"), [("linear", (1.0 + 0.5 + 0.6) / 8), ("front", 1 / 3)])
def test_scout_grip_measures_quality_and_memorises_site(model, mu):
    b = bee(Kind.P, quality_model=model)
    b.act(perceive(camera=[seen(Kind.P)]))
    # front sensors: 0 sees P at 1.0 (counts), 1 and 7 see P at 0.5 and 0.6 (< 0.8: too far)
    prox = (1.0, 0.5, 0.0, 0.25, 0.8, 0.0, 0.0, 0.6)
    kinds = (Kind.P, Kind.P, Kind.NOTHING, Kind.NP, Kind.ROBOT, Kind.NOTHING, Kind.NOTHING, Kind.P)
    act = b.act(
        perceive(
            camera=[seen(Kind.P, distance=1.0)],
            loadable=[Kind.P],
            position=(3.0, 4.0),
            proximity=prox,
            proximity_kinds=kinds,
        )
    )
    assert act == Action(heading=None, grip=Kind.P)
    assert b.quality == pytest.approx(mu)
    assert b.site == (3.0, 4.0)
    assert b.qualities == []  # counted once the grip took, not per attempt
    b.act(perceive(carrying=Kind.P, position=(3.0, 4.0)))
    assert b.qualities == [pytest.approx(mu)]


def test_a_grip_that_did_not_take_is_not_counted_as_a_site_found():
    b = bee(Kind.P)
    b.act(perceive(camera=[seen(Kind.P)]))
    grip_view = perceive(
        camera=[seen(Kind.P, distance=1.0)], loadable=[Kind.P], **view_of(Kind.P, FRONT)
    )
    b.act(grip_view)
    b.act(grip_view)  # the first grip did not take (another robot was faster): again
    b.act(perceive(carrying=Kind.P))
    assert b.qualities == [1.0]


def test_scout_load_item_gone_back_to_explore():
    b = bee(Kind.P)
    b.act(perceive(camera=[seen(Kind.P)]))
    assert b.act(perceive()) == STOP
    assert (b.state, b.role) == ("explore", "scout")
    act = b.act(perceive(camera=[seen(Kind.P)]))  # not blind: loads again at once
    assert b.state == "load" and act.avoid


def test_scout_load_unreachable_gives_up_and_walks_away_blind():
    b = bee(Kind.P, t_load=2)
    view = perceive(camera=[seen(Kind.P, 0.4)])
    feed(b, view, 3)  # explore sees it (1), load drives (2, 3)
    assert b.state == "load"
    assert b.act(view) == STOP  # load step 3 > t_load: give up
    assert b.state == "explore"
    for _ in range(2):  # blind explore steps 1 and 2 of t_load: walk, ignoring the item
        act = b.act(view)
        assert b.state == "explore" and act.avoid and act.heading is not None
    b.act(view)
    assert b.state == "load"


# -- scout: the trip clock (f_max, t_explore) ------------------------------------------------


def _trip_with_failed_grips(kind, steps, **changes):
    """A scout facing an unreachable item of ``kind``: (state, item_type) after each step."""
    b = bee(kind, t_load=2, **changes)
    view = perceive(camera=[seen(kind, 0.4)])
    return [(b.act(view), b.state, b.item_type)[1:] for _ in range(steps)]


def test_failed_grips_do_not_reset_the_t_explore_clock():
    # explore 1 (sees it), load 2-4 (gives up at 4), blind explore 5-6, explore 7 (sees it
    # again), load 8-10, blind 11-12, ... so the first explore step past t_explore = 16
    # that looks at the clock is step 17 (blind): it homes there.
    trace = _trip_with_failed_grips(Kind.NP, 20, f_max=5, t_explore=16)
    states = [s for s, _ in trace]
    assert states.count("load") >= 6  # it failed twice or more on the way
    assert states.index("homing") == 16  # step 17
    assert set(states[:16]) == {"explore", "load"}


def test_failed_grips_do_not_reset_the_f_max_clock():
    # blind explore steps 5, 6, 11, 12, ...: the first past f_max = 10 is step 11, where the
    # P scout turns NP; it then ignores the P item, explores on and homes after t_explore.
    trace = _trip_with_failed_grips(Kind.P, 20, f_max=10, t_explore=16)
    kinds = [k for _, k in trace]
    states = [s for s, _ in trace]
    assert kinds.index(Kind.NP) == 10  # step 11
    assert states.count("load") >= 6
    assert states[12:16] == ["explore"] * 4 and states[16] == "homing"


def test_a_scout_setting_out_again_after_its_dance_restarts_the_trip_clock():
    b = scout_loaded(Kind.P, t_dance=1, rho=0.0, f_max=5, t_explore=8)
    deliver(b, Kind.P, AT_P)
    b.act(perceive())  # dance step 1
    assert b.act(perceive()) == STOP and b.state == "explore"  # rho = 0: explore again
    feed(b, perceive(), 5)
    assert (b.state, b.item_type) == ("explore", Kind.P)
    b.act(perceive())
    assert (b.state, b.item_type) == ("explore", Kind.NP)


# -- scout: site quality models --------------------------------------------------------------


def _measured(view, **changes) -> float:
    b = bee(Kind.P, **changes)
    b.act(perceive(camera=[seen(Kind.P)]))
    b.act(perceive(camera=[seen(Kind.P, distance=1.0)], loadable=[Kind.P], **view))
    return b.quality


@pytest.mark.parametrize("reading", [1.0, 0.9, 0.8])
def test_front_quality_of_p_items_touching_the_front_sensors_exceeds_phi(reading):
    assert PARAMS.quality_model == "front"
    mu = _measured(view_of(Kind.P, FRONT, reading))
    assert mu == pytest.approx(1.0) and mu > PARAMS.phi


@pytest.mark.parametrize(
    "view",
    [
        view_of(Kind.P, SIDES_AND_REAR),  # a rich site, but all of it beside or behind
        view_of(Kind.P, FRONT, 0.79),  # in front, but not touching (below quality_reading)
        view_of(Kind.P, FRONT[:2]),  # two of the three front sensors: 2/3
        view_of(Kind.NP, FRONT),  # the wrong type
        view_of(Kind.ROBOT, FRONT),
    ],
    ids=["sides_and_rear", "far", "two_of_three", "np_items", "robots"],
)
def test_front_quality_without_p_items_touching_in_front_stays_below_phi(view):
    assert _measured(view) < PARAMS.phi


def test_front_quality_counts_the_sensors_within_quality_fov():
    assert _measured(view_of(Kind.P, FRONT[:2])) == pytest.approx(2 / 3)
    wide = {"quality_fov": 2 * math.pi}  # all eight sensors, still with the step response
    assert _measured(view_of(Kind.P, SIDES_AND_REAR), **wide) == pytest.approx(5 / 8)
    narrow = {"quality_fov": 0.1}  # the straight-ahead sensor alone
    assert _measured(view_of(Kind.P, (0,)), **narrow) == pytest.approx(1.0)
    assert _measured(view_of(Kind.P, (1, 7)), **narrow) == 0.0
    assert _measured(view_of(Kind.P, FRONT, 0.6), quality_reading=0.5) == pytest.approx(1.0)


_SENSOR = st.tuples(st.floats(0.0, 1.0), st.sampled_from([Kind.NOTHING, Kind.NP, Kind.ROBOT]))


@pytest.mark.parametrize("model", QUALITY_MODELS)
@given(ring=st.lists(_SENSOR, min_size=8, max_size=8), order=st.permutations(range(8)))
def test_quality_is_in_the_unit_interval_and_never_falls_as_p_neighbours_are_added(
    model, ring, order
):
    readings = [r for r, _ in ring]
    kinds = [k for _, k in ring]
    last = -1.0
    for j in [None, *order]:  # turn the sensors' sightings into P items one by one
        if j is not None:
            kinds[j] = Kind.P
        p = perceive(proximity=readings, proximity_kinds=kinds)
        mu = moves.site_quality(p, Kind.P, model, PARAMS.quality_reading, PARAMS.quality_fov)
        assert 0.0 <= mu <= 1.0
        assert mu >= last
        last = mu


def test_linear_quality_is_the_mean_reading_of_the_type_over_all_eight_sensors():
    prox = (0.9, 0.3, 0.0, 1.0, 0.7, 0.2, 0.5, 0.95)
    kinds = (Kind.P, Kind.NP, Kind.NOTHING, Kind.P, Kind.P, Kind.ROBOT, Kind.P, Kind.WALL)
    view = {"proximity": prox, "proximity_kinds": kinds}
    old = sum(k for k, what in zip(prox, kinds, strict=True) if what == Kind.P) / 8
    assert old == pytest.approx((0.9 + 1.0 + 0.7 + 0.5) / 8)
    assert _measured(view, quality_model="linear") == pytest.approx(old)
    assert moves.site_quality(perceive(**view), Kind.P) == pytest.approx(old)  # its default
    assert moves.site_quality(perceive(**view), Kind.NP, "linear") == pytest.approx(0.3 / 8)
    assert _measured(RICH, quality_model="linear") == pytest.approx(7 / 8)
    assert _measured(view_of(Kind.P, SIDES_AND_REAR), quality_model="linear") == pytest.approx(
        5 / 8
    )


def test_only_p_scout_grips_are_recorded_as_p_qualities():
    b = bee(Kind.NP)
    b.act(perceive(camera=[seen(Kind.NP)]))
    b.act(
        perceive(
            camera=[seen(Kind.NP, distance=1.0)], loadable=[Kind.NP], **view_of(Kind.NP, FRONT)
        )
    )
    assert b.quality == pytest.approx(1.0) and b.qualities == []
    f = put(bee(Kind.P), State.LOAD, Role.EMPLOYED, site=(1.0, 0.0))
    f.act(perceive(loadable=[Kind.P], **RICH))  # a forager does not measure its site
    assert f.qualities == [] and f.quality == 0.0


def test_faulty_scout_quality_overrides_the_measurement():
    b = bee(Kind.P)
    b.faulty_quality = 1.0
    b.act(perceive(camera=[seen(Kind.P)]))
    b.act(perceive(loadable=[Kind.P], **view_of(Kind.P, SIDES_AND_REAR)))
    b.act(perceive(carrying=Kind.P))
    assert b.quality == 1.0 and b.qualities == [1.0]


# -- scout: homing, offload, dance -----------------------------------------------------------


def test_scout_homing_to_the_carried_items_sink_and_offload():
    b = scout_loaded(Kind.P)
    act = b.act(perceive(carrying=Kind.P, sink_p=sink(1.2), sink_np=sink(-1.0)))
    assert act == Action(heading=1.2)
    act = b.act(perceive(carrying=Kind.P, **AT_NP))  # the wrong sink: on to the P sink
    assert (b.state, act) == ("homing", Action(heading=math.pi))
    act = b.act(perceive(carrying=Kind.P, **AT_P))
    assert (b.state, act) == ("offload", STOP)
    act = b.act(perceive(carrying=Kind.P, **AT_P))
    assert (b.state, act) == ("offload", RELEASE)


def test_scout_rich_p_site_dances_for_t_dance_steps():
    b = scout_loaded(Kind.P, site=(8.0, 6.0), t_dance=3, rho=0.0)
    assert b.quality == pytest.approx(1.0)  # front: the three front sensors touch P
    deliver(b, Kind.P, AT_P)
    assert (b.state, b.role, b.dances) == ("dance", "scout", 0)
    act = b.act(perceive(position=(1.0, 1.0)))
    assert (b.state, b.role, b.dances) == ("dance", "scout", 1)
    expected = Dance(site_offset=(7.0, 5.0), quality=1.0, kind=Kind.P)
    assert act.broadcast == expected and act.heading is None
    act = b.act(perceive(position=(1.0, 2.0), **AT_P))  # inside the delivery zone: step out
    assert act.heading == pytest.approx(0.0) and act.broadcast.site_offset == (7.0, 4.0)
    act = b.act(perceive(position=(1.0, 2.0)))
    assert b.state == "dance" and act.broadcast is not None
    act = b.act(perceive(position=(1.0, 2.0)))  # step 4 > t_dance: the dance is over
    assert (b.state, act) == ("explore", STOP) and b.dances == 1


@pytest.mark.parametrize(
    ("rho", "state", "role"), [(1.0, "locate", "employed"), (0.0, "explore", "scout")]
)
def test_after_the_dance_rho_decides_forager_or_scout(rho, state, role):
    b = scout_loaded(Kind.P, t_dance=2, rho=rho)
    deliver(b, Kind.P, AT_P)
    for _ in range(2):
        assert b.act(perceive()).broadcast is not None
    act = b.act(perceive())
    assert (b.state, b.role, act) == (state, role, STOP)
    act = b.act(perceive())
    assert act.heading is not None and act.broadcast is None


def test_rho_draw_is_the_pseudo_code_reading_with_a_seeded_generator():
    outcomes = []
    for seed in range(200):
        b = scout_loaded(Kind.P, t_dance=1)
        b.draw = UniformDraws(rng(seed))
        deliver(b, Kind.P, AT_P)
        b.act(perceive())  # dance step 1
        b.act(perceive())  # step 2 > t_dance: draw rho
        outcomes.append(b.role == "employed")
        assert b.role == ("employed" if rng(seed).random() < PARAMS.rho else "scout")
    assert 0 < sum(outcomes) < 60


def test_scout_poor_site_becomes_employed_forager_in_locate():
    poor = {"proximity": (0.9,) * 8, "proximity_kinds": (Kind.P,) * 3 + (Kind.NP,) * 5}
    b = scout_loaded(Kind.P, site=(8.0, 6.0), view=poor)
    assert b.quality == pytest.approx(2 / 3)  # sensor 7 (-45 degrees) sees NP
    deliver(b, Kind.P, AT_P)
    assert (b.state, b.role, b.item_type) == ("locate", "employed", Kind.P)
    act = b.act(perceive(position=(0.0, 0.0)))
    assert act == Action(heading=pytest.approx(math.atan2(6.0, 8.0)))
    assert b.dances == 0


def test_quality_equal_to_phi_does_not_dance():
    b = scout_loaded(Kind.P)
    b.quality = PARAMS.phi
    deliver(b, Kind.P, AT_P)
    assert (b.state, b.role) == ("locate", "employed")


def test_rule3_rich_np_site_is_never_danced():
    rich_np = {"proximity": (1.0,) * 8, "proximity_kinds": (Kind.NP,) * 8}
    b = scout_loaded(Kind.NP, view=rich_np)
    assert b.quality == 1.0
    deliver(b, Kind.NP, AT_NP)
    assert (b.state, b.role, b.item_type) == ("locate", "employed", Kind.NP)
    act = b.act(perceive())
    assert act.broadcast is None and act.heading is not None and b.dances == 0


# -- algorithms.md §10: the unloaded scout at the sink after t_explore
# -------------------------------


def _empty_scout(**changes) -> HoneyBee:
    b = bee(Kind.P, f_max=2, t_explore=4, **changes)
    feed(b, perceive(), 5)
    assert (b.state, b.item_type) == ("homing", Kind.NP)
    return b


def test_empty_scout_at_sink_waits_as_unemployed_with_type_p_by_default():
    b = _empty_scout()
    assert b.act(perceive(**AT_P)).heading is not None  # at the P sink, but it is NP now
    assert b.state == "homing"
    assert b.act(perceive(**AT_NP)) == STOP
    assert (b.state, b.role, b.item_type) == ("wait", "unemployed", Kind.P)
    act = b.act(perceive(**AT_NP))
    assert act.heading == pytest.approx(0.0)  # steps out of the delivery zone (beacon behind)


def test_empty_scout_configurable_to_explore_again_keeping_its_type():
    b = _empty_scout(empty_scout_role="scout", empty_scout_p=False)
    assert b.act(perceive(**AT_NP)) == STOP
    assert (b.state, b.role, b.item_type) == ("explore", "scout", Kind.NP)
    feed(b, perceive(), 4)  # a new trip: t_explore = 4 steps again
    assert b.state == "explore"
    assert b.act(perceive()) == STOP and b.state == "homing"


# -- unemployed forager ----------------------------------------------------------------------


def test_wait_stays_put_outside_the_sink_and_steps_out_of_it():
    b = bee(Kind.NP, Role.UNEMPLOYED)
    assert b.act(perceive()) == STOP
    assert b.act(perceive(sink_p=sink(bearing=0.5, here=True))).heading == pytest.approx(
        0.5 - math.pi
    )
    assert (b.state, b.role) == ("wait", "unemployed")


def _pressed():
    kinds = [Kind.NOTHING] * 8
    prox = [0.0] * 8
    kinds[2], prox[2] = Kind.ROBOT, 0.95  # a robot at 90 degrees, touching
    kinds[0], prox[0] = Kind.ROBOT, 0.5  # one further off straight ahead: ignored
    kinds[5], prox[5] = Kind.NP, 1.0  # an item behind-right: not a robot
    return {"proximity": prox, "proximity_kinds": kinds}


def test_wait_makes_way_for_a_robot_pressing_on_it():
    b = bee(Kind.P, Role.UNEMPLOYED)
    assert PARAMS.make_way is True
    act = b.act(perceive(**_pressed()))
    assert act == Action(heading=pytest.approx(-math.pi / 2))
    assert (b.state, b.role) == ("wait", "unemployed")


def test_without_make_way_a_waiting_robot_stands_still_at_the_sink():
    b = bee(Kind.P, Role.UNEMPLOYED, make_way=False)
    assert b.act(perceive(sink_p=sink(bearing=0.5, here=True))) == STOP
    assert b.act(perceive(**_pressed())) == STOP
    assert b.act(perceive(**AT_NP, **_pressed())) == STOP
    assert (b.state, b.role) == ("wait", "unemployed")


def test_without_make_way_a_dancing_robot_dances_standing_still_at_the_sink():
    b = put(bee(Kind.P, make_way=False), State.DANCE, Role.SCOUT, site=(5.0, 0.0))
    b.quality = 0.9
    act = b.act(perceive(**AT_P, **_pressed()))
    assert act == STOP._replace(broadcast=Dance(site_offset=(5.0, 0.0), quality=0.9, kind=Kind.P))
    moving = put(bee(Kind.P), State.DANCE, Role.SCOUT, site=(5.0, 0.0))
    assert moving.act(perceive(**AT_P)).heading == pytest.approx(0.0)  # make_way: steps out


def test_wait_times_out_into_a_p_scout_at_t_wait_exactly():
    b = bee(Kind.NP, Role.UNEMPLOYED, t_wait=5)
    feed(b, perceive(), 4)
    assert (b.state, b.item_type) == ("wait", Kind.NP)
    assert b.act(perceive()) == STOP
    assert (b.state, b.role, b.item_type) == ("explore", "scout", Kind.P)
    act = b.act(perceive())
    assert act.heading is not None and act.avoid


def test_wait_accepts_a_dance_and_reexpresses_the_site_in_its_own_frame():
    b = bee(Kind.P, Role.UNEMPLOYED, alpha=1.0)
    # the dancer is 2 cells to the robot's left (heading pi/2: west); the site is 10 cells
    # east of the dancer; so the site is at own position + (-2, 0) + (10, 0).
    msg = dance_heard(
        offset=(10.0, 0.0), quality=0.85, kind=Kind.NP, bearing=math.pi / 2, distance=2.0
    )
    act = b.act(perceive(position=(1.0, 3.0), heading=math.pi / 2, messages=[msg]))
    assert act == STOP
    assert (b.state, b.role, b.item_type, b.quality) == ("locate", "employed", Kind.NP, 0.85)
    assert b.site == pytest.approx((9.0, 3.0)) and b.recruited == 1
    act = b.act(perceive(position=(1.0, 3.0), heading=math.pi / 2))
    assert act.heading == pytest.approx(-math.pi / 2)


def test_wait_never_accepts_with_alpha_zero_and_seeded_acceptance_with_alpha():
    b = bee(Kind.P, Role.UNEMPLOYED, alpha=0.0)
    feed(b, perceive(messages=[dance_heard()]), 50)
    assert (b.state, b.role, b.recruited) == ("wait", "unemployed", 0)
    steps = []
    for seed in range(100):
        b = bee(Kind.P, Role.UNEMPLOYED, seed=seed, alpha=0.2, t_wait=1000)
        n = 0
        while b.state == "wait":
            b.act(perceive(messages=[dance_heard(), dance_heard()]))
            n += 1
        assert b.recruited == 1  # one acceptance, however many dances were heard
        steps.append(n)
    mean = sum(steps) / len(steps)  # geometric: 1 / (1 - 0.8^2) = 2.78 steps
    assert 2.0 < mean < 3.6


# -- employed forager: locate, load, local search, homing ------------------------------------


def test_locate_walks_along_omega_until_arrived_then_loads():
    b = put(bee(Kind.P), State.LOCATE, Role.EMPLOYED, site=(10.0, 0.0))
    assert b.act(perceive(position=(0.0, 0.0), heading=math.pi / 2)) == Action(
        heading=pytest.approx(-math.pi / 2)
    )
    assert b.state == "locate"
    assert b.act(perceive(position=(9.0, 0.5))) == STOP  # arrived
    assert (b.state, b.role) == ("load", "employed")
    assert b.act(perceive(position=(9.0, 0.5))) == STOP  # nothing to load
    assert (b.state, b.role) == ("local_search", "employed")
    act = b.act(perceive(position=(9.0, 0.5)))
    assert act.heading is not None and act.avoid and act.grip == Kind.NOTHING


def test_locate_loads_an_item_of_its_type_seen_on_the_way():
    b = put(bee(Kind.P), State.LOCATE, Role.EMPLOYED, site=(30.0, 0.0))
    view = perceive(camera=[seen(Kind.NP), seen(Kind.P, 0.2)])
    assert b.act(view) == STOP
    assert b.state == "load"
    assert (b.state, b.act(view)) == ("load", Action(heading=0.2, avoid=False, target=3.0))


def test_locate_gives_up_after_t_forage():
    b = put(bee(Kind.P, t_forage=3), State.LOCATE, Role.EMPLOYED, site=(30.0, 0.0))
    feed(b, perceive(), 3)
    assert b.state == "locate"
    assert b.act(perceive()) == STOP
    assert b.state == "load"  # loads where it is
    b.act(perceive())
    assert b.state == "local_search"


def test_employed_load_grips_refreshing_omega_to_the_pickup_point():
    b = put(bee(Kind.P), State.LOAD, Role.EMPLOYED, site=(10.0, 0.0))
    act = b.act(
        perceive(camera=[seen(Kind.P, distance=1.0)], loadable=[Kind.P], position=(11.0, 2.0))
    )
    assert act == Action(heading=None, grip=Kind.P) and b.site == (11.0, 2.0)
    assert b.act(perceive(carrying=Kind.P, sink_p=sink(2.0))) == STOP
    assert b.state == "homing"
    assert b.act(perceive(carrying=Kind.P, sink_p=sink(2.0))) == Action(heading=2.0)


def test_employed_load_keeps_omega_when_refresh_is_off():
    b = put(bee(Kind.P, refresh_site=False), State.LOAD, Role.EMPLOYED, site=(10.0, 0.0))
    act = b.act(perceive(loadable=[Kind.P], position=(11.0, 2.0)))
    assert act == Action(heading=None, grip=Kind.P) and b.site == (10.0, 0.0)


def test_local_search_moves_to_a_seen_item_grips_it_and_homes():
    b = put(bee(Kind.NP), State.LOCAL_SEARCH, Role.EMPLOYED, site=(5.0, 5.0))
    act = b.act(perceive(camera=[seen(Kind.NP, 1.0)]))
    assert act == Action(heading=1.0, avoid=False, target=3.0)
    act = b.act(perceive(loadable=[Kind.NP], position=(6.0, 7.0)))
    assert act == Action(heading=None, grip=Kind.NP) and b.site == (6.0, 7.0)
    assert b.act(perceive(carrying=Kind.NP)) == STOP
    assert (b.state, b.item_type) == ("homing", Kind.NP)


def test_local_search_random_steps_then_homes_empty_after_t_ls():
    b = put(bee(Kind.P, t_ls=4), State.LOCAL_SEARCH, Role.EMPLOYED, site=(5.0, 5.0))
    for _ in range(4):
        act = b.act(perceive())
        assert b.state == "local_search" and act.heading is not None and act.avoid
    assert b.act(perceive(sink_p=sink(-2.0))) == STOP
    assert (b.state, b.role, b.item_type) == ("homing", "employed", Kind.P)
    assert b.act(perceive(sink_p=sink(-2.0))) == Action(heading=-2.0)


def test_rule2_np_forager_failing_to_relocate_turns_p():
    b = put(bee(Kind.NP, t_ls=2), State.LOCAL_SEARCH, Role.EMPLOYED, site=(5.0, 5.0))
    feed(b, perceive(), 2)
    far = perceive(sink_p=sink(0.7), sink_np=sink(-0.7))
    assert b.act(far) == STOP
    assert (b.state, b.item_type) == ("homing", Kind.P)
    assert b.act(far) == Action(heading=0.7)  # to the P sink


@pytest.mark.parametrize("state", [State.LOCATE, State.LOAD, State.LOCAL_SEARCH])
def test_rule2_np_forager_seeing_a_p_item_turns_p_and_goes_for_it(state):
    b = put(bee(Kind.NP), state, Role.EMPLOYED, site=(30.0, 0.0))
    view = perceive(camera=[seen(Kind.NP, 0.1), seen(Kind.P, -0.3, 2.0)], position=(1.0, 1.0))
    drive = Action(heading=-0.3, avoid=False, target=2.0)
    act = b.act(view)
    assert b.item_type == Kind.P
    assert b.site == pytest.approx((1.0 + 2.0 * math.cos(-0.3), 1.0 + 2.0 * math.sin(-0.3)))
    if state is State.LOCATE:  # locate hands over to load, which drives from the next step
        assert (b.state, act) == ("load", STOP)
        act = b.act(view)
    assert b.state == ("local_search" if state is State.LOCAL_SEARCH else "load")
    assert act == drive


@pytest.mark.parametrize(
    ("rule2_site", "site"),
    [
        (True, (4.0, 6.0)),  # the default: omega moves to the sighted P item
        (False, (30.0, 0.0)),  # omega kept
    ],
)
def test_rule2_site_decides_whether_omega_moves_to_the_sighted_p_item(rule2_site, site):
    assert PARAMS.rule2_site is True
    b = put(bee(Kind.NP, rule2_site=rule2_site), State.HOMING, Role.EMPLOYED, site=(30.0, 0.0))
    b.act(
        perceive(
            carrying=Kind.NP,
            camera=[seen(Kind.P, 0.0, 2.0)],
            position=(4.0, 4.0),
            heading=math.pi / 2,
        )
    )
    assert b.item_type == Kind.P  # it turns P either way
    assert b.site == pytest.approx(site)


def test_rule2_while_carrying_np_it_delivers_first_then_returns_to_the_p_item():
    b = put(bee(Kind.NP), State.HOMING, Role.EMPLOYED, site=(30.0, 0.0))
    act = b.act(
        perceive(
            carrying=Kind.NP,
            camera=[seen(Kind.P, 0.0, 2.0)],
            position=(4.0, 4.0),
            heading=math.pi / 2,
            sink_p=sink(0.5),
            sink_np=sink(-0.5),
        )
    )
    assert (b.item_type, b.state, act) == (Kind.P, "homing", Action(heading=-0.5))
    assert b.site == pytest.approx((4.0, 6.0))
    deliver(b, Kind.NP, AT_NP, after={"position": (0.0, 6.0)})
    assert b.state == "locate"
    act = b.act(perceive(position=(0.0, 6.0)))
    assert (b.state, act) == ("locate", Action(heading=pytest.approx(0.0)))


def test_p_forager_ignores_rule2_and_scouts_do_not_switch_on_sight():
    b = put(bee(Kind.P), State.LOCATE, Role.EMPLOYED, site=(30.0, 0.0))
    b.act(perceive(camera=[seen(Kind.NP)]))
    assert (b.item_type, b.state) == (Kind.P, "locate")
    s = bee(Kind.NP)
    s.act(perceive(camera=[seen(Kind.P)]))
    assert (s.item_type, s.state) == (Kind.NP, "explore")


def test_employed_offload_forages_the_site_again():
    b = put(bee(Kind.P), State.HOMING, Role.EMPLOYED, site=(3.0, 4.0))
    deliver(b, Kind.P, AT_P)
    assert (b.state, b.role) == ("locate", "employed")
    act = b.act(perceive())
    assert (b.state, b.role, act) == (
        "locate",
        "employed",
        Action(heading=pytest.approx(math.atan2(4.0, 3.0))),
    )


def test_offload_refused_resumes_homing():
    b = put(bee(Kind.P), State.HOMING, Role.EMPLOYED, site=(3.0, 4.0))
    assert b.act(perceive(carrying=Kind.P, **AT_P)) == STOP
    assert b.act(perceive(carrying=Kind.P, sink_p=sink(0.4))) == RELEASE  # refused
    assert b.act(perceive(carrying=Kind.P, sink_p=sink(0.4))) == STOP
    assert b.state == "homing"
    assert b.act(perceive(carrying=Kind.P, sink_p=sink(0.4))) == Action(heading=0.4)


def test_employed_back_empty_becomes_unemployed_and_waits():
    b = put(bee(Kind.NP), State.HOMING, Role.EMPLOYED, site=(3.0, 4.0))
    assert b.act(perceive(**AT_P)).heading is not None  # NP: the P sink is not its sink
    assert b.act(perceive(**AT_NP)) == STOP
    assert (b.state, b.role, b.item_type) == ("wait", "unemployed", Kind.NP)


# -- the whole cycle -------------------------------------------------------------------------


def test_recruited_forager_full_cycle_without_reading_other_robots():
    b = bee(Kind.NP, Role.UNEMPLOYED, alpha=1.0)
    assert b.act(perceive(messages=[dance_heard(offset=(5.0, 0.0), kind=Kind.P)])) == STOP
    assert b.site == (7.0, 0.0) and b.item_type == Kind.P and b.state == "locate"
    assert b.act(perceive(position=(7.0, 0.5), camera=[seen(Kind.P, 0.0, 1.5)])) == STOP
    assert b.state == "load"
    assert b.act(perceive(position=(7.5, 0.5), loadable=[Kind.P])).grip == Kind.P
    assert b.act(perceive(carrying=Kind.P)) == STOP and b.state == "homing"
    assert b.act(perceive(carrying=Kind.P)) == Action(heading=math.pi)
    deliver(b, Kind.P, AT_P)
    assert (b.state, b.role, b.site) == ("locate", "employed", (7.5, 0.5))


# -- swarm measures --------------------------------------------------------------------------


def _heard(action: Action, bearing=0.0, distance=1.0) -> Message:
    """What a listener hears of a dancer's action (the backend's part, by hand)."""
    assert action.broadcast is not None
    return Message(action.broadcast, bearing, distance)


def test_swarm_measures_count_a_dance_and_the_recruit_it_makes():
    assert SPEC.measures is swarm_measures and registry.get("honey_bee") is SPEC
    params = replace(PARAMS, scout_share=0.5, alpha=1.0, t_dance=3)
    waiter, scout = build_swarm(params, [Kind.P, Kind.P], [rng(0), rng(1)])
    assert (waiter.role, scout.role) == ("unemployed", "scout")
    before = SPEC.measures([waiter, scout])
    assert (before["dances"], before["recruits"], before["quality_P_measurements"]) == (0, 0, 0)
    assert math.isnan(before["quality_P_mean"]) and math.isnan(before["quality_P_over_phi"])

    # the scout finds a rich P site (waiting robot waits meanwhile, hearing nothing)
    for p in (
        perceive(camera=[seen(Kind.P)]),
        perceive(
            camera=[seen(Kind.P, distance=1.0)],
            loadable=[Kind.P],
            position=(8.0, 6.0),
            **view_of(Kind.P, FRONT),
        ),
        perceive(carrying=Kind.P),
        perceive(carrying=Kind.P, **AT_P),
        perceive(carrying=Kind.P, **AT_P),
        perceive(**AT_P),
    ):
        scout.act(p)
        assert waiter.act(perceive()) == STOP
    assert scout.state == "dance"
    # it dances near the waiting robot, which accepts the first dance it hears (alpha = 1)
    dancing = scout.act(perceive(position=(0.0, 0.0)))
    assert waiter.act(perceive(messages=[_heard(dancing)])) == STOP
    assert (waiter.state, waiter.role, waiter.site) == ("locate", "employed", (9.0, 6.0))
    scout.act(perceive(position=(0.0, 0.0)))  # still dancing: still one dance
    assert (scout.dances, scout.recruited, waiter.dances, waiter.recruited) == (1, 0, 0, 1)
    assert SPEC.measures([waiter, scout]) == {
        "dances": 1,
        "recruits": 1,
        "quality_P_measurements": 1,
        "quality_P_mean": 1.0,
        "quality_P_over_phi": 1.0,
    }


def test_swarm_measures_pool_the_p_qualities_of_all_scouts():
    good, poor, np_scout = bee(Kind.P), bee(Kind.P, seed=2), bee(Kind.NP, seed=3)
    # a fan of pi: the five sensors at 0, +-45 and +-90 degrees; four of them on P: mu = Phi
    edge = bee(Kind.P, seed=4, quality_fov=math.pi)
    for b, view in (
        (good, view_of(Kind.P, FRONT)),
        (poor, view_of(Kind.P, FRONT[:2])),
        (np_scout, view_of(Kind.NP, FRONT)),
        (edge, view_of(Kind.P, (0, 1, 2, 7))),
    ):
        b.act(perceive(camera=[seen(b.item_type)]))
        b.act(perceive(loadable=[b.item_type], **view))
        b.act(perceive(carrying=b.item_type))
    assert edge.quality == PARAMS.phi  # exactly: 4 / 5 == 0.8
    m = swarm_measures([good, poor, np_scout, edge])
    assert m["quality_P_measurements"] == 3  # NP sites are not rated for recruitment
    assert m["quality_P_mean"] == pytest.approx((1.0 + 2 / 3 + 0.8) / 3)
    assert m["quality_P_over_phi"] == pytest.approx(1 / 3)  # strictly above Phi, as dancing
    assert (m["dances"], m["recruits"]) == (0, 0)
    assert swarm_measures([])["quality_P_measurements"] == 0


# -- the parameters --------------------------------------------------------------------------


def test_new_parameter_defaults():
    assert (PARAMS.quality_model, PARAMS.quality_reading, PARAMS.quality_fov) == (
        "front",
        0.8,
        pytest.approx(math.pi / 2),
    )
    assert (PARAMS.make_way, PARAMS.rule2_site) == (True, True)


def test_params_reach_the_dataclass_through_runspec_and_bad_ones_fail():
    from epuck_swarm.runspec import RunSpec, params_from_text

    text = {
        "t_wait": "300",
        "refresh_site": "false",
        "quality_model": "linear",
        "quality_reading": "0.5",
        "quality_fov": "3.14",
        "make_way": "false",
        "rule2_site": "false",
    }
    params = params_from_text([f"honey_bee.{k}={v}" for k, v in text.items()])
    spec = RunSpec(algorithm="honey_bee", params=params)
    prm = spec.controller_params()
    assert (prm.t_wait, prm.refresh_site, prm.f_max) == (300, False, 100)
    assert (prm.quality_model, prm.quality_reading, prm.quality_fov) == ("linear", 0.5, 3.14)
    assert (prm.make_way, prm.rule2_site) == (False, False)
    for bad in (
        {"t_wait": "abc"},
        {"t_wiat": "3"},
        {"alpha": "1.5"},
        {"empty_scout_role": "employed"},
        {"t_dance": "0"},
    ):
        with pytest.raises(ConfigError, match="honey_bee"):
            flags = [f"honey_bee.{k}={v}" for k, v in bad.items()]
            RunSpec(algorithm="honey_bee", params=params_from_text(flags))


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("quality_model", "back"),
        ("quality_model", ""),
        ("quality_model", "Front"),
        ("quality_fov", "0"),
        ("quality_fov", "-1"),
        ("quality_fov", "7"),
        ("quality_fov", "nan"),
        ("quality_fov", "inf"),
        ("quality_reading", "-0.1"),
        ("quality_reading", "1.5"),
        ("quality_reading", "nan"),
        ("make_way", "maybe"),
        ("rule2_site", "2"),
    ],
)
def test_bad_new_params_fail_naming_the_field(name, value):
    from epuck_swarm.runspec import RunSpec, params_from_text

    with pytest.raises(ConfigError, match=f"honey_bee.{name}"):
        params = params_from_text([f"honey_bee.{name}={value}"])
        RunSpec(algorithm="honey_bee", params=params)


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("quality_model", "nope"),
        ("quality_model", None),
        ("quality_fov", 0.0),
        ("quality_fov", -0.5),
        ("quality_fov", 2 * math.pi + 0.01),
        ("quality_fov", True),
        ("quality_reading", -0.01),
        ("quality_reading", 1.01),
        ("make_way", 1),
        ("rule2_site", "yes"),
    ],
)
def test_bad_new_params_fail_in_the_dataclass_itself(name, value):
    with pytest.raises(ConfigError, match=f"honey_bee.{name}"):
        replace(PARAMS, **{name: value})


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("quality_fov", 2 * math.pi),
        ("quality_fov", 1e-6),
        ("quality_reading", 0.0),
        ("quality_reading", 1.0),
    ],
)
def test_edge_values_of_the_new_params_are_allowed(name, value):
    assert getattr(replace(PARAMS, **{name: value}), name) == value


@pytest.mark.parametrize(
    "arg",
    [
        "honey_bee.t_wait=abc",
        "honey_bee.nope=1",
        "honey_bee.rho=-0.1",
        "desert_ant.t_load=x",
        "honey_bee.quality_model=back",
        "honey_bee.quality_fov=0",
        "honey_bee.quality_reading=2",
    ],
)
def test_cli_bad_param_is_one_line_exit_2(arg, capsys):
    from epuck_swarm.cli import main

    assert main(["run", "--algorithm", arg.split(".")[0], "--param", arg, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "error" in err and arg.split("=")[0] in err
