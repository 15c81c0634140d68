"""Frames and movies of a run: drawn where things are, written as asked, and harmless to results."""

from __future__ import annotations

import json
import math
import sys

import numpy as np
import pytest
from PIL import Image, ImageSequence

from epuck_swarm.cli import main
from epuck_swarm.contract import Kind
from epuck_swarm.frames import FrameObserver, FrameOptions
from epuck_swarm.frames.painter import (
    ROBOT_RADIUS,
    STATE_PALETTE,
    ArenaPainter,
    Scene,
    frame_shape,
)
from epuck_swarm.frames.snapshot import Snapshot, declared_states
from epuck_swarm.results import to_row
from epuck_swarm.runspec import RunSpec
from epuck_swarm.trial import Trial, run_one
from epuck_swarm.viz.scene import KIND_COLORS
from epuck_swarm.world import nest_layout
from tests.helpers import hand_world, require

#: Short runs per backend: (size, steps, frame period).
SHORT = {"grid": (20, 40, 10), "continuous": (16, 12, 4)}


def _spec(backend, **kw):
    size, steps, _ = SHORT[backend]
    return RunSpec(
        backend=backend,
        algorithm="honey_bee",
        size=size,
        density=0.3,
        swarm_density=0.5,
        steps=steps,
        record_every=4,
        **kw,
    )


def _fingerprint(result) -> str:
    row = to_row(result)
    row.pop("wall_seconds")
    return json.dumps(row, sort_keys=True, default=str)


# --- rendering changes nothing --------------------------------------------------------------


@pytest.mark.parametrize("backend", ["grid", "continuous"])
def test_frames_and_movie_do_not_change_the_result(tmp_path, backend):
    spec = _spec(backend)
    _, steps, every = SHORT[backend]
    plain = run_one(spec, 5)
    options = FrameOptions(
        frames=tmp_path / "frames", every=every, movie=tmp_path / "run.gif", width=320, detail=True
    )
    options.check(spec)
    painter = FrameObserver(options)
    drawn = run_one(spec, 5, observers=[painter])
    assert _fingerprint(drawn) == _fingerprint(plain)
    expected = list(range(0, steps + 1, every))
    assert [int(p.stem.split("_")[1]) for p in painter.written] == expected
    first, last = (np.asarray(Image.open(painter.written[i]).convert("RGB")) for i in (0, -1))
    assert (first != last).any()  # the robots moved: the frames follow the run
    with Image.open(tmp_path / "run.gif") as gif:
        assert sum(1 for _ in ImageSequence.Iterator(gif)) == len(expected)


# --- what a frame shows ---------------------------------------------------------------------


def _scene(size, states=("explore", "homing")):
    sinks, _ = nest_layout(size)
    return Scene(
        size=size,
        sinks=sinks,
        name="hand-made",
        states=states,
        step_seconds=None,
        proximity_range=5.0,
        camera_range=5.0,
        camera_fov=2 * math.pi,
    )


def _pixels_of(frame, painter, color):
    """Data coordinates (cells) of the frame's pixels of exactly ``color``, inside the arena."""
    ys, xs = np.nonzero(np.all(frame == np.asarray(color, dtype=np.uint8), axis=-1))
    pts = painter.ax.transData.inverted().transform(
        np.column_stack([xs + 0.5, frame.shape[0] - ys - 0.5])
    )
    n = painter.scene.size
    inside = (pts[:, 0] > 0) & (pts[:, 0] < n) & (pts[:, 1] > 1.2) & (pts[:, 1] < n)
    return pts[inside]


def _color_at(frame, painter, x, y):
    px, py = painter.ax.transData.transform((x, y))
    return tuple(int(v) for v in frame[int(frame.shape[0] - py), int(px)])


def test_items_fill_the_middle_half_of_their_cell():
    size = 30
    items = {(2, 5): Kind.P, (20, 25): Kind.P, (11, 17): Kind.NP}
    lattice = np.zeros((size, size), dtype=np.int8)
    for (x, y), k in items.items():
        lattice[x, y] = k
    painter = ArenaPainter(_scene(size), width=640)
    snap = Snapshot(
        t=0,
        steps=10,
        tau=0.5,
        E_P=0.0,
        E_NP=float("nan"),
        lattice=lattice,
        xy=np.zeros((0, 2)),
        heading=np.zeros(0),
        carried=np.zeros(0, np.int8),
        states=(),
    )
    frame = painter.paint(snap)
    assert frame.shape == (*frame_shape(640), 3)
    for kind in (Kind.P, Kind.NP):
        pts = _pixels_of(frame, painter, KIND_COLORS[kind])
        cells = {(x, y) for (x, y), k in items.items() if k == kind}
        got = {(int(px), int(py)) for px, py in pts}
        assert got == cells
        frac = pts - np.floor(pts)
        assert frac.min() >= 0.25 - 1e-9 and frac.max() <= 0.75 + 1e-9  # half a cell, centred
        assert len(pts) >= 0.8 * len(cells) * (painter.ax.bbox.width / size / 2) ** 2
    assert painter.caption(snap) == "step 0 of 10    τ = 0.50    E_P = 0.00    E_NP = n/a"


def test_robots_by_state_with_heading_and_carried_item():
    size = 20
    painter = ArenaPainter(_scene(size, states=("explore", "homing")), width=640)
    xy = np.array([[5.5, 8.5], [14.5, 12.5]])
    heading = np.array([0.0, math.pi / 2])
    snap = Snapshot(
        t=7,
        steps=10,
        tau=1.0,
        E_P=0.5,
        E_NP=0.25,
        lattice=np.zeros((size, size), dtype=np.int8),
        xy=xy,
        heading=heading,
        carried=np.array([Kind.P, Kind.NOTHING], dtype=np.int8),
        states=("homing", "explore"),
    )
    frame = painter.paint(snap)
    unit = np.column_stack([np.cos(heading), np.sin(heading)])
    behind = xy - 0.3 * unit
    assert _color_at(frame, painter, *behind[0]) == STATE_PALETTE[1]  # homing
    assert _color_at(frame, painter, *behind[1]) == STATE_PALETTE[0]  # explore
    carried = xy[0] + ROBOT_RADIUS * unit[0]
    assert _color_at(frame, painter, *carried) == KIND_COLORS[Kind.P]
    assert _color_at(frame, painter, *(xy[1] + ROBOT_RADIUS * unit[1])) != KIND_COLORS[Kind.P]
    # the heading tick is dark: drawn over the body, from the centre forward
    tick = np.array(_color_at(frame, painter, *(xy[1] + 0.4 * unit[1])))
    assert tick.max() < 90
    assert painter.caption(snap).startswith("step 7 of 10")


def test_state_colours_follow_the_declared_states():
    trial = Trial.build(RunSpec(backend="grid", algorithm="honey_bee", size=20, steps=1), 1)
    states = declared_states(trial.controllers)
    assert states[:2] == ["explore", "load"] and "local_search" in states
    assert len(states) == len(set(states)) <= len(STATE_PALETTE)


def test_detail_draws_rays_and_camera_fields(tmp_path):
    world = hand_world(20)
    trial = Trial.build(RunSpec(backend="grid", size=20, steps=1), 1, world=world)
    plain = FrameObserver(FrameOptions(frames=tmp_path / "a", width=320))
    detail = FrameObserver(FrameOptions(frames=tmp_path / "b", width=320, detail=True))
    for obs in (plain, detail):
        obs.start(trial)
        obs.finish(trial)
    a = np.asarray(Image.open(plain.written[0]).convert("RGB"))
    b = np.asarray(Image.open(detail.written[0]).convert("RGB"))
    assert a.shape == b.shape == (*frame_shape(320), 3)
    assert (a != b).any(axis=-1).sum() > 500  # rays and camera circles around the robots


# --- the command line -----------------------------------------------------------------------


def _run(tmp_path, backend, *extra):
    size, steps, every = SHORT[backend]
    return main(
        [
            "run",
            "--backend",
            backend,
            "--algorithm",
            "honey_bee",
            "--size",
            str(size),
            "--steps",
            str(steps),
            "--seed",
            "2",
            "--quiet",
            "--frame-every",
            str(every),
            "--frame-width",
            "320",
            *extra,
        ]
    )


@pytest.mark.parametrize("backend", ["grid", "continuous"])
def test_cli_frames_and_gif(tmp_path, backend):
    frames, movie = tmp_path / "frames", tmp_path / "out" / "run.gif"
    (frames).mkdir()
    (frames / "step_99999.png").write_bytes(b"stale")  # a previous run's frame goes
    (frames / "notes.txt").write_text("kept")
    assert _run(tmp_path, backend, "--frames", str(frames), "--movie", str(movie)) == 0
    _, steps, every = SHORT[backend]
    pngs = sorted(frames.glob("step_*.png"))
    assert [p.name for p in pngs] == [f"step_{t:05d}.png" for t in range(0, steps + 1, every)]
    assert (frames / "notes.txt").read_text() == "kept"
    with Image.open(pngs[-1]) as im:
        assert im.size == (320, frame_shape(320)[0])
    with Image.open(movie) as gif:
        assert gif.size == (320, frame_shape(320)[0])
        gif_frames = [np.asarray(f.convert("RGB")) for f in ImageSequence.Iterator(gif)]
    assert len(gif_frames) == len(pngs)
    png = np.asarray(Image.open(pngs[-1]).convert("RGB"))
    same = np.all(gif_frames[-1] == png, axis=-1)
    assert same.mean() > 0.9  # one fixed palette holds the scene's colours exactly
    for kind in (Kind.P, Kind.NP):  # an item's pixels keep their exact colour
        color = np.asarray(KIND_COLORS[kind], dtype=np.uint8)
        drawn = np.all(png == color, axis=-1)
        assert drawn.sum() > 0 and np.all(gif_frames[-1][drawn] == color)


def test_cli_mp4(tmp_path):
    require("imageio_ffmpeg")
    import imageio.v2 as iio

    movie = tmp_path / "run.mp4"
    assert _run(tmp_path, "grid", "--movie", str(movie), "--movie-fps", "5") == 0
    _, steps, every = SHORT["grid"]
    reader = iio.get_reader(movie)
    try:
        assert reader.get_meta_data()["fps"] == 5
        shapes = [f.shape for f in reader]
    finally:
        reader.close()
    assert shapes == [(*frame_shape(320), 3)] * (steps // every + 1)


def test_cli_runs_get_their_own_files_and_json_lists_them(tmp_path, capsys):
    rc = main(
        [
            "run",
            "--backend",
            "grid",
            "--size",
            "12",
            "--steps",
            "6",
            "--runs",
            "2",
            "--seed",
            "4",
            "--json",
            "--frames",
            str(tmp_path / "f"),
            "--frame-every",
            "3",
            "--movie",
            str(tmp_path / "m.gif"),
            "--frame-width",
            "240",
        ]
    )
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["frames"] == [str(tmp_path / "f" / "seed4"), str(tmp_path / "f" / "seed5")]
    assert doc["movies"] == [str(tmp_path / "m-seed4.gif"), str(tmp_path / "m-seed5.gif")]
    assert doc["frame_count"] == doc["frames_painted"] == 6 and doc["render_seconds"] > 0
    assert sorted(p.name for p in (tmp_path / "f" / "seed5").iterdir()) == [
        "step_00000.png",
        "step_00003.png",
        "step_00006.png",
    ]


@pytest.mark.parametrize(
    "args,field,allowed",
    [
        (["--movie", "run.avi"], "--movie", "FILE.gif or FILE.mp4"),
        (["--movie", ".gif"], "--movie", "FILE.gif or FILE.mp4"),
        (["--frame-every", "0"], "--frame-every", "integer >= 1"),
        (["--movie-fps", "0"], "--movie-fps", "> 0"),
        (["--frame-width", "50"], "--frame-width", "240"),
        (["--frames", "/proc/epuck-frames"], "--frames", "writable"),
    ],
)
def test_bad_picture_flags_are_one_line_and_exit_2(tmp_path, capsys, args, field, allowed):
    args = [a if not a.endswith((".avi", ".gif")) else str(tmp_path / a) for a in args]
    if "--frame-every" in args or "--movie-fps" in args or "--frame-width" in args:
        args += ["--frames", str(tmp_path / "f")]
    rc = main(["run", "--backend", "grid", "--size", "12", "--steps", "3", "--quiet", *args])
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and field in err and allowed in err
    assert "Traceback" not in err


def test_frames_into_a_file_is_an_error(tmp_path, capsys):
    target = tmp_path / "taken"
    target.write_text("a file")
    assert (
        main(
            [
                "run",
                "--backend",
                "grid",
                "--size",
                "12",
                "--steps",
                "3",
                "--quiet",
                "--frames",
                str(target),
            ]
        )
        == 2
    )
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--frames" in err and "directory" in err


def test_mp4_without_ffmpeg_plugin_says_what_to_install(tmp_path, monkeypatch, capsys):
    require("imageio")
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # import -> ImportError
    rc = main(
        [
            "run",
            "--backend",
            "grid",
            "--size",
            "12",
            "--steps",
            "3",
            "--quiet",
            "--movie",
            str(tmp_path / "run.mp4"),
        ]
    )
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "pip install imageio-ffmpeg" in err
    assert not (tmp_path / "run.mp4").exists()


def test_mp4_without_imageio_says_what_to_install_and_gif_needs_none(tmp_path, monkeypatch, capsys):
    for name in ("imageio", "imageio.v2", "imageio.v3"):
        monkeypatch.setitem(sys.modules, name, None)
    rc = main(
        [
            "run",
            "--backend",
            "grid",
            "--size",
            "12",
            "--steps",
            "3",
            "--quiet",
            "--movie",
            str(tmp_path / "run.mp4"),
        ]
    )
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and 'pip install "epuck-swarm[movie]"' in err
    assert (
        main(
            [
                "run",
                "--backend",
                "grid",
                "--size",
                "12",
                "--steps",
                "3",
                "--quiet",
                "--movie",
                str(tmp_path / "run.gif"),
                "--frame-every",
                "1",
            ]
        )
        == 0
    )
    with Image.open(tmp_path / "run.gif") as gif:
        assert sum(1 for _ in ImageSequence.Iterator(gif)) == 4


def test_a_long_gif_warns_about_memory(tmp_path, capsys):
    spec = RunSpec(backend="grid", size=12, steps=10**6)
    FrameOptions(movie=tmp_path / "long.gif", every=1).check(spec)
    err = capsys.readouterr().err
    assert "warning" in err and "--frame-every" in err and ".mp4" in err
    FrameOptions(movie=tmp_path / "long.gif", every=10**4).check(spec)
    assert capsys.readouterr().err == ""
