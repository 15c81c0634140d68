"""The engine's kernels compiled by numba: where they are cached, and saying when a run compiles.

numba compiles a kernel the first time it is called and, with ``cache=True``, keeps the
machine code for later processes. Compiling all of the engine's kernels takes about half a
minute on a 2-core VM (README), so a run says so when it has to, and its progress bar
does not count that time (:func:`watch`).

Where the cache goes is decided once, when the package is imported and before numba is (so
that the decision reaches every kernel module and every worker process, through the
environment): ``NUMBA_CACHE_DIR`` if the user set it; else beside the modules, in their
``__pycache__``, when the package's folder is writable (numba's default); else a user cache
directory, ``$XDG_CACHE_HOME/epuck-swarm/numba`` (``~/.cache/epuck-swarm/numba``), as for a
package installed where its user cannot write; else a folder in the temporary directory,
where the kernels are compiled again after a reboot but a run does not fail (numba, left to
itself, raises at import when it finds no writable place).
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: The variable numba reads its cache folder from (numba.core.config.CACHE_DIR).
CACHE_ENV = "NUMBA_CACHE_DIR"
#: The package folder whose ``__pycache__`` numba uses by default.
PACKAGE = Path(__file__).resolve().parent


@dataclass(frozen=True)
class CacheChoice:
    """Where the compiled kernels are cached, and why there.

    Attributes:
        where: ``NUMBA_CACHE_DIR`` (the user's), ``package`` (beside the modules),
            ``user`` (the user cache directory) or ``temporary``.
        path: the folder (for ``package``, the package's; numba writes each module's
            kernels into the ``__pycache__`` beside it).
    """

    where: str
    path: Path


def user_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/epuck-swarm/numba``, or ``~/.cache/epuck-swarm/numba``."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "epuck-swarm" / "numba"


def _writable(folder: Path) -> bool:
    """Whether a file can be created in ``folder`` (made if missing): a real test, as numba's."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError:
        return False
    return True


def choose_cache(package: Path = PACKAGE, user: Path | None = None) -> CacheChoice:
    """Where the kernels should be cached (see the module's docstring for the order)."""
    given = os.environ.get(CACHE_ENV)
    if given:
        return CacheChoice(CACHE_ENV, Path(given))
    if _writable(package / "__pycache__"):
        return CacheChoice("package", package)
    user = user_cache_dir() if user is None else user
    if _writable(user):
        return CacheChoice("user", user)
    uid = os.getuid() if hasattr(os, "getuid") else "user"
    return CacheChoice("temporary", Path(tempfile.gettempdir()) / f"epuck-swarm-numba-{uid}")


def configure_cache(package: Path = PACKAGE) -> CacheChoice:
    """Decide the cache folder and tell numba (the environment, or its config if loaded)."""
    choice = choose_cache(package)
    if choice.where in ("user", "temporary"):
        os.environ[CACHE_ENV] = str(choice.path)
        config = sys.modules.get("numba.core.config")
        if config is not None:  # numba was imported before us: set what it already read
            config.CACHE_DIR = str(choice.path)  # type: ignore[attr-defined]
    return choice


#: The decision of this process (made on import of the package).
CACHE = configure_cache()


def notice() -> str:
    """The line a run prints when numba starts compiling the engine's kernels."""
    where = CACHE.path if CACHE.where != "package" else CACHE.path / "**" / "__pycache__"
    return f"compiling the engine's kernels (once: about 30 s on a 2-core VM; cached in {where})"


@contextlib.contextmanager
def watch(
    say: Callable[[str], None] | None = None, paused: Callable[[], None] | None = None
) -> Iterator[list[float]]:
    """Say so when numba compiles, and tell a progress bar to leave that time out.

    numba announces every compilation it does (a cache miss; loading from the cache is not
    one) as a ``numba:compile`` event. While inside, the first one calls ``say`` with
    :func:`notice`'s line, and the end of each outermost one calls ``paused`` (a tqdm bar's
    ``unpause``, which restarts its clock from its last update, so its rate and ETA are
    the steps' alone).

    Yields:
        The seconds each outermost compilation took, as they end.
    """
    from numba.core import event

    spent: list[float] = []

    class Listener(event.Listener):
        def __init__(self) -> None:
            self.depth, self.said, self.began = 0, False, 0.0

        def on_start(self, ev: Any) -> None:
            if self.depth == 0:
                self.began = time.perf_counter()
                if not self.said and say is not None:
                    say(notice())
                self.said = True
            self.depth += 1

        def on_end(self, ev: Any) -> None:
            self.depth -= 1
            if self.depth == 0:
                spent.append(time.perf_counter() - self.began)
                if paused is not None:
                    paused()

    with event.install_listener("numba:compile", Listener()):
        yield spent


#: The warm-up trial: an arena this many cells a side, this many robots, this many steps,
#: at most this item density (a Lambda = 12 arena holds at most 0.89 of its cells in items).
WARM_SIZE, WARM_ROBOTS, WARM_STEPS, WARM_DENSITY = 12, 4, 20, 0.5


def warm_up(specs: Iterable[Any]) -> None:
    """Run small copies of ``specs`` a few steps, so that numba compiles what they call.

    What a sweep's parent does before its workers start: the kernels are compiled once,
    here, into the cache the workers then load (instead of each worker compiling them at
    once on its first run). Each spec's trial is built small (a Lambda = 12 arena of its
    distribution, four robots) and its results are thrown away. Call it inside
    :func:`watch` to say so when it compiles.
    """
    from epuck_swarm.worlds import GENERATORS, load_generators

    from .errors import ConfigError
    from .plan import resolve
    from .trial import Trial

    load_generators()
    seen = set()
    for spec in specs:
        key = (spec.algorithm, spec.backend)
        if key in seen:
            continue
        seen.add(key)
        distribution = spec.distribution if spec.distribution in GENERATORS else "uniform"
        try:
            small = spec.replace(
                world=None,
                distribution=distribution,
                size=WARM_SIZE,
                density=min(spec.density, WARM_DENSITY),
            )
            trial = Trial.build(resolve(small, 0, n_robots=WARM_ROBOTS))
        except ConfigError:
            continue  # the runs themselves say what is wrong
        trial.start()
        for _ in range(min(WARM_STEPS, spec.steps)):
            trial.step()
