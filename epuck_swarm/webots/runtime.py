"""Running one controller script per robot, in lockstep, inside one process.

Each robot runs its own instance of the script in its own module namespace, in a greenlet
of its own (:class:`ScriptRobot`); the trial asks the robots in a fixed order every basic
time step, and each one's script runs until its next ``robot.step``. While a script runs:

- ``controller`` names :mod:`epuck_swarm.webots.controller`, and whatever it named before
  is put back as soon as the script suspends, so the emulation is only seen inside runs;
- what it prints goes to stderr, each line prefixed with its robot's name (nothing with
  :func:`quiet`), so ``--json`` output stays clean;
- a watchdog stops it after ``webots.stall_seconds`` of wall time without a step.

A fault (an exception, ``sys.exit``, a stall) stops that robot alone, with one line on
stderr naming the robot, the script's line and the exception; ``webots.strict`` makes it
end the run (:class:`~.errors.WebotsFault`). Python's ``random`` and numpy's legacy global
generator are seeded from the run's seed for the run (and put back after), so a script
that draws from them repeats with its seed. At the run's end every script's ``step``
returns -1 and it has :data:`GRACE_SECONDS` to finish.
"""

from __future__ import annotations

import builtins
import contextlib
import ctypes
import io
import random
import sys
import threading
import time
import weakref
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from greenlet import GreenletExit, getcurrent, greenlet

from ..contract import Action, Controller, Kind
from ..errors import ConfigError
from . import controller as _controller
from .errors import ScriptEnded, ScriptStalled, WebotsFault
from .link import _CURRENT, STOPPED, RobotLink
from .params import WebotsParams

#: Wall-clock seconds a script has to finish once its ``step`` returned -1 (Webots': one).
GRACE_SECONDS = 1.0
#: How often the watchdog looks (s), at most.
WATCH_EVERY = 0.05

_MISSING = object()
_QUIET = [False]
#: The thread whose script runs now, if any: a script swaps the process's
#: ``sys.modules['controller']`` and ``sys.stdout``, so two threads must not run scripts at
#: once (a Dask worker of several threads); the second is refused.
_RUNNING: list[int | None] = [None]


@contextlib.contextmanager
def quiet(on: bool = True) -> Iterator[None]:
    """Silence what the scripts print (and the emulation's warnings) while the block runs."""
    before = _QUIET[0]
    _QUIET[0] = on
    try:
        yield
    finally:
        _QUIET[0] = before


class Console(io.TextIOBase):
    """A robot's console: whole lines to the run's stderr, prefixed with the robot's name."""

    def __init__(self, swarm: ScriptSwarm, name: str):
        self._swarm = swarm
        self._prefix = f"[{name}] "
        self._line = ""

    def writable(self) -> bool:  # noqa: D102
        return True

    def write(self, s: str) -> int:  # noqa: D102
        if self._swarm.quiet:
            return len(s)
        text = self._line + s
        *lines, self._line = text.split("\n")
        out = self._swarm.stderr
        for line in lines:
            out.write(self._prefix + line + "\n")
        return len(s)

    def flush(self) -> None:  # noqa: D102
        if self._line and not self._swarm.quiet:
            self._swarm.stderr.write(self._prefix + self._line + "\n")
        self._line = ""


class Watchdog:
    """Stops a script that runs too long without a step: raises ScriptStalled inside it.

    The exception is raised asynchronously in the thread that runs the scripts
    (``PyThreadState_SetAsyncExc``), so a pure Python loop is stopped; a script blocked in
    a C call (``time.sleep``) is stopped when it returns. A daemon thread that ends with
    its swarm.
    """

    def __init__(self, swarm: ScriptSwarm):
        self.lock = threading.Lock()
        self.link: RobotLink | None = None
        self.since = 0.0
        self.limit = swarm.params.stall_seconds
        self.thread_id = threading.get_ident()
        self._stop = threading.Event()
        ref = weakref.ref(swarm)
        self._thread = threading.Thread(
            target=self._watch, args=(ref,), name="webots-watchdog", daemon=True
        )
        self._thread.start()

    def _watch(self, ref: weakref.ref) -> None:
        every = min(WATCH_EVERY, self.limit / 4)
        while not self._stop.wait(every):
            if ref() is None:
                return
            with self.lock:
                link = self.link
                if link is not None and time.perf_counter() - self.since > self.limit:
                    ctypes.pythonapi.PyThreadState_SetAsyncExc(
                        ctypes.c_ulong(self.thread_id), ctypes.py_object(ScriptStalled)
                    )
                    self.since = time.perf_counter()  # once a limit, then again

    def stop(self) -> None:  # noqa: D102
        self._stop.set()


class ScriptSwarm:
    """Every robot's script of one trial: the shared code, console, watchdog and clock.

    It is also the trial's observer of the scripts (``ControllerSpec.observers``): at the
    end of the run it tells every script that the simulation is over.

    Args:
        params: the run's Webots parameters.
        seed: the seed of Python's ``random`` (and numpy's legacy generator) for the run.
    """

    def __init__(self, params: WebotsParams, seed: int):
        self.params = params
        self.path = str(Path(params.script).resolve())
        source = Path(self.path).read_text(encoding="utf-8")
        self.code = compile(source, self.path, "exec")
        self.seed = seed
        self.links: list[RobotLink] = []
        self.stderr: Any = sys.stderr
        self.quiet = _QUIET[0]
        self.faults = 0
        self._warned: set[str] = set()
        self._begun = False
        self._watchdog: Watchdog | None = None
        self._saved: list[Any] | None = None

    # --- the run ----------------------------------------------------------------------

    def _begin(self) -> None:
        """The first resume of the run: seed the shared generators, start the watchdog."""
        self._begun = True
        self.stderr = sys.stderr
        self.quiet = _QUIET[0]
        self._saved = [random.getstate(), np.random.get_state(), list(sys.path)]  # noqa: NPY002
        random.seed(self.seed)
        # The scripts' legacy global generator, seeded per run so that a script that draws
        # from it repeats with its seed (the engine itself never uses it).
        np.random.seed(self.seed % (1 << 32))  # noqa: NPY002
        sys.path.insert(0, str(Path(self.path).parent))
        self._watchdog = Watchdog(self)
        weakref.finalize(self, _restore, self._saved, self._watchdog)

    def resume(self, link: RobotLink) -> Action:
        """Run ``link``'s script until its next ``step`` (or its end); that step's action."""
        if link.greenlet is None:
            if not self._begun:
                self._begin()
            link.console = Console(self, link.name)
            link.greenlet = greenlet(self._main(link))
        self._enter(link)
        if link.stopped is None and not link.greenlet.dead:
            return link.action
        return self._after(link)

    def _enter(self, link: RobotLink) -> None:
        """Switch into the script with the emulation in place; back when it steps."""
        wd = self._watchdog
        assert wd is not None
        me = threading.get_ident()
        if _RUNNING[0] not in (None, me):
            raise ConfigError(
                "Webots run",
                "a script of another thread of this process is running",
                "one thread at a time per process: a Dask worker runs Webots scripts with "
                "--nthreads 1 (a script swaps the process's controller module and stdout)",
            )
        _RUNNING[0] = me
        out, err = sys.stdout, sys.stderr
        before = sys.modules.get("controller", _MISSING)
        sys.stdout = sys.stderr = link.console
        sys.modules["controller"] = _controller
        _CURRENT[0] = link
        link.parent = getcurrent()
        try:
            wd.since = time.perf_counter()
            wd.link = link
            link.greenlet.switch()
            with wd.lock:
                wd.link = None
        except ScriptStalled:  # it stepped just as the watchdog fired: stop it all the same
            wd.link = None
            if not link.greenlet.dead:
                link.greenlet.throw(GreenletExit)
            self._fault(link, None, "stalled")
        finally:
            _CURRENT[0] = None
            _RUNNING[0] = None
            sys.stdout, sys.stderr = out, err
            if before is _MISSING:
                sys.modules.pop("controller", None)
            else:
                sys.modules["controller"] = before  # type: ignore[assignment]

    def _after(self, link: RobotLink) -> Action:
        if link.greenlet.dead and link.stopped is None:
            link.stopped = "ended"
            if not link.ended:
                link.console.write(f"its script ended at t = {link.now / 1000:g} s; it stops\n")
        if link.stopped is None:
            return link.action
        if link.fault_line is not None and self.params.strict:
            raise WebotsFault(link.fault_line)
        return STOPPED

    def _main(self, link: RobotLink):
        """The greenlet's body: the script, in a module namespace of its own."""

        def run() -> None:
            namespace = {
                "__name__": "__main__",
                "__file__": self.path,
                "__builtins__": builtins,
                "__doc__": None,
                "__package__": None,
                "__spec__": None,
                "__loader__": None,
            }
            try:
                exec(self.code, namespace)
            except GreenletExit:
                raise
            except ScriptEnded:
                pass  # it went on stepping after the run's end: ended, as Webots would
            except ScriptStalled as e:
                self._fault(link, e, "stalled")
            except BaseException as e:  # noqa: BLE001  (a script's fault is its robot's)
                self._fault(link, e, "raised")

        return run

    def _fault(self, link: RobotLink, e: BaseException | None, why: str) -> None:
        """Stop ``link``'s robot for a fault, with its one line (unless the run ends)."""
        if link.stopped is not None:
            return
        if link.ended:  # the run is over: it did not end within its grace; Webots kills it
            return
        link.stopped = "fault"
        self.faults += 1
        line = fault_line(link.name, self.path, e, why, self.params.stall_seconds)
        link.fault_line = line
        if not self.params.strict:
            self.stderr.write(line + "\n")

    # --- the end of the run (ControllerSpec.observers) ----------------------------------

    def start(self, trial: Any) -> None:  # noqa: D102
        pass

    def after_step(self, trial: Any) -> None:  # noqa: D102
        pass

    def finish(self, trial: Any) -> None:
        """The run is over: every script's ``step`` returns -1; it has a second to end."""
        if not self._begun:
            return
        wd = self._watchdog
        assert wd is not None
        wd.limit = GRACE_SECONDS
        for link in self.links:
            link.ended = True
            if link.greenlet is not None and not link.greenlet.dead and link.stopped is None:
                self._enter(link)
                if not link.greenlet.dead:
                    link.greenlet.throw(GreenletExit)
            if link.console is not None:
                link.console.flush()
        assert self._saved is not None
        _restore(self._saved, wd)

    # --- diagnostics --------------------------------------------------------------------

    def warn(self, link: RobotLink, message: str) -> None:
        """One warning line for ``message``, the first time any robot of the run gives it."""
        if message in self._warned:
            return
        self._warned.add(message)
        if not self.quiet:
            self.stderr.write(f"[{link.name}] Warning: {message}\n")


def _restore(saved: list[Any], watchdog: Watchdog) -> None:
    """Put back the generators and the import path, stop the watchdog (once)."""
    watchdog.stop()
    state, np_state, path = saved
    if state is None:
        return
    saved[0] = None
    random.setstate(state)
    np.random.set_state(np_state)  # noqa: NPY002
    sys.path[:] = path


def fault_line(name: str, path: str, e: BaseException | None, why: str, stall: float) -> str:
    """The one line of a script's fault: its robot, the script's line, what happened."""
    script = Path(path).name
    line = _script_line(e, path) if e is not None else None
    where = f"{script}:{line}" if line is not None else script
    if why == "stalled":
        what = f"ran {stall:g} s of wall time without calling step()"
    elif isinstance(e, SystemExit):
        what = f"called sys.exit({e.code!r})" if e.code is not None else "called sys.exit()"
    else:
        assert e is not None
        what = f"{type(e).__name__}: {e}".rstrip(": ")
    return f"epuck-swarm: webots: {name}: {where}: {what}; its robot stops, the run goes on"


def _script_line(e: BaseException, path: str) -> int | None:
    """The script's line in ``e``'s traceback: its deepest frame of the script."""
    tb = e.__traceback__
    line = None
    while tb is not None:
        if tb.tb_frame.f_code.co_filename == path:
            line = tb.tb_lineno
        tb = tb.tb_next
    return line


class ScriptRobot:
    """One robot's controller: its own instance of the Webots script (the adapter).

    It turns the robot's Perceptions into device readings and the script's commands into
    Actions, every basic time step (``ControllerSpec.decides = "tick"``).
    """

    role = "webots"

    def __init__(self, swarm: ScriptSwarm, link: RobotLink):
        self.swarm = swarm
        self.link = link

    @property
    def state(self) -> str:
        """``running``, or ``stopped`` once its script ended or faulted."""
        return "running" if self.link.stopped is None else "stopped"

    @property
    def item_type(self) -> Kind:
        """The robot's initial item type (its ``customData``)."""
        return self.link.item_type

    @property
    def leds(self) -> tuple[int, ...]:
        """``led0``-``led9`` as last set (0: off), for frames and the viewer."""
        return tuple(self.link.leds)

    def act(self, perception: Any) -> Action:
        """This basic time step's action: sample, then run the script to its next step."""
        link = self.link
        link.on_tick(perception)
        if link.stopped is not None:
            return STOPPED
        if link.sleep > 1:  # inside a step of several basic steps
            link.sleep -= 1
            return link.hold()
        return self.swarm.resume(link)


def build(
    params: WebotsParams, item_types: list[Kind], rngs: list[np.random.Generator]
) -> list[Controller]:
    """One robot per item type, each with its own instance of ``params.script``."""
    seed = int(rngs[0].integers(1 << 62)) if rngs else 0
    swarm = ScriptSwarm(params, seed)
    robots: list[Controller] = []
    for i, (kind, rng) in enumerate(zip(item_types, rngs, strict=True)):
        link = RobotLink(swarm, i, kind, rng, params)
        swarm.links.append(link)
        robots.append(ScriptRobot(swarm, link))
    return robots
