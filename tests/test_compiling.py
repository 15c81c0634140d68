"""No silent compile: a run says when numba compiles the engine's kernels and its progress bar
leaves that time out; the kernels are cached where the package's user can write."""

from __future__ import annotations

import io
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from epuck_swarm import compiling

REPO = Path(__file__).resolve().parents[1]


def fresh_function():
    """A numba function no process has compiled: a new closure each call, never cached."""
    from numba import njit

    scale = time.perf_counter_ns() % 7 + 2

    @njit(cache=False)
    def f(x):
        total = 0.0
        for i in range(x.shape[0]):
            total += x[i] * scale
        return total

    return f


def test_a_compile_is_said_once_and_paused_out():
    import numpy as np

    said, paused = [], []
    f = fresh_function()
    with compiling.watch(said.append, lambda: paused.append(1)) as spent:
        f(np.ones(3))
        f(np.ones(3))  # compiled: no event
        fresh_function()(np.ones(3))  # a second compilation: paused again, said once
    assert said == [compiling.notice()] and "compiling the engine's kernels" in said[0]
    assert len(paused) == len(spent) == 2 and all(s > 0 for s in spent)
    with compiling.watch(said.append) as spent:
        f(np.ones(3))
    assert len(said) == 1 and spent == []


def test_a_progress_bar_leaves_the_compile_time_out():
    import numpy as np
    from tqdm import tqdm

    bar = tqdm(total=10, file=io.StringIO(), mininterval=0)
    bar.update(1)
    t0 = time.perf_counter()
    with compiling.watch(None, bar.unpause):
        fresh_function()(np.ones(3))
    compile_seconds = time.perf_counter() - t0
    bar.update(1)
    elapsed = bar.format_dict["elapsed"]
    bar.close()
    assert compile_seconds > 0.05
    assert elapsed < compile_seconds / 2  # its clock restarted after the compile


def test_the_cache_goes_where_the_user_can_write(tmp_path, monkeypatch):
    monkeypatch.delenv(compiling.CACHE_ENV, raising=False)
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    read_only_package = blocker / "epuck_swarm"  # nothing can be created under a file
    user = tmp_path / "cache" / "epuck-swarm" / "numba"
    choice = compiling.choose_cache(read_only_package, user)
    assert choice == compiling.CacheChoice("user", user) and user.is_dir()
    nowhere = blocker / "cache"
    last = compiling.choose_cache(read_only_package, nowhere)
    assert last.where == "temporary" and os.access(last.path.parent, os.W_OK)
    writable = tmp_path / "pkg"
    assert compiling.choose_cache(writable, user) == compiling.CacheChoice("package", writable)
    monkeypatch.setenv(compiling.CACHE_ENV, str(tmp_path / "mine"))
    assert compiling.choose_cache(read_only_package, user).where == compiling.CACHE_ENV


def test_the_user_cache_dir_follows_xdg(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert compiling.user_cache_dir() == tmp_path / "epuck-swarm" / "numba"


PROBE = """
import json, numpy as np
from epuck_swarm import compiling
from epuck_swarm.runspec import RunSpec
from epuck_swarm.trial import Trial
import numba
r = Trial.build(RunSpec(backend="grid", size=12, steps=3, record_every=3), 0).run()
print(json.dumps({"where": compiling.CACHE.where, "path": str(compiling.CACHE.path),
                  "numba": numba.config.CACHE_DIR, "package": str(compiling.PACKAGE)}))
"""


def _installed_copy(root: Path) -> Path:
    """The package laid out as it installs (package-dir), copied under ``root``."""
    site = root / "site"
    shutil.copytree(REPO / "epuck_swarm", site / "epuck_swarm", ignore=_no_caches)
    for folder in ("controllers", "worlds", "analysis"):
        shutil.copytree(REPO / folder, site / "epuck_swarm" / folder, ignore=_no_caches)
    return site


def _no_caches(_, names):
    return [n for n in names if n == "__pycache__"]


def _read_only_run(site: Path, home: Path) -> subprocess.CompletedProcess:
    """Run PROBE with ``site`` read-only: by its mode, or for root by a read-only bind mount."""
    env = {**os.environ, "PYTHONPATH": str(site), "HOME": str(home), "XDG_CACHE_HOME": ""}
    env.pop(compiling.CACHE_ENV, None)
    probe = [sys.executable, "-c", PROBE]
    if os.geteuid() != 0:
        for p in sorted(site.rglob("*"), reverse=True) + [site]:
            p.chmod(p.stat().st_mode & ~0o222)
        return subprocess.run(probe, capture_output=True, text=True, env=env, timeout=600, cwd=home)
    unshare = shutil.which("unshare")
    if unshare is None:
        pytest.skip("root without unshare cannot make a read-only copy")
    script = f'mount --bind "{site}" "{site}" && mount -o remount,bind,ro "{site}" && ' + " ".join(
        f"'{a}'" for a in probe
    )
    r = subprocess.run(
        [unshare, "-m", "sh", "-c", script],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
        cwd=home,  # not the checkout, whose package would come first on sys.path
    )
    if "mount" in r.stderr and r.returncode != 0:
        pytest.skip(f"no read-only bind mount here: {r.stderr.strip().splitlines()[-1]}")
    return r


@pytest.mark.slow
def test_a_read_only_install_caches_its_kernels_in_the_user_cache(tmp_path):
    site = _installed_copy(tmp_path)
    home = tmp_path / "home"
    home.mkdir()
    r = _read_only_run(site, home)
    assert r.returncode == 0, r.stderr[-2000:]
    got = json.loads(r.stdout.strip().splitlines()[-1])
    user = home / ".cache" / "epuck-swarm" / "numba"
    assert got["package"].startswith(str(site)) and got["where"] == "user"
    assert got["path"] == got["numba"] == str(user)
    assert list(user.rglob("*.nbi")) and list(user.rglob("*.nbc"))  # the kernels, cached
    assert not list(site.rglob("*.nbi"))


@pytest.mark.slow
def test_the_first_run_says_it_compiles_and_a_later_one_does_not(tmp_path):
    env = {**os.environ, compiling.CACHE_ENV: str(tmp_path / "numba")}
    argv = [sys.executable, "-m", "epuck_swarm", "run", "--backend", "grid", "--size", "12"]
    argv += ["--steps", "3", "--json"]
    first = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=600)
    assert first.returncode == 0, first.stderr
    notes = [line for line in first.stderr.splitlines() if "compiling" in line]
    assert notes == [
        f"note: compiling the engine's kernels (once: about 30 s on a 2-core VM; "
        f"cached in {tmp_path / 'numba'})"
    ]
    later = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=600)
    assert later.returncode == 0 and "compiling" not in later.stderr
