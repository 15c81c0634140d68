"""The Rerun observer: recordings saved headlessly and read back with rerun's chunk reader."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from epuck_swarm.cli import main
from epuck_swarm.runspec import RunSpec
from epuck_swarm.trial import run_one
from tests.helpers import require

STEPS = 60
RECORD_EVERY = 20


@pytest.fixture(scope="module")
def rr():
    return require("rerun")


class Snapshots:
    """A second observer: the trial's own poses and item lattice after every step."""

    def __init__(self):
        self.poses: dict[int, np.ndarray] = {}
        self.lattice: dict[int, np.ndarray] = {}

    def start(self, trial):
        self._take(trial)

    def after_step(self, trial):
        self._take(trial)

    def finish(self, trial):
        pass

    def _take(self, trial):
        self.poses[trial.t] = np.asarray(trial.backend.poses())[:, :2].copy()
        self.lattice[trial.t] = np.asarray(trial.backend.lattice()).copy()


def _record(tmp_path, backend, steps, detail=False, **spec):
    from epuck_swarm.viz import RerunSession

    spec = RunSpec(
        backend=backend,
        size=30,
        density=0.3,
        swarm_density=0.5,
        steps=steps,
        record_every=RECORD_EVERY,
        **spec,
    )
    path = tmp_path / f"{backend}.rrd"
    session = RerunSession(f"save={path}", detail=detail)
    snaps = Snapshots()
    result = run_one(spec, 3, observers=[session.observer(), snaps])
    from rerun.chunk import RrdReader

    store = RrdReader(path).stream().collect()
    return store, snaps, result


def _events(store, contents):
    """``{entity: [(step, row)]}`` of the non-empty cells of a reader's table."""
    df = store.reader(index="step", contents=contents).to_pandas()
    out: dict[str, list] = {}
    for _, row in df.iterrows():
        for col, value in row.items():
            if col in ("step", "log_time") or value is None:
                continue
            if isinstance(value, float) and np.isnan(value):
                continue
            out.setdefault(col, []).append((int(row["step"]), value))
    return out


def _latest(events, step):
    """The last value logged at or before ``step``, or None."""
    past = [v for s, v in events if s <= step]
    return past[-1] if past else None


def _items_at(events, step):
    """The recorded items at ``step`` as a set of ((x, y), kind)."""
    cells = set()
    for col, ev in events.items():
        if not col.endswith(":positions"):
            continue
        pos = _latest(ev, step)
        ids = _latest(events[col.replace(":positions", ":class_ids")], step)
        if pos is None or len(pos) == 0:
            continue
        xy = np.floor(np.stack(list(pos))).astype(int)
        for (x, y), k in zip(xy.tolist(), np.asarray(ids).tolist(), strict=True):
            cells.add(((x, y), int(k)))
    return cells


def _lattice_items(lattice):
    xs, ys = np.nonzero(lattice)
    return {((int(x), int(y)), int(lattice[x, y])) for x, y in zip(xs, ys, strict=True)}


@pytest.mark.slow
@pytest.mark.parametrize("backend,steps", [("grid", STEPS), ("continuous", 12)])
def test_recording_matches_the_trial(rr, tmp_path, backend, steps):
    store, snaps, result = _record(tmp_path, backend, steps)
    robots = _events(store, "/world/robots")["/world/robots:Points2D:positions"]
    logged = dict(robots)
    assert sorted(logged) == list(range(steps + 1))
    for t in (0, 1, steps // 2, steps):
        got = np.stack(list(logged[t]))
        np.testing.assert_array_equal(got, snaps.poses[t].astype(np.float32))

    items = _events(store, "/world/items/**")
    first = _lattice_items(snaps.lattice[0])
    last = _lattice_items(snaps.lattice[steps])
    assert first - last, "the run should pick up items"
    for t in sorted({0, 1, steps // 3, steps // 2, steps}):
        assert _items_at(items, t) == _lattice_items(snaps.lattice[t])
    # a removed item is gone from the step it was taken on, and stays gone
    removed_at = {}
    for t in range(1, steps + 1):
        for cell in _lattice_items(snaps.lattice[t - 1]) - _lattice_items(snaps.lattice[t]):
            removed_at.setdefault(cell, t)
    cell, t_gone = min(removed_at.items(), key=lambda kv: kv[1])
    assert cell in _items_at(items, t_gone - 1)
    for t in range(t_gone, steps + 1):
        present = _lattice_items(snaps.lattice[t])
        assert (cell in _items_at(items, t)) == (cell in present)

    series = _events(store, "/series/**")
    s = result.series
    for key, col in (
        ("E_P", "/series/foraging/E_P"),
        ("E_NP", "/series/foraging/E_NP"),
        ("tau", "/series/foraging/tau"),
    ):
        ev = series[f"{col}:Scalars:scalars"]
        assert [t for t, _ in ev] == s["t"]
        np.testing.assert_allclose([float(v[0]) for _, v in ev], s[key])
    states = [c for c in series if c.startswith("/series/state/") and c.endswith(":scalars")]
    assert states
    for col in states:
        name = col.split(":")[0].rsplit("/", 1)[1]
        ev = dict(series[col])
        assert float(ev[steps][0]) == pytest.approx(s[f"state:{name}"][-1])


@pytest.mark.slow
def test_static_scene_and_detail(rr, tmp_path):
    store, snaps, _ = _record(tmp_path, "grid", 10, detail=True, algorithm="honey_bee")
    static = store.reader(index=None, contents="/world/**").to_pandas()
    cols = set(static.columns)
    assert "/world/sinks:Boxes2D:half_sizes" in cols
    assert "/world/robots:AnnotationContext:context" in cols
    rays = _events(store, "/world/detail/rays")["/world/detail/rays:LineStrips2D:strips"]
    assert len(rays[0][1]) == 8 * len(snaps.poses[0])
    assert _events(store, "/world/detail/camera")


@pytest.mark.slow
def test_cli_runs_give_one_file_per_seed(rr, tmp_path):
    path = tmp_path / "rec.rrd"
    rc = main(
        [
            "run",
            "--backend",
            "grid",
            "--size",
            "20",
            "--steps",
            "5",
            "--runs",
            "2",
            "--seed",
            "4",
            "--quiet",
            "--rerun",
            f"save={path}",
        ]
    )
    assert rc == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rec-seed4.rrd", "rec-seed5.rrd"]


def test_bad_target_is_a_config_error(capsys):
    rc = main(
        ["run", "--backend", "grid", "--size", "20", "--steps", "5", "--quiet", "--rerun", "show"]
    )
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "save=PATH.rrd" in err


def test_missing_extra_says_how_to_install(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "rerun", None)  # import rerun -> ImportError
    rc = main(
        ["run", "--backend", "grid", "--size", "20", "--steps", "5", "--quiet", "--rerun", "spawn"]
    )
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and 'pip install "epuck-swarm[viz]"' in err
