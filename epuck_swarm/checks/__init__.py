"""Conformance checks for backends and controllers, as Gymnasium's ``check_env`` is for envs.

``check_backend`` runs the hand-built scenes of :mod:`.backend_scenes` (each shows one rule of
``epuck_swarm/contract.py`` on one body); ``check_controller`` runs the controller checks of
:mod:`.controller_checks` on both backends. A failure raises :class:`ConformanceError`, an
``AssertionError``, whose message names the check and says what the contract asks::

    from epuck_swarm.checks import check_backend, check_controller

    check_backend("grid")                  # a built-in backend, by name
    check_backend(MyBackend, body="continuous")
    check_controller("honey_bee")          # or a ControllerSpec, registered or not

A backend under the checks implements :class:`~epuck_swarm.backends.Backend`, is built by
``factory(world, engine, n_robots, seed)`` and offers ``place_robots(poses)``, one
``(x, y, heading)`` per robot, x and y its centre in cells, heading in radians, or
``place_robot(i, x, y, heading)`` (:func:`place_robots`).
"""

from __future__ import annotations

from collections.abc import Iterable

from ..backends import PAIRED
from ..registry import ControllerSpec
from . import controller_checks
from .backend_scenes import SCENES
from .controller_checks import CHECKS
from .scenes import BODIES, BackendFactory, Bench, ConformanceError, place_robots

__all__ = [
    "BODIES",
    "CONTROLLER_CHECKS",
    "SCENE_NAMES",
    "BackendFactory",
    "ConformanceError",
    "backend_factory",
    "check_backend",
    "check_controller",
    "place_robots",
]

ConformanceError.__module__ = __name__  # tracebacks show its public name

#: The backend scenes' names, in the order :func:`check_backend` runs them.
SCENE_NAMES = tuple(SCENES)
#: The controller checks' names, in the order :func:`check_controller` runs them.
CONTROLLER_CHECKS = tuple(CHECKS)


def backend_factory(name: str) -> BackendFactory:
    """The factory of a built-in backend: its class (``grid`` or ``continuous``)."""
    if name == "grid":
        from ..backends.grid import GridBackend

        return GridBackend
    if name == "continuous":
        from ..backends.continuous import ContinuousBackend

        return ContinuousBackend
    raise ValueError(f"no built-in backend {name!r}; one of {', '.join(BODIES)}")


def check_backend(
    factory: BackendFactory | str,
    *,
    body: str | None = None,
    scenes: Iterable[str] | None = None,
) -> None:
    """Run the conformance scenes on a backend; raise at the first broken rule.

    Args:
        factory: a built-in backend's name (``grid``, ``continuous``) or a callable
            ``factory(world, engine, n_robots, seed) -> Backend`` whose backends can be
            placed (:func:`place_robots`).
        body: which body of the contract's "Backends:" notes the backend has, ``grid`` or
            ``continuous``; the name's own when ``factory`` is a name.
        scenes: the scenes to run (names from :data:`SCENE_NAMES`); None runs them all.

    Raises:
        ConformanceError: a scene failed; the message names it and the contract's rule.
        ValueError: an unknown body or scene name.
    """
    if isinstance(factory, str):
        body = body or factory
        factory = backend_factory(factory)
    if body not in BODIES:
        raise ValueError(f"body must be one of {', '.join(BODIES)}, not {body!r}")
    names = SCENE_NAMES if scenes is None else tuple(scenes)
    unknown = sorted(set(names) - set(SCENES))
    if unknown:
        raise ValueError(f"no conformance scenes {unknown}; there are {', '.join(SCENES)}")
    for name in names:
        scene = SCENES[name]
        bench = Bench(factory, body, name, scene.contract)
        try:
            scene.run(bench)
        except ConformanceError:
            raise
        except Exception as e:
            e.add_note(f"in conformance scene {bench.scene!r} [{bench.variant}] ({body} body)")
            raise


def check_controller(
    spec: ControllerSpec | str,
    *,
    backends: Iterable[str] = PAIRED,
    checks: Iterable[str] | None = None,
) -> None:
    """Run the controller checks on a controller, on each backend; raise at the first failure.

    Args:
        spec: a registered controller's name, or a ``ControllerSpec`` (registered under its
            name for the duration of the checks if it is not).
        backends: the built-in backends to run its trials on. On one the spec does not
            declare (``ControllerSpec.backends``), each check asserts instead that a run
            there is refused with a ConfigError naming ``--backend``.
        checks: the checks to run (names from :data:`CONTROLLER_CHECKS`); None runs them all.
            ``parameters`` does not depend on the backend and runs once.

    Raises:
        ConformanceError: a check failed; the message names it, the controller and backend.
        ValueError: an unknown check name.
    """
    from .. import registry

    if isinstance(spec, str):
        spec = registry.get(spec)
    names = CONTROLLER_CHECKS if checks is None else tuple(checks)
    unknown = sorted(set(names) - set(CHECKS))
    if unknown:
        raise ValueError(f"no controller checks {unknown}; there are {', '.join(CHECKS)}")
    backends = tuple(backends)
    with controller_checks.registered(spec):
        for name in names:
            check = CHECKS[name]
            for backend in backends if check.per_backend else ("",):
                if backend and not spec.runs_on(backend):
                    controller_checks.check_refused(name, spec, backend)
                else:
                    check.run(spec, backend)
