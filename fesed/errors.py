"""Errors a run can end with that the user can act on.

A :class:`RunError` is raised on every rank at once (its cause is agreed by a collective
first), so the command line prints its message once and every rank exits with
:data:`EXIT_RUN_FAILED`; the results written so far stay on disk. Anything else raised on
one rank only ends every rank through ``MPI_Abort`` (fesed/cli.py).
"""

#: Exit status of a case refused before it runs (bad input, the advisor's refusal).
EXIT_BAD_INPUT = 2
#: Exit status of a run stopped by a :class:`RunError`.
EXIT_RUN_FAILED = 3
#: Exit status of an unexpected error (on any rank).
EXIT_INTERNAL = 4


class RunError(RuntimeError):
    """A run stopped for a reason the case can change; raised on every rank alike."""


class ParticleLost(RunError):
    """A particle left the box through a side that is neither periodic nor a wall."""


class SolverDiverged(RunError):
    """A linear or nonlinear fluid solve did not converge."""
