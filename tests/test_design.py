"""Design files: parsing, one-line errors, expansion counts, order-free seeds."""

import tomllib
from pathlib import Path

import pytest

from epuck_swarm.cli import main
from epuck_swarm.design import derive, load_design, parse_design
from epuck_swarm.errors import ConfigError

DESIGNS = Path(__file__).resolve().parent.parent / "designs"


def design(factors, **top):
    return parse_design({"runs": 2, "steps": 50, **top, "factors": factors})


def test_full_design_is_the_source_factorial():
    d = load_design(DESIGNS / "full.toml")
    assert d.n_configurations == 121_500
    assert len(d.configurations()) == 121_500
    assert d.runs == 30 and d.steps == 10_000


def test_reduced_design_feeds_every_measure():
    d = load_design(DESIGNS / "reduced.toml")
    f = dict(d.factors)
    assert set(f["algorithm"]) == {"naive", "desert_ant", "honey_bee"}
    assert set(f["distribution"]) == {"uniform", "gaussian", "vein", "clustered"}
    assert 0.0 in f["ratio"] and len(f["ratio"]) >= 3 and len(f["tau"]) >= 3
    assert len(f["swarm_density"]) >= 3 and len(f["density"]) >= 3 and len(f["size"]) == 1
    assert d.runs >= 5


def test_omitted_factors_take_defaults_and_values_are_typed():
    cfgs = design({"swarm_density": [0.3, 1]}).configurations()
    assert len(cfgs) == 2
    v = cfgs[1].as_dict()
    assert v["swarm_density"] == 1.0 and isinstance(v["swarm_density"], float)
    assert v["algorithm"] == "naive" and v["size"] == 50
    assert cfgs[0].spec().swarm_density == 0.3


def test_cross_product_order_is_deterministic():
    d = design({"size": [20, 30], "tau": [0.1, 0.9]})
    assert [(c.as_dict()["size"], c.as_dict()["tau"]) for c in d.configurations()] == [
        (20, 0.1),
        (20, 0.9),
        (30, 0.1),
        (30, 0.9),
    ]


def test_controller_params_apply_to_their_algorithm_only():
    d = design({"algorithm": ["naive", "honey_bee"], "param.honey_bee.t_wait": [200, 300]})
    cfgs = d.configurations()
    assert len(cfgs) == 3  # naive once, honey bee twice
    assert "param.honey_bee.t_wait" not in cfgs[0].as_dict()
    engine = design({"param.navigation.depth": [4.0, 5.0]}).configurations()
    assert len(engine) == 2 and engine[0].spec().engine().navigation.depth == 4.0


@pytest.mark.parametrize(
    "data,field",
    [
        ({"runs": 2, "steps": 5, "factors": {"colour": ["red"]}}, "factors.colour"),
        ({"runs": 2, "steps": 5, "factors": {"size": []}}, "factors.size"),
        ({"runs": 2, "steps": 5, "factors": {"size": 50}}, "factors.size"),
        ({"runs": 2, "steps": 5, "factors": {"size": [50, 50]}}, "factors.size"),
        ({"runs": 2, "steps": 5, "speed": 3}, "speed"),
        ({"steps": 5}, "runs"),
        ({"runs": 0, "steps": 5}, "runs"),
        ({"runs": 2, "steps": 5, "seed": -1}, "seed"),
        ({"runs": 2, "steps": 5, "factors": {"param.honey_bee": [1]}}, "factors.param.honey_bee"),
    ],
)
def test_bad_designs_are_one_line_errors(data, field):
    with pytest.raises(ConfigError) as e:
        parse_design(data)
    assert field in str(e.value) and "\n" not in str(e.value)


def test_check_rejects_bad_values_naming_the_factor():
    with pytest.raises(ConfigError, match="factors.density"):
        design({"density": [0.5, 1.5]}).check()
    with pytest.raises(ConfigError, match="factors.param.navigation.depth"):
        design({"param.navigation.depth": ["deep"]}).check()
    with pytest.raises(ConfigError, match="factors.param.navigation.nonsense"):
        design({"param.navigation.nonsense": [1]}).check()


@pytest.mark.parametrize("levels", [[100, "inf"], [True, 1], ["a", False]])
def test_a_factors_levels_are_of_one_kind(levels):
    """One type per factor column, so that every batch of a sweep's results reads together."""
    with pytest.raises(ConfigError, match="factors.param.honey_bee.t_wait.*of one kind"):
        design({"param.honey_bee.t_wait": levels})
    assert design({"param.honey_bee.phi": [0.5, 1]})  # an int and a float are both numbers


def test_cli_reports_a_bad_design_on_one_line(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text("runs = 2\nsteps = 10\n[factors]\nsize = []\n")
    assert main(["sweep", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "factors.size" in err


def test_seeds_do_not_depend_on_order_or_other_configurations():
    a = design({"size": [20, 30], "tau": [0.1, 0.9]}, seed=5)
    b = design({"tau": [0.9, 0.1], "size": [30, 20, 40]}, seed=5)
    seeds_a = {(r.config.canonical(), r.index): (r.run_id, r.seed) for r in a.runs_of()}
    seeds_b = {(r.config.canonical(), r.index): (r.run_id, r.seed) for r in b.runs_of()}
    assert all(seeds_b[k] == v for k, v in seeds_a.items())
    assert len({s for _, s in seeds_a.values()}) == len(seeds_a)
    assert all(0 <= s < 2**63 for _, s in seeds_a.values())
    other = design({"size": [20, 30], "tau": [0.1, 0.9]}, seed=6)
    assert not {r.seed for r in other.runs_of()} & {s for _, s in seeds_a.values()}
    cfg = a.configurations()[0]
    run = next(r for r in a.runs_of() if r.index == 1 and r.config == cfg)
    assert derive(5, cfg, 1) == (run.run_id, run.seed)


def test_listing_a_default_is_the_same_configuration_as_omitting_it():
    assert (
        design({}).configurations()[0].config_id
        == design({"tau": [0.5], "algorithm": ["naive"]}).configurations()[0].config_id
    )


def test_canonical_copy_round_trips(tmp_path):
    d = design(
        {
            "size": [20, 30],
            "param.honey_bee.t_wait": [200],
            "algorithm": ["honey_bee"],
            "distribution": ["uniform"],
        },
        seed=9,
        description='say "hi"',
    )
    f = tmp_path / "copy.toml"
    f.write_text(d.to_toml())
    assert load_design(f) == d


def test_same_seeds_pairs_levels_and_keeps_ids_apart():
    plain = design({"algorithm": ["naive"], "backend": ["grid", "continuous"]})
    paired = design(
        {"algorithm": ["naive"], "backend": ["grid", "continuous"]}, same_seeds=["backend"]
    )
    by = {}
    for r in paired.runs_of():
        by.setdefault(r.index, {})[r.config.as_dict()["backend"]] = r
    for runs in by.values():
        assert runs["grid"].seed == runs["continuous"].seed
        assert runs["grid"].run_id != runs["continuous"].run_id
    # pairing changes the seeds, and the ids, so a sweep directory never mixes the two
    assert not {r.run_id for r in plain.runs_of()} & {r.run_id for r in paired.runs_of()}
    assert len({r.seed for r in plain.runs_of()}) == 4
    again = parse_design(tomllib.loads(paired.to_toml()))
    assert again == paired and again.same_seeds == ("backend",)


@pytest.mark.parametrize("value", ["backend", ["colour"], [1]])
def test_same_seeds_must_name_factors(value):
    with pytest.raises(ConfigError, match="same_seeds"):
        design({"algorithm": ["naive"]}, same_seeds=value)


@pytest.mark.parametrize("path", sorted(DESIGNS.glob("*.toml")), ids=lambda p: p.name)
def test_every_shipped_design_round_trips_through_its_canonical_toml(path):
    d = load_design(path)
    text = d.to_toml()
    data = tomllib.loads(text)
    assert data["factors"] == {k: list(v) for k, v in d.factors}
    assert parse_design(data, root=path.parent) == d
    assert tomllib.loads(parse_design(data, root=path.parent).to_toml()) == data


# ----------------------------------------------------------------------------- sample
SAMPLED = {"size": [20, 30, 40], "tau": [0.1, 0.5, 0.9], "algorithm": ["naive", "honey_bee"]}


def _values(d):
    return [c.values for c in d.configurations()]


def test_a_sample_is_reproducible_nested_and_in_the_factorial_order():
    full = _values(design(SAMPLED, seed=3))
    five = _values(design(SAMPLED, seed=3, sample=5))
    assert len(five) == 5 and five == _values(design(SAMPLED, seed=3, sample=5))
    assert five == [v for v in full if v in set(five)]  # the factorial's order
    ten = _values(design(SAMPLED, seed=3, sample=10))
    assert set(five) <= set(ten)  # a larger sample keeps the smaller one's
    assert _values(design(SAMPLED, seed=3, sample=18)) == full  # all of them
    assert five != _values(design(SAMPLED, seed=4, sample=5))


def test_a_sample_is_uniform_over_the_configurations():
    """Inclusion counts over 3,000 base seeds, 6 of 18: chi-square against 1/3 each."""
    full = _values(design(SAMPLED))
    counts = dict.fromkeys(full, 0)
    for seed in range(3000):
        for v in _values(design(SAMPLED, seed=seed, sample=6)):
            counts[v] += 1
    expected = 3000 * 6 / 18
    chi2 = sum((c - expected) ** 2 / expected for c in counts.values())
    assert chi2 < 40.8  # the 0.001 quantile of chi-square with 17 degrees of freedom


def test_a_sampled_configuration_runs_the_runs_of_the_whole_design():
    whole = {r.run_id: r.seed for r in design(SAMPLED, seed=3).runs_of()}
    sampled = list(design(SAMPLED, seed=3, sample=4).runs_of())
    assert len(sampled) == 8 and all(whole[r.run_id] == r.seed for r in sampled)


def test_a_sample_keeps_paired_levels_together():
    d = design({**SAMPLED, "backend": ["grid", "continuous"]}, same_seeds=["backend"], sample=4)
    cfgs = [c.as_dict() for c in d.configurations()]
    assert len(cfgs) == 8 and len(d.sampled_from()) == 18
    pairs = {}
    for c in cfgs:
        pairs.setdefault((c["size"], c["tau"], c["algorithm"]), set()).add(c["backend"])
    assert len(pairs) == 4 and all(b == {"grid", "continuous"} for b in pairs.values())


@pytest.mark.parametrize("value", [0, -1, 19, True, 2.5, "3", [3]])
def test_a_bad_sample_is_one_line_naming_the_bound(value):
    with pytest.raises(ConfigError) as e:
        design(SAMPLED, sample=value)
    text = str(e.value)
    assert "sample" in text and "an integer in [1, 18]" in text and "\n" not in text


@pytest.mark.slow
def test_a_sample_round_trips_and_the_report_names_it(tmp_path, capsys):
    d = design({"size": [10, 12], "tau": [0.2, 0.8], "backend": ["grid"]}, seed=1, sample=2)
    assert parse_design(tomllib.loads(d.to_toml())) == d
    f = tmp_path / "sample.toml"
    f.write_text(d.to_toml().replace("steps = 50", "steps = 5"))
    out = tmp_path / "sweep"
    assert main(["sweep", str(f), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    assert main(["report", str(out), "--out", str(tmp_path / "report")]) == 0
    text = next((tmp_path / "report").glob("*.md")).read_text()
    assert "A sample: 2 of the design's 4 configurations" in text
