"""The honey-bee state machine (SPEC 4.3, SPEC 10 edge cases) driven by hand-built Perceptions."""

import math
from dataclasses import replace

import pytest
from perceptions import dance_heard, perceive, rng, run, seen, sink

from controllers.honey_bee import HoneyBee, HoneyBeeParams, Role, State, build_swarm
from epuck_swarm.contract import STOP, Action, Dance, Kind
from epuck_swarm.errors import ConfigError
from epuck_swarm.seeding import UniformDraws

PARAMS = HoneyBeeParams()
AT_P = {"sink_p": sink(here=True)}
AT_NP = {"sink_np": sink(here=True)}

#: Proximity readings of a rich P site: seven sensors on P items, one on a robot.
RICH = {"proximity": (1.0,) * 8, "proximity_kinds": (Kind.P,) * 7 + (Kind.ROBOT,)}


def bee(kind=Kind.P, role=Role.SCOUT, seed=1, **changes) -> HoneyBee:
    return HoneyBee(replace(PARAMS, **changes), rng(seed), kind, role)


def put(b: HoneyBee, state: State, role: Role, site=None, kind=None) -> HoneyBee:
    """Set up a robot in a given state (the transitions into it are tested elsewhere)."""
    b._state, b._role, b._steps = state, role, 0
    if site is not None:
        b.site = site
    if kind is not None:
        b.item_type = kind
    return b


def scout_loaded(kind=Kind.P, site=(8.0, 6.0), view=RICH, **changes) -> HoneyBee:
    """A scout that found an item at ``site`` (with ``view`` around it) and carries it."""
    b = bee(kind, **changes)
    b.act(perceive(camera=[seen(kind)]))
    b.act(perceive(camera=[seen(kind, distance=1.0)], loadable=[kind], position=site, **view))
    b.act(perceive(carrying=kind))
    assert (b.state, b.role) == ("homing", "scout")
    return b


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
    swarm = build_swarm(replace(PARAMS, scout_share=share), [Kind.NP] * 7,
                        [rng(i) for i in range(7)])
    assert [b.role for b in swarm].count("scout") == scouts


# -- scout: explore --------------------------------------------------------------------------

def test_scout_explore_random_walk_then_load_on_its_type():
    b = bee(Kind.P)
    act = b.act(perceive(camera=[seen(Kind.NP)]))
    assert b.state == "explore" and act.heading is not None and act.avoid
    act = b.act(perceive(camera=[seen(Kind.NP, 0.1, 1.5), seen(Kind.P, -0.6, 4.0)]))
    drive = Action(heading=-0.6, avoid=False, target=4.0)
    assert (b.state, b.role, act) == ("load", "scout", drive)


def test_rule1_p_scout_turns_np_after_f_max_steps_exactly():
    b = bee(Kind.P, f_max=10, t_explore=30)
    run(b, perceive(), 10)
    assert (b.state, b.item_type) == ("explore", Kind.P)
    b.act(perceive())
    assert (b.state, b.item_type) == ("explore", Kind.NP)


def test_np_scout_stays_np_and_homes_after_t_explore_exactly():
    b = bee(Kind.NP, f_max=10, t_explore=30)
    run(b, perceive(), 30)
    assert (b.state, b.item_type) == ("explore", Kind.NP)
    act = b.act(perceive(sink_p=sink(0.3), sink_np=sink(-0.3)))
    assert (b.state, b.role, act) == ("homing", "scout", Action(heading=-0.3))


def test_scout_grip_measures_quality_and_memorises_site():
    b = bee(Kind.P)
    b.act(perceive(camera=[seen(Kind.P)]))
    prox = (1.0, 0.5, 0.0, 0.25, 0.8, 0.0, 0.0, 0.6)
    kinds = (Kind.P, Kind.P, Kind.NOTHING, Kind.NP, Kind.ROBOT, Kind.NOTHING, Kind.NOTHING,
             Kind.P)
    act = b.act(perceive(camera=[seen(Kind.P, distance=1.0)], loadable=[Kind.P],
                         position=(3.0, 4.0), proximity=prox, proximity_kinds=kinds))
    assert act == Action(heading=None, grip=Kind.P)
    assert b.quality == pytest.approx((1.0 + 0.5 + 0.6) / 8)
    assert b.site == (3.0, 4.0)


def test_scout_load_item_gone_back_to_explore():
    b = bee(Kind.P)
    b.act(perceive(camera=[seen(Kind.P)]))
    b.act(perceive())
    assert (b.state, b.role) == ("explore", "scout")


def test_scout_load_unreachable_gives_up_and_walks_away_blind():
    b = bee(Kind.P, t_load=2)
    view = perceive(camera=[seen(Kind.P, 0.4)])
    run(b, view, 3)  # explore -> load (1), load (2), load (3 > t_load): give up
    assert b.state == "explore"  # blind explore step 1 of t_load
    b.act(view)
    assert b.state == "explore"
    b.act(view)
    assert b.state == "load"


# -- scout: homing, offload, dance -----------------------------------------------------------

def test_scout_homing_to_the_carried_items_sink_and_offload():
    b = scout_loaded(Kind.P)
    act = b.act(perceive(carrying=Kind.P, sink_p=sink(1.2), sink_np=sink(-1.0)))
    assert act == Action(heading=1.2)
    act = b.act(perceive(carrying=Kind.P, **AT_NP))  # the wrong sink
    assert b.state == "homing"
    act = b.act(perceive(carrying=Kind.P, **AT_P))
    assert (b.state, act) == ("offload", Action(heading=None, release=True))


def test_scout_rich_p_site_dances_for_t_dance_steps():
    b = scout_loaded(Kind.P, site=(8.0, 6.0), t_dance=3)
    b.act(perceive(carrying=Kind.P, **AT_P))
    act = b.act(perceive(position=(1.0, 1.0)))
    assert (b.state, b.role) == ("dance", "scout")
    expected = Dance(site_offset=(7.0, 5.0), quality=7 / 8, kind=Kind.P)
    assert act.broadcast == expected and act.heading is None
    act = b.act(perceive(position=(1.0, 2.0), **AT_P))  # inside the delivery zone: step out
    assert act.heading == pytest.approx(0.0) and act.broadcast.site_offset == (7.0, 4.0)
    b.act(perceive(position=(1.0, 2.0)))
    assert b.state == "dance"


@pytest.mark.parametrize(("rho", "state", "role"), [(1.0, "locate", "employed"),
                                                     (0.0, "explore", "scout")])
def test_after_the_dance_rho_decides_forager_or_scout(rho, state, role):
    b = scout_loaded(Kind.P, t_dance=2, rho=rho)
    b.act(perceive(carrying=Kind.P, **AT_P))
    run(b, perceive(), 2)
    act = b.act(perceive())
    assert (b.state, b.role) == (state, role) and act.broadcast is None


def test_rho_draw_is_the_pseudo_code_reading_with_a_seeded_generator():
    outcomes = []
    for seed in range(200):
        b = scout_loaded(Kind.P, t_dance=1)
        b.draw = UniformDraws(rng(seed))
        b.act(perceive(carrying=Kind.P, **AT_P))
        b.act(perceive())
        b.act(perceive())
        outcomes.append(b.role == "employed")
        assert b.role == ("employed" if rng(seed).random() < PARAMS.rho else "scout")
    assert 0 < sum(outcomes) < 60


def test_scout_poor_site_becomes_employed_forager_in_locate():
    poor = {"proximity": (0.9,) * 8, "proximity_kinds": (Kind.P,) * 3 + (Kind.NP,) * 5}
    b = scout_loaded(Kind.P, site=(8.0, 6.0), view=poor)
    b.act(perceive(carrying=Kind.P, **AT_P))
    act = b.act(perceive(position=(0.0, 0.0)))
    assert (b.state, b.role, b.item_type) == ("locate", "employed", Kind.P)
    assert act == Action(heading=pytest.approx(math.atan2(6.0, 8.0)))


def test_quality_equal_to_phi_does_not_dance():
    b = scout_loaded(Kind.P)
    b.quality = PARAMS.phi
    b.act(perceive(carrying=Kind.P, **AT_P))
    b.act(perceive())
    assert (b.state, b.role) == ("locate", "employed")


def test_rule3_rich_np_site_is_never_danced():
    rich_np = {"proximity": (1.0,) * 8, "proximity_kinds": (Kind.NP,) * 8}
    b = scout_loaded(Kind.NP, view=rich_np)
    assert b.quality == 1.0
    b.act(perceive(carrying=Kind.NP, **AT_NP))
    act = b.act(perceive())
    assert (b.state, b.role, b.item_type) == ("locate", "employed", Kind.NP)
    assert act.broadcast is None


# -- SPEC 10: the unloaded scout at the sink after t_explore --------------------------------

def _empty_scout(**changes) -> HoneyBee:
    b = bee(Kind.P, f_max=2, t_explore=4, **changes)
    run(b, perceive(), 5)
    assert (b.state, b.item_type) == ("homing", Kind.NP)
    return b


def test_empty_scout_at_sink_waits_as_unemployed_with_type_p_by_default():
    b = _empty_scout()
    assert b.act(perceive(**AT_P)).heading is not None  # at the P sink, but it is NP now
    assert b.state == "homing"
    act = b.act(perceive(**AT_NP))
    assert (b.state, b.role, b.item_type) == ("wait", "unemployed", Kind.P)
    assert act.heading == pytest.approx(0.0)  # steps out of the delivery zone (beacon behind)


def test_empty_scout_configurable_to_explore_again_keeping_its_type():
    b = _empty_scout(empty_scout_role="scout", empty_scout_p=False)
    act = b.act(perceive(**AT_NP))
    assert (b.state, b.role, b.item_type) == ("explore", "scout", Kind.NP)
    assert act.heading is not None


# -- unemployed forager ----------------------------------------------------------------------

def test_wait_stays_put_outside_the_sink_and_steps_out_of_it():
    b = bee(Kind.NP, Role.UNEMPLOYED)
    assert b.act(perceive()) == STOP
    assert b.act(perceive(sink_p=sink(bearing=0.5, here=True))).heading == pytest.approx(
        0.5 - math.pi)
    assert (b.state, b.role) == ("wait", "unemployed")


def test_wait_makes_way_for_a_robot_pressing_on_it():
    b = bee(Kind.P, Role.UNEMPLOYED)
    kinds = [Kind.NOTHING] * 8
    prox = [0.0] * 8
    kinds[2], prox[2] = Kind.ROBOT, 0.95  # a robot at 90 degrees, touching
    kinds[0], prox[0] = Kind.ROBOT, 0.5  # one further off at 17 degrees: ignored
    kinds[5], prox[5] = Kind.NP, 1.0  # an item behind-right: not a robot
    act = b.act(perceive(proximity=prox, proximity_kinds=kinds))
    assert act == Action(heading=pytest.approx(-math.pi / 2))
    assert (b.state, b.role) == ("wait", "unemployed")


def test_wait_times_out_into_a_p_scout_at_t_wait_exactly():
    b = bee(Kind.NP, Role.UNEMPLOYED, t_wait=5)
    run(b, perceive(), 4)
    assert (b.state, b.item_type) == ("wait", Kind.NP)
    act = b.act(perceive())
    assert (b.state, b.role, b.item_type) == ("explore", "scout", Kind.P)
    assert act.heading is not None


def test_wait_accepts_a_dance_and_reexpresses_the_site_in_its_own_frame():
    b = bee(Kind.P, Role.UNEMPLOYED, alpha=1.0)
    # the dancer is 2 cells to the robot's left (heading pi/2: west); the site is 10 cells
    # east of the dancer; so the site is at own position + (-2, 0) + (10, 0).
    msg = dance_heard(offset=(10.0, 0.0), quality=0.85, kind=Kind.NP, bearing=math.pi / 2,
                      distance=2.0)
    act = b.act(perceive(position=(1.0, 3.0), heading=math.pi / 2, messages=[msg]))
    assert (b.state, b.role, b.item_type, b.quality) == ("locate", "employed", Kind.NP, 0.85)
    assert b.site == pytest.approx((9.0, 3.0))
    assert act.heading == pytest.approx(-math.pi / 2)


def test_wait_never_accepts_with_alpha_zero_and_seeded_acceptance_with_alpha():
    b = bee(Kind.P, Role.UNEMPLOYED, alpha=0.0)
    run(b, perceive(messages=[dance_heard()]), 50)
    assert (b.state, b.role) == ("wait", "unemployed")
    steps = []
    for seed in range(100):
        b = bee(Kind.P, Role.UNEMPLOYED, seed=seed, alpha=0.2, t_wait=1000)
        n = 0
        while b.state == "wait":
            b.act(perceive(messages=[dance_heard(), dance_heard()]))
            n += 1
        steps.append(n)
    mean = sum(steps) / len(steps)  # geometric: 1 / (1 - 0.8^2) = 2.78 steps
    assert 2.0 < mean < 3.6


# -- employed forager: locate, load, local search, homing ------------------------------------

def test_locate_walks_along_omega_until_arrived_then_loads():
    b = put(bee(Kind.P), State.LOCATE, Role.EMPLOYED, site=(10.0, 0.0))
    assert b.act(perceive(position=(0.0, 0.0), heading=math.pi / 2)) == Action(
        heading=pytest.approx(-math.pi / 2))
    assert b.state == "locate"
    act = b.act(perceive(position=(9.0, 0.5)))  # arrived; nothing seen -> load -> local search
    assert (b.state, b.role) == ("local_search", "employed")
    assert act.heading is not None and act.grip == Kind.NOTHING


def test_locate_loads_an_item_of_its_type_seen_on_the_way():
    b = put(bee(Kind.P), State.LOCATE, Role.EMPLOYED, site=(30.0, 0.0))
    act = b.act(perceive(camera=[seen(Kind.NP), seen(Kind.P, 0.2)]))
    assert (b.state, act) == ("load", Action(heading=0.2, avoid=False, target=3.0))


def test_locate_gives_up_after_t_forage():
    b = put(bee(Kind.P, t_forage=3), State.LOCATE, Role.EMPLOYED, site=(30.0, 0.0))
    run(b, perceive(), 3)
    assert b.state == "locate"
    b.act(perceive())
    assert b.state == "local_search"


def test_employed_load_grips_refreshing_omega_to_the_pickup_point():
    b = put(bee(Kind.P), State.LOAD, Role.EMPLOYED, site=(10.0, 0.0))
    act = b.act(perceive(camera=[seen(Kind.P, distance=1.0)], loadable=[Kind.P],
                         position=(11.0, 2.0)))
    assert act == Action(heading=None, grip=Kind.P) and b.site == (11.0, 2.0)
    act = b.act(perceive(carrying=Kind.P, sink_p=sink(2.0)))
    assert (b.state, act) == ("homing", Action(heading=2.0))


def test_employed_load_keeps_omega_when_refresh_is_off():
    b = put(bee(Kind.P, refresh_site=False), State.LOAD, Role.EMPLOYED, site=(10.0, 0.0))
    b.act(perceive(loadable=[Kind.P], position=(11.0, 2.0)))
    assert b.site == (10.0, 0.0)


def test_local_search_moves_to_a_seen_item_grips_it_and_homes():
    b = put(bee(Kind.NP), State.LOCAL_SEARCH, Role.EMPLOYED, site=(5.0, 5.0))
    act = b.act(perceive(camera=[seen(Kind.NP, 1.0)]))
    assert act == Action(heading=1.0, avoid=False, target=3.0)
    act = b.act(perceive(loadable=[Kind.NP], position=(6.0, 7.0)))
    assert act == Action(heading=None, grip=Kind.NP) and b.site == (6.0, 7.0)
    b.act(perceive(carrying=Kind.NP))
    assert (b.state, b.item_type) == ("homing", Kind.NP)


def test_local_search_random_steps_then_homes_empty_after_t_ls():
    b = put(bee(Kind.P, t_ls=4), State.LOCAL_SEARCH, Role.EMPLOYED, site=(5.0, 5.0))
    for _ in range(4):
        act = b.act(perceive())
        assert b.state == "local_search" and act.heading is not None and act.avoid
    act = b.act(perceive(sink_p=sink(-2.0)))
    assert (b.state, b.role, b.item_type, act) == ("homing", "employed", Kind.P,
                                                    Action(heading=-2.0))


def test_rule2_np_forager_failing_to_relocate_turns_p():
    b = put(bee(Kind.NP, t_ls=2), State.LOCAL_SEARCH, Role.EMPLOYED, site=(5.0, 5.0))
    run(b, perceive(), 2)
    act = b.act(perceive(sink_p=sink(0.7), sink_np=sink(-0.7)))
    assert (b.state, b.item_type, act) == ("homing", Kind.P, Action(heading=0.7))


@pytest.mark.parametrize("state", [State.LOCATE, State.LOAD, State.LOCAL_SEARCH])
def test_rule2_np_forager_seeing_a_p_item_turns_p_and_goes_for_it(state):
    b = put(bee(Kind.NP), state, Role.EMPLOYED, site=(30.0, 0.0))
    act = b.act(perceive(camera=[seen(Kind.NP, 0.1), seen(Kind.P, -0.3, 2.0)],
                         position=(1.0, 1.0)))
    assert b.item_type == Kind.P
    assert b.state == ("local_search" if state is State.LOCAL_SEARCH else "load")
    assert act == Action(heading=-0.3, avoid=False, target=2.0)


def test_rule2_while_carrying_np_it_delivers_first_then_returns_to_the_p_item():
    b = put(bee(Kind.NP), State.HOMING, Role.EMPLOYED, site=(30.0, 0.0))
    act = b.act(perceive(carrying=Kind.NP, camera=[seen(Kind.P, 0.0, 2.0)], position=(4.0, 4.0),
                         heading=math.pi / 2, sink_p=sink(0.5), sink_np=sink(-0.5)))
    assert (b.item_type, b.state, act) == (Kind.P, "homing", Action(heading=-0.5))
    assert b.site == pytest.approx((4.0, 6.0))
    b.act(perceive(carrying=Kind.NP, **AT_NP))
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
    b.act(perceive(carrying=Kind.P, **AT_P))
    assert b.state == "offload"
    act = b.act(perceive())
    assert (b.state, b.role, act) == ("locate", "employed",
                                      Action(heading=pytest.approx(math.atan2(4.0, 3.0))))


def test_offload_refused_resumes_homing():
    b = put(bee(Kind.P), State.HOMING, Role.EMPLOYED, site=(3.0, 4.0))
    b.act(perceive(carrying=Kind.P, **AT_P))
    b.act(perceive(carrying=Kind.P, sink_p=sink(0.4)))
    assert b.state == "homing"


def test_employed_back_empty_becomes_unemployed_and_waits():
    b = put(bee(Kind.NP), State.HOMING, Role.EMPLOYED, site=(3.0, 4.0))
    assert b.act(perceive(**AT_P)).heading is not None  # NP: the P sink is not its sink
    b.act(perceive(**AT_NP))
    assert (b.state, b.role, b.item_type) == ("wait", "unemployed", Kind.NP)


# -- the whole cycle and the parameters ------------------------------------------------------

def test_recruited_forager_full_cycle_without_reading_other_robots():
    b = bee(Kind.NP, Role.UNEMPLOYED, alpha=1.0)
    b.act(perceive(messages=[dance_heard(offset=(5.0, 0.0), kind=Kind.P)]))
    assert b.site == (7.0, 0.0) and b.item_type == Kind.P
    b.act(perceive(position=(7.0, 0.5), camera=[seen(Kind.P, 0.0, 1.5)]))
    assert b.state == "load"
    b.act(perceive(position=(7.5, 0.5), loadable=[Kind.P]))
    b.act(perceive(carrying=Kind.P))
    b.act(perceive(carrying=Kind.P, **AT_P))
    b.act(perceive())
    assert (b.state, b.role, b.site) == ("locate", "employed", (7.5, 0.5))


def test_params_reach_the_dataclass_through_runspec_and_bad_ones_fail():
    from epuck_swarm.runspec import RunSpec

    spec = RunSpec(algorithm="honey_bee", params={"honey_bee": {"t_wait": "300",
                                                                "refresh_site": "false"}})
    prm = spec.controller_params()
    assert (prm.t_wait, prm.refresh_site, prm.f_max) == (300, False, 100)
    for bad in ({"t_wait": "abc"}, {"t_wiat": "3"}, {"alpha": "1.5"},
                {"empty_scout_role": "employed"}, {"t_dance": "0"}):
        with pytest.raises(ConfigError, match="honey_bee"):
            RunSpec(algorithm="honey_bee", params={"honey_bee": bad})


@pytest.mark.parametrize("arg", ["honey_bee.t_wait=abc", "honey_bee.nope=1",
                                 "honey_bee.rho=-0.1", "desert_ant.t_load=x"])
def test_cli_bad_param_is_one_line_exit_2(arg, capsys):
    from epuck_swarm.cli import main

    assert main(["run", "--algorithm", arg.split(".")[0], "--param", arg, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "error" in err and arg.split("=")[0] in err
