"""The Perception -> observation vector mapping and the network file (numpy only)."""

import json
import math

import numpy as np
import pytest

from epuck_swarm.contract import Beacon, Kind
from epuck_swarm.errors import ConfigError
from epuck_swarm.observation import ACTION_FORMS, BLOCKS, Encoding, action_bounds, decode
from epuck_swarm.policy import Network, genome_size
from epuck_swarm.testing import perceive, seen


def _perception(**kw):
    return perceive(**kw)


def test_the_vector_has_the_declared_blocks_and_each_reads_its_sense():
    enc = Encoding(camera_slots=2, message_slots=1)
    assert tuple(enc.shapes()) == BLOCKS
    assert enc.size == 8 + 32 + 12 + 8 + 2 + 8 + 4 + 2 + 5 + 4
    p = _perception(
        camera=(seen(Kind.NP, bearing=math.pi / 2, distance=2.5),),
        sink_p=Beacon(bearing=0.0, distance=10.0, at_sink=True),
        carrying=Kind.P,
    )
    v = enc.encode_one(p)
    sl = enc.slices()
    cam = v[sl["camera"]].reshape(2, 6)
    assert cam[0].tolist() == pytest.approx([0, 1, 0, 1, 0, 0.5])
    assert cam[1].tolist() == [0] * 6  # an empty slot
    assert v[sl["carrying"]].tolist() == [1, 0]
    # the home beacon is the P sink's (the carried item's): straight ahead, 10 cells, at it
    assert v[sl["home"]].tolist() == pytest.approx([0, 1, 0.5, 1])
    assert v[sl["sinks"]][:4].tolist() == pytest.approx([0, 1, 0.5, 1])


def test_the_items_block_is_the_nearest_p_and_np_whatever_lies_nearer():
    enc = Encoding(blocks=("camera", "items"), camera_slots=2, camera_range=5.0)
    p = _perception(
        camera=(
            seen(Kind.NP, bearing=0.0, distance=1.0),
            seen(Kind.ROBOT, bearing=0.3, distance=1.5),
            seen(Kind.NP, bearing=-0.5, distance=2.0),
            seen(Kind.P, bearing=-math.pi / 2, distance=4.0),
        ),
    )
    v = enc.encode_one(p)
    sl = enc.slices()
    cam = v[sl["camera"]].reshape(2, 6)
    assert cam[:, 0].tolist() == [0, 0]  # the two nearest slots hold no P item
    items = v[sl["items"]].reshape(2, 4)
    assert items[0].tolist() == pytest.approx([1, -1, 0, 0.8])  # P: seen, to the right, 4 cells
    assert items[1].tolist() == pytest.approx([1, 0, 1, 0.2])  # NP: the nearer of the two
    assert not enc.encode_one(_perception())[sl["items"]].any()  # nothing in view: all zero


def test_a_subset_of_blocks_keeps_the_canonical_order_and_a_bad_name_is_refused():
    enc = Encoding(blocks=("carrying", "proximity"))
    assert enc.blocks == ("proximity", "carrying") and enc.size == 10
    with pytest.raises(ConfigError, match="observation.blocks"):
        Encoding(blocks=("proximity", "sonar"))
    with pytest.raises(ConfigError, match="observation.proximity"):
        Encoding(proximity="scaled")


def test_destroyed_robots_read_zero_and_bounds_hold_the_values():
    enc = Encoding()
    m = enc.encode([_perception(camera=(seen(Kind.P, distance=4.9),)), None])
    assert m.dtype == np.float32 and m.shape == (2, enc.size)
    assert not m[1].any()
    low = np.concatenate([lo.ravel() for lo, _ in enc.bounds().values()])
    high = np.concatenate([hi.ravel() for _, hi in enc.bounds().values()])
    assert (m[0] >= low).all() and (m[0] <= high).all()


@pytest.mark.parametrize("form", list(ACTION_FORMS))
def test_decode_reads_flags_above_one_half_and_the_larger_grip(form):
    low, high = action_bounds(form, 6.0)
    assert len(low) == len(ACTION_FORMS[form])
    names = ACTION_FORMS[form]
    a = np.zeros(len(names))
    a[names.index("grip_P")], a[names.index("grip_NP")] = 0.6, 0.9
    a[names.index("release")] = 0.51
    act = decode(form, a)
    assert act.grip == Kind.NP and act.release
    a[names.index("grip_NP")] = 0.4
    assert decode(form, a).grip == Kind.P
    a[names.index("grip_P")] = 0.5  # not above one half
    assert decode(form, a).grip == Kind.NOTHING
    if form == "wheels":
        a[:2] = (1.5, -2.0)
        assert decode(form, a).wheels == (1.5, -2.0) and decode(form, a).heading is None
    else:
        a[:3] = (0.3, 0.7, 0.9)
        act = decode(form, a)
        assert (act.heading, act.speed, act.avoid, act.wheels) == (0.3, 0.7, True, None)


def test_a_network_file_round_trips_as_data_and_a_broken_one_is_one_line(tmp_path):
    enc = Encoding(blocks=("proximity", "carrying"))
    n = genome_size(enc, "wheels", (3,))
    assert n == 3 * (10 + 1) + 5 * (3 + 1)
    net = Network.from_genome(np.arange(n) / n, enc, "wheels", (3,), 6.0, {"note": "test"})
    path = net.save(tmp_path / "net")
    assert path.suffix == ".npz" and path.with_suffix(".json").is_file()
    back = Network.load(path.with_suffix(".json"))
    assert np.array_equal(back.genome(), net.genome()) and back.info == {"note": "test"}
    x = np.linspace(0, 1, enc.size)
    out = back(x)
    assert out.shape == (5,) and abs(out[0]) <= 6.0 and 0 <= out[2] <= 1
    assert np.array_equal(out, net(x))
    header = json.loads(path.with_suffix(".json").read_text())
    header["version"] = 99
    path.with_suffix(".json").write_text(json.dumps(header))
    with pytest.raises(ConfigError, match="weights"):
        Network.load(path)
    with pytest.raises(ConfigError, match="NAME.npz"):
        Network.load(tmp_path / "missing.npz")


def test_a_genome_of_the_wrong_length_is_refused():
    with pytest.raises(ConfigError, match="genome"):
        Network.from_genome(np.zeros(3), Encoding(), "heading", (4,), 6.0)


@pytest.mark.parametrize("form", list(ACTION_FORMS))
def test_decode_many_is_decode_of_every_row(form):
    from epuck_swarm.observation import decode_many

    low, high = action_bounds(form, 6.0)
    rows = np.random.default_rng(1).uniform(low, high, size=(40, len(low)))
    assert decode_many(form, rows) == [decode(form, r) for r in rows]
