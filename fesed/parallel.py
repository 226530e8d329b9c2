"""MPI helpers: the only place (besides particle migration) that talks to mpi4py.

Rule followed throughout fesed: every rank reaches every collective. Input is validated on
every rank and the verdict is agreed *before* any other collective, so a bad case makes all
ranks stop with the same message instead of leaving one waiting.
"""

from fesed.config import CaseError, load_case, parse_overrides


def world():
    """``MPI.COMM_WORLD`` (importing mpi4py initialises MPI)."""
    from mpi4py import MPI

    return MPI.COMM_WORLD


def all_verdicts(fn, comm=None):
    """``fn()`` on every rank; if it raises :class:`CaseError` on any rank, every rank raises
    the first rank's error (one ``allgather`` makes the verdict collective)."""
    comm = comm or world()
    result, message = None, None
    try:
        result = fn()
    except CaseError as err:
        message = str(err)
    messages = comm.allgather(message)
    first = next((m for m in messages if m is not None), None)
    if first is not None:
        raise CaseError.from_message(first)
    return result


def load_case_collective(path, set_pairs=(), comm=None, one_way=False):
    """Load and validate a case on every rank; all ranks raise the same :class:`CaseError`.

    Each rank reads the file itself (pure, deterministic); one ``allgather`` then makes the
    verdict collective, so a failure seen by any rank (e.g. a file visible to one node
    only) stops every rank.
    """
    return all_verdicts(lambda: load_case(path, parse_overrides(set_pairs), one_way=one_way), comm)


def all_agree(flag, comm=None):
    """True on every rank when ``flag`` is true on every rank (a collective verdict)."""
    comm = comm or world()
    from mpi4py import MPI

    return bool(comm.allreduce(1 if flag else 0, op=MPI.MIN))
