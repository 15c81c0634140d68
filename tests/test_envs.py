"""The learning environments: PettingZoo's and Gymnasium's own checks, seeds and rewards."""

import math

import numpy as np
import pytest

from epuck_swarm.errors import ConfigError
from epuck_swarm.observation import Encoding, max_wheel_speed
from epuck_swarm.policy import Network, genome_size
from epuck_swarm.runspec import RunSpec
from epuck_swarm.trial import Trial
from tests.helpers import require

require("pettingzoo")
require("gymnasium")

from pettingzoo.test import parallel_api_test, parallel_seed_test  # noqa: E402

from epuck_swarm.envs import foraging_v0  # noqa: E402
from epuck_swarm.envs.single import OneLearner, SharedPolicy  # noqa: E402

SMALL = dict(size=12, density=0.3, swarm_density=0.5, steps=25)
GRID = dict(SMALL, backend="grid")


@pytest.mark.slow
@pytest.mark.parametrize(
    "config",
    [SMALL, dict(GRID, action="heading"), dict(SMALL, action="heading", flat=True)],
    ids=["continuous-wheels", "grid-heading", "continuous-heading-flat"],
)
def test_pettingzoo_parallel_api_and_seed_tests_pass(config):
    parallel_api_test(foraging_v0.parallel_env(**config), num_cycles=30)
    parallel_seed_test(lambda: foraging_v0.parallel_env(**config), num_cycles=30)


@pytest.mark.slow
def test_pettingzoo_aec_api_test_passes_on_the_converted_env():
    from pettingzoo.test import api_test

    api_test(foraging_v0.env(**dict(SMALL, steps=8)), num_cycles=8)


@pytest.mark.slow
@pytest.mark.parametrize("cls", [OneLearner, SharedPolicy])
def test_gymnasium_check_env_passes_on_the_single_agent_views(cls):
    from gymnasium.utils.env_checker import check_env

    check_env(cls(render_mode="rgb_array", **dict(SMALL, steps=10)))


def test_reset_builds_the_run_that_seed_builds_everywhere_else():
    env = foraging_v0.parallel_env(**SMALL)
    env.reset(seed=11)
    trial = Trial.build(env.spec, 11)
    assert np.array_equal(env.trial.backend.poses(), trial.backend.poses())
    assert np.array_equal(env.trial.backend.lattice(), trial.backend.lattice())
    assert env.possible_agents == [f"robot_{i}" for i in range(6)] == env.agents


def _heading_net(tmp_path, encoding):
    n = genome_size(encoding, "heading", (4,))
    genome = np.random.default_rng(5).normal(0.0, 0.7, n)
    engine = RunSpec().engine()
    net = Network.from_genome(genome, encoding, "heading", (4,), max_wheel_speed(engine))
    return net, net.save(tmp_path / "heading.npz")


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["continuous", "grid"])
def test_a_policy_in_the_env_is_the_evolved_controller_in_a_run(tmp_path, backend):
    """The env's observations are the controller's: the same network gives the same run."""
    config = dict(SMALL, backend=backend, steps=40)
    env = foraging_v0.parallel_env(action="heading", flat=True, **config)
    net, path = _heading_net(tmp_path, env.encoding)
    obs, _ = env.reset(seed=4)
    total = 0.0
    while env.agents:
        obs, rewards, _, _, infos = env.step({a: net(o) for a, o in obs.items()})
        total += sum(rewards.values())
    spec = RunSpec(algorithm="evolved", params={"evolved": {"weights": str(path)}}, **config)
    trial = Trial.build(spec, 4)
    result = trial.run()
    assert np.array_equal(env.trial.backend.poses(), trial.backend.poses())  # bit for bit
    assert trial.backend.poses()[:, :2].std() > 0.5  # the robots went somewhere
    led = env.trial.backend.ledger
    assert [led.delivered[k] for k in led.delivered] == [result.delivered_P, result.delivered_NP]
    assert total == result.delivered_P + result.delivered_NP
    assert infos["robot_0"]["E_P"] == result.E_P


@pytest.mark.slow
def test_rewards_are_each_robots_deliveries_weighted_and_shared_gives_the_team_total():
    config = dict(backend="grid", size=12, density=0.3, swarm_density=0.5, steps=150)
    config |= dict(reward_P=1.0, reward_NP=3.0)
    from epuck_swarm.controllers.evolved import SHIPPED

    net = Network.load(SHIPPED)
    for shared in (False, True):
        env = foraging_v0.parallel_env(
            flat=True,
            shared_reward=shared,
            action=net.form,
            blocks=net.encoding.blocks,
            camera_slots=net.encoding.camera_slots,
            **config,
        )
        obs, _ = env.reset(seed=2)
        per_agent = dict.fromkeys(env.possible_agents, 0.0)
        while env.agents:
            obs, rewards, _, _, _ = env.step({a: net(o) for a, o in obs.items()})
            if shared:
                assert len(set(rewards.values())) == 1
            for a, r in rewards.items():
                per_agent[a] += r
        led = env.trial.backend.ledger
        team = led.delivered[1] * 1.0 + led.delivered[2] * 3.0
        assert team > 0  # the shipped forager (evolved on the grid) delivers in this world
        if shared:
            assert all(v == team for v in per_agent.values())
        else:
            assert sum(per_agent.values()) == team and len(set(per_agent.values())) > 1


def test_observations_dict_and_flat_hold_the_same_numbers():
    d = foraging_v0.parallel_env(**SMALL)
    f = foraging_v0.parallel_env(flat=True, **SMALL)
    od, _ = d.reset(seed=3)
    of, _ = f.reset(seed=3)
    for a in d.agents:
        assert np.array_equal(np.concatenate([v.ravel() for v in od[a].values()]), of[a])
        assert d.observation_space(a).contains(od[a]) and f.observation_space(a).contains(of[a])


def test_bad_configuration_is_one_config_error():
    with pytest.raises(ConfigError, match="action"):
        foraging_v0.parallel_env(**GRID)  # wheels on the grid
    with pytest.raises(ConfigError, match="render_mode"):
        foraging_v0.parallel_env(render_mode="human", **SMALL)
    with pytest.raises(ConfigError, match="learners"):
        foraging_v0.parallel_env(learners=[99], **SMALL)
    with pytest.raises(ConfigError, match="--size"):
        foraging_v0.parallel_env(size=3)
    env = foraging_v0.parallel_env(**SMALL)
    env.reset(seed=0)
    with pytest.raises(ConfigError, match="finite"):
        env.step({"robot_0": np.array([math.nan, 0, 0, 0, 0])})


def test_a_scenario_file_configures_the_env_and_keywords_override_it():
    from epuck_swarm.worlds.scenario import SCENARIO_DIR

    env = foraging_v0.parallel_env(
        scenario=SCENARIO_DIR / "scenario_b.toml", action="heading", size=20, steps=5
    )
    assert (env.spec.distribution, env.spec.size, env.spec.backend) == ("gaussian", 20, "grid")
    assert len(env.possible_agents) == 10


def test_one_learner_among_scripted_robots_and_rgb_frames():
    env = OneLearner(learner=2, render_mode="rgb_array", algorithm="naive", **SMALL)
    obs, _ = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    assert env.env.trial.controllers[0].state == "explore"  # a naive robot
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    for _ in range(3):
        obs, r, term, trunc, _ = env.step(env.action_space.sample())
    assert not term and not trunc


def test_shared_policy_stacks_every_robot():
    env = SharedPolicy(**SMALL)
    obs, _ = env.reset(seed=1)
    assert obs.shape == (6, Encoding().size)
    obs, r, term, trunc, _ = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs) and isinstance(r, float)
