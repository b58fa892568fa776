"""How a run ends, and the exit code every ``fleet`` command gives for it.

=====  =====================================================================================
code   meaning
=====  =====================================================================================
0      done (the run finished, the check passed, the file was written)
1      the run failed or was stopped before its end (a fault with ``on_fault: stop``, a stop
       request, a process that died, a broken recording)
2      bad input or usage (a scenario error, a bad argument, a missing file); nothing ran
4      the run diverged (:mod:`fleet.sim.guard`): recorded up to the last finite tick
130    interrupted (Ctrl-C or SIGTERM)
=====  =====================================================================================
"""

from __future__ import annotations

__all__ = ["EXIT_DIVERGED", "EXIT_FAILED", "EXIT_INTERRUPTED", "EXIT_OK", "EXIT_USAGE",
           "LaunchError", "exit_code"]

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_DIVERGED = 4
EXIT_INTERRUPTED = 130

_BY_OUTCOME = {"finished": EXIT_OK, "stopped": EXIT_FAILED, "error": EXIT_FAILED,
               "diverged": EXIT_DIVERGED, "interrupted": EXIT_INTERRUPTED}


def exit_code(outcome: str) -> int:
    """The exit code of a run that ended with ``outcome`` (:class:`fleet.sim.loop.WorldLoop`'s,
    or ``error``)."""
    return _BY_OUTCOME.get(outcome, EXIT_FAILED)


class LaunchError(ValueError):
    """A run that cannot start as asked: what it was given contradicts the scenario (robots
    left to ``--external`` that it does not have, or that its time mode or its grouped
    controllers cannot leave out). Raised before any process starts; ``fleet run`` says it and
    exits with ``EXIT_USAGE``."""
