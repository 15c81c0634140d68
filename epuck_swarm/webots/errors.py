"""What goes wrong in a Webots run: a script's misuse of the API, its faults, its stalls."""

from __future__ import annotations


class WebotsError(RuntimeError):
    """A script used the emulated API wrongly (a bad step, an empty receiver queue).

    Raised inside the script, which may catch it; uncaught, it is a fault of its robot.
    """


class WebotsFault(Exception):
    """A script's fault ended the run (``webots.strict``): one line, exit code 1.

    Args:
        line: the fault's one line (robot, script line, exception).
    """

    def __init__(self, line: str):
        self.line = line
        super().__init__(line)


class ScriptStalled(BaseException):
    """Raised inside a script that ran ``webots.stall_seconds`` of wall time without a step.

    A BaseException, like KeyboardInterrupt, so that a script's ``except Exception`` does not
    swallow it.
    """


class ScriptEnded(BaseException):
    """Ends a script that goes on calling ``step`` after the run is over.

    ``step`` returns -1 once the run is over (Webots kills a controller a second later); a
    script that steps :data:`~epuck_swarm.webots.robot.STEPS_AFTER_END` more times is ended
    at once. A BaseException, so that ``except Exception`` does not swallow it.
    """
