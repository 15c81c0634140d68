"""Failing early and saying what was meant: output paths before the first step, results
directories, files that are not checkpoints, parameter tables named as TOML tables, and
warnings for tables no run reads."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from epuck_swarm import files
from epuck_swarm.cli import main
from epuck_swarm.design import parse_design
from epuck_swarm.errors import ConfigError
from epuck_swarm.results import read_results
from epuck_swarm.tuning.study import parse_study

#: A place no file can be created in, even by root: /proc takes no new files.
NOWHERE = Path("/proc/epuck-swarm-nowhere")
#: A run that would take hours: an output checked after it would time the test out.
ENDLESS = ["--size", "12", "--steps", "100000000"]


def cli(*argv: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "epuck_swarm", *argv],
        capture_output=True,
        text=True,
        timeout=90,
        cwd=cwd,
    )


@pytest.fixture(scope="module")
def design(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("d") / "d.toml"
    path.write_text("runs = 1\nsteps = 100000000\n[factors]\nsize = [12]\n")
    return path


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("s") / "s.toml"
    path.write_text(
        'backend = "grid"\nsize = 12\nsteps = 100000000\nrecord_every = 100\nseeds = [1]\n'
        'trials = 1\n[search]\ntau = { type = "float", low = 0.0, high = 1.0 }\n'
    )
    return path


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc")
@pytest.mark.parametrize(
    "argv,field",
    [
        (["run", *ENDLESS, "--out", f"{NOWHERE}/x.parquet"], "--out"),
        (["run", *ENDLESS, "--movie", f"{NOWHERE}/x.gif"], "--movie"),
        (["run", *ENDLESS, "--frames", f"{NOWHERE}/frames"], "--frames"),
        (
            ["run", *ENDLESS, "--checkpoint-every", "5", "--checkpoint", str(NOWHERE)],
            "--checkpoint",
        ),
        (["run", *ENDLESS, "--rerun", f"save={NOWHERE}/x.rrd"], "--rerun"),
        (["compare", *ENDLESS, "--plot", f"{NOWHERE}/c.png"], "--plot"),
        (["sweep", "DESIGN", "--out", str(NOWHERE)], "--out"),
        (["compare", "DESIGN", "--out", str(NOWHERE)], "--out"),
        (["tune", "STUDY", "--out", str(NOWHERE)], "--out"),
        (["report", ".", "--out", str(NOWHERE)], "--out"),
    ],
)
def test_an_unwritable_output_is_refused_before_the_first_step(
    argv, field, design, study, tmp_path
):
    argv = [{"DESIGN": str(design), "STUDY": str(study)}.get(a, a) for a in argv]
    r = cli(*argv, cwd=tmp_path)  # an endless run: a late check would time out
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"epuck-swarm: error: {field}: "), lines
    assert "writable" in lines[0] and ".tmp" not in lines[0]


def test_a_file_in_a_place_that_takes_none_names_the_file_not_its_temporary(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    target = blocker / "x.parquet"  # under a file: no folder can be made there
    with pytest.raises(OSError) as e:
        files.write_bytes(target, b"data")
    assert e.value.filename == str(target)
    assert files.unwritable(target.parent) is not None
    assert files.unwritable(tmp_path / "new" / "deeper") is None  # created when written
    assert not list(tmp_path.rglob("*.tmp"))


def test_read_results_refuses_anything_but_a_results_directory(tmp_path):
    run_file = tmp_path / "runs" / "naive.parquet"
    run_file.parent.mkdir()
    run_file.write_bytes(b"PAR1")
    (tmp_path / "empty").mkdir()
    for path, why in (
        (run_file, "this is a file"),
        (tmp_path / "no" / "such" / "dir", "does not exist"),
        (tmp_path / "empty", "holds none"),
    ):
        with pytest.raises(ConfigError) as e:
            read_results(path)
        assert str(path) in str(e.value) and why in str(e.value)
        assert "a sweep directory" in e.value.allowed and "\n" not in str(e.value)
    with pytest.raises(ConfigError, match="a readable Parquet file"):
        read_results(run_file.parent)  # a folder of Parquet files, one of them broken


def test_resume_from_a_file_that_is_no_checkpoint_says_so(tmp_path, capsys):
    toml = tmp_path / "some.toml"
    toml.write_text('algorithm = "naive"\n')
    assert main(["run", "--resume", str(toml)]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith("epuck-swarm: error: --resume: ") and "not a checkpoint" in line
    assert "BadZipFile" not in line


def test_a_misspelt_table_is_named_as_the_toml_table(tmp_path, capsys):
    sc = tmp_path / "sc.toml"
    sc.write_text('algorithm = "honey_bee"\nsteps = 3\n[params.honeybee]\nt_wait = 3\n')
    assert main(["run", str(sc), "--quiet"]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "sc.toml: [params.honeybee]" in line and "[params.honey_bee]" in line
    assert "--param" not in line


def test_a_table_for_an_algorithm_not_running_is_a_warning(tmp_path, capsys):
    sc = tmp_path / "sc.toml"
    sc.write_text('backend = "grid"\nsize = 12\nsteps = 2\n[params.honey_bee]\nt_wait = 3\n')
    assert main(["run", str(sc), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "warning: sc.toml: [params.honey_bee] not used: the algorithm is naive" in err
    assert main(["run", str(sc), "--quiet", "--algorithm", "honey_bee"]) == 0
    assert "warning" not in capsys.readouterr().err
    flags = ["--backend", "grid", "--size", "12", "--steps", "2", "--quiet"]
    assert main(["run", *flags, "--param", "desert_ant.t_load=3"]) == 0
    assert "warning: --param desert_ant.t_load not used" in capsys.readouterr().err


def test_a_design_or_study_warns_of_a_parameter_no_algorithm_reads():
    lone = parse_design({"runs": 1, "steps": 2, "factors": {"param.honey_bee.t_wait": [100, 200]}})
    (line,) = lone.warnings()
    assert '"param.honey_bee.t_wait" not used' in line and "naive" in line
    crossed = parse_design(
        {
            "runs": 1,
            "steps": 2,
            "factors": {"algorithm": ["naive", "honey_bee"], "param.honey_bee.t_wait": [100]},
        }
    )
    assert crossed.warnings() == []
    study = parse_study(
        {
            "backend": "grid",
            "size": 10,
            "steps": 20,
            "record_every": 10,
            "seeds": [1],
            "params": {"desert_ant": {"t_load": 4}},
            "search": {"tau": {"type": "float", "low": 0.0, "high": 1.0}},
        },
        where="st.toml",
    )
    assert study.warnings == (
        "st.toml: [params.desert_ant] not used: the algorithm is naive, not desert_ant",
    )


def test_compare_accepts_only_the_flags_it_uses(capsys):
    with pytest.raises(SystemExit):
        main(["compare", "--help"])
    help_text = capsys.readouterr().out
    assert "--steps" in help_text and "--backend" not in help_text  # it runs both
    with pytest.raises(SystemExit) as e:
        main(["compare", "--backend", "grid", "--steps", "2"])
    assert e.value.code == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "unrecognized arguments: --backend" in line
