"""Desert ant and honey bee on the continuous backend: site fidelity, recruitment, tau(t).

Small worlds (Lambda = 20, 10 robots) and a few hundred steps keep each test to seconds.
"""

import json

import numpy as np
import pytest
from epuck_swarm.controllers.honey_bee import HoneyBeeParams
from helpers import hand_world

from epuck_swarm.contract import Kind
from epuck_swarm.recorder import Recorder
from epuck_swarm.runspec import RunSpec
from epuck_swarm.trial import Trial
from epuck_swarm.world import World

#: Real trials of hundreds of steps: the slow lane.
pytestmark = pytest.mark.slow

#: Two pick-ups of one robot this close (cells) count as the same site.
SAME_SITE = 3.0


def fidelity(series: dict) -> float:
    """Share of a robot's pick-ups within SAME_SITE of its previous pick-up."""
    last: dict[int, tuple[float, float]] = {}
    near = pairs = 0
    for r, x, y in zip(series["pickup_robot"], series["pickup_x"], series["pickup_y"], strict=True):
        if r in last:
            pairs += 1
            near += np.hypot(x - last[r][0], y - last[r][1]) <= SAME_SITE
        last[r] = (x, y)
    assert pairs >= 20, f"too few repeat pick-ups to judge ({pairs})"
    return near / pairs


def run(algorithm: str, seed: int, steps: int, world: World | None = None, **spec):
    spec = RunSpec(
        algorithm=algorithm,
        backend="continuous",
        size=20,
        swarm_density=0.5,
        steps=steps,
        record_every=25,
        **spec,
    )
    return Trial.build(spec, seed, world=world).run()


def test_desert_ants_return_to_their_sites_more_than_naive_robots():
    world = dict(distribution="clustered", density=0.2, ratio=0.5, tau=0.5)
    ant = fidelity(run("desert_ant", 1, 400, **world).series)
    naive = fidelity(run("naive", 1, 400, **world).series)
    assert ant >= 0.6
    assert ant >= naive + 0.25, (ant, naive)


def _block_world(size=20, x=(2, 8), y=(12, 18)) -> World:
    """One solid block of P items far from the sinks (the only site there is)."""
    return hand_world(size, {(i, j): Kind.P for i in range(*x) for j in range(*y)})


class DanceWatch:
    """Records, in true arena cells, every advertised site and every recruit's site."""

    def start(self, trial):
        self.origin = trial.backend.poses()[:, :2].copy()  # the PI frames' origins
        self.sensed_at = self.origin  # where each robot was when it sensed this step
        self.roles = [c.role for c in trial.controllers]
        self.danced: list[tuple[int, np.ndarray]] = []
        self.recruits: dict[int, tuple[int, np.ndarray]] = {}

    def after_step(self, trial):
        pose = trial.backend.poses()
        for i, (c, a) in enumerate(zip(trial.controllers, trial.actions, strict=True)):
            if a.broadcast is not None:
                assert a.broadcast.kind == Kind.P  # rule 3: only P sites are danced
                self.danced.append((trial.t, self.sensed_at[i] + np.array(a.broadcast.site_offset)))
            if self.roles[i] == "unemployed" and c.role == "employed":
                self.recruits[i] = (trial.t, self.origin[i] + np.array(c.site))
        self.roles = [c.role for c in trial.controllers]
        self.sensed_at = pose[:, :2].copy()

    def finish(self, trial):
        pass


# The grid hears a dance from the cell it was made in and integrates paths exactly, so a
# recruit's site is the danced one exactly; the body's odometry is off by a fraction of a cell.
# How many robots a dance recruits in one run is a matter of the draws, so the body's case
# counts the recruits of three seeds (1-8 recruited 1, 2, 3, 1, 2, 1, 5 and 0 robots); the
# grid's seed 6 recruits 3 (seeds 1-12: 1, 1, 0, 2, 3, 3, 3, 3, 3, 0, 0 and 1).
@pytest.mark.parametrize(
    "backend, seeds, least_recruits, told_within",
    [("continuous", (1, 2, 3), 3, 0.5), ("grid", (6,), 3, 1e-9)],
)
def test_honey_bees_dance_and_recruits_reach_the_advertised_site(
    backend, seeds, least_recruits, told_within
):
    # At the published Phi = 0.8: the default site-quality model (``front``) rates the
    # block's interior above it.
    told = [d for seed in seeds for d in _dance_run(backend, seed)]
    assert len(told) >= least_recruits
    # the site a recruit takes is the one danced, re-expressed in its own frame: exact up to
    # odometry (the dance is heard from where it was made, the receiver measured where it
    # senses, contract.Message)
    assert np.median(told) < told_within, told


def _dance_run(backend, seed) -> list[float]:
    """One run on the block world, its dances and recruits checked.

    Returns:
        For each recruit, how far its site lies from the nearest site danced before.
    """
    world = _block_world()
    watch = DanceWatch()
    spec = RunSpec(
        algorithm="honey_bee",
        backend=backend,
        size=20,
        swarm_density=0.5,
        tau=1.0,
        steps=250,
        record_every=50,
        params={"honey_bee": {"scout_share": 0.5, "t_wait": 400}},
    )
    # the watch reads each controller's site and each Action: the per-robot path
    trial = Trial.build(spec, seed, world=world, observers=[watch], per_robot=True)
    result = trial.run()
    s = result.series
    sink_centre = np.array(world.sink(Kind.P).centre)
    if not watch.danced:
        return []
    assert len(watch.danced) >= 20  # a dance lasts t_dance steps
    if watch.recruits:
        assert max(s["t_recruitment"][1:]) > 0
    told = []
    for robot, (t, site) in watch.recruits.items():
        heard = [d for when, d in watch.danced if when <= t]
        told.append(min(np.hypot(*(site - d)) for d in heard))
        assert np.hypot(*(site - sink_centre)) > 8.0  # far from the sink: a real trip
        if t > spec.steps - 100:  # recruited too late to judge the trip
            continue
        picks = [
            (pt, x, y)
            for pt, r, x, y in zip(
                s["pickup_t"], s["pickup_robot"], s["pickup_x"], s["pickup_y"], strict=True
            )
            if r == robot and pt > t
        ]
        assert picks, f"recruit {robot} never loaded"
        pt, x, y = picks[0]
        assert pt - t <= 100
        # it loads the first item it sees near the site: within camera range of where it
        # stands, and it stands no farther than the arrival radius from the site
        reach = trial.spec.engine().sensors.camera_range + HoneyBeeParams().arrival_radius
        assert np.hypot(x - site[0], y - site[1]) <= reach
    return told


def test_tau_rises_from_zero_above_half_on_a_uniform_world_with_r_075():
    result = run("honey_bee", 1, 300, distribution="uniform", density=0.2, ratio=0.75, tau=0.0)
    tau = result.series["tau"]
    assert tau[0] == 0.0
    assert max(tau) > 0.5
    assert max(result.series["tau_active"][1:]) > 0.5
    assert result.delivered_P > 0


@pytest.mark.parametrize("algorithm", ["desert_ant", "honey_bee"])
def test_cli_runs_the_algorithm_with_a_controller_param(algorithm, capsys):
    from epuck_swarm.cli import main

    param = "honey_bee.t_wait=300" if algorithm == "honey_bee" else "desert_ant.t_forage=50"
    code = main(
        [
            "run",
            "--algorithm",
            algorithm,
            "--size",
            "12",
            "--steps",
            "30",
            "--record-every",
            "10",
            "--param",
            param,
            "--json",
        ]
    )
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    section, rest = param.split(".")
    name, value = rest.split("=")
    assert out["config"][section][name] == int(value)
    assert out["algorithm"] == algorithm


def test_recorder_pickups_match_the_ledger():
    rec = Recorder(every=50)
    spec = RunSpec(
        algorithm="desert_ant",
        size=20,
        swarm_density=0.5,
        steps=150,
        distribution="uniform",
        density=0.2,
        ratio=0.5,
        record_every=50,
    )
    trial = Trial.build(spec, 3, observers=[rec])
    result = trial.run()
    s = result.series
    led = trial.backend.ledger
    picked = sum(led.delivered.values()) + sum(led.carried.values())
    assert len(s["pickup_t"]) == picked > 0
    kinds = np.array(s["pickup_kind"])
    assert set(kinds.tolist()) <= {int(Kind.P), int(Kind.NP)}
    # every pick-up happened where an item was: within gripper reach of an item cell
    items = np.argwhere(trial.world.items != 0) + 0.5
    for x, y in zip(s["pickup_x"], s["pickup_y"], strict=True):
        assert np.min(np.hypot(items[:, 0] - x, items[:, 1] - y)) < 1.5
