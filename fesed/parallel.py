"""MPI helpers: the only place (besides particle migration) that talks to mpi4py.

Rule followed throughout fesed: every rank reaches every collective. Input is validated on
every rank and the verdict is agreed *before* any other collective, so a bad case makes all
ranks stop with the same message instead of leaving one waiting.
"""

import math

import numpy as np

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


def exact_sums(comm, columns, count):
    """Sums over every rank of each array in ``columns`` that do not depend on how the values
    are split among ranks: each value is rounded to an integer multiple of a power of two set
    by the largest magnitude of its column on any rank, small enough that ``count`` values (at
    least as many as a column holds on all ranks together) add up within 2^62, and the integers
    are added exactly in int64. The error of a sum is at most ``count`` half-steps, about
    ``count``^2 2^-63 of the column's largest value. Collective (two ``Allreduce``)."""
    from mpi4py import MPI

    top = np.array([float(np.abs(c).max()) if len(c) else 0.0 for c in columns])
    if comm.Get_size() > 1:
        comm.Allreduce(MPI.IN_PLACE, top, op=MPI.MAX)
    room = 62 - math.ceil(math.log2(max(count, 1)))          # bits each scaled value may use
    shifts = [room - math.frexp(t)[1] if t > 0.0 else 0 for t in top]
    ints = np.array([int(np.rint(np.ldexp(np.asarray(c, float), s)).astype(np.int64).sum()) if len(c) else 0
                     for c, s in zip(columns, shifts)], np.int64)
    if comm.Get_size() > 1:
        comm.Allreduce(MPI.IN_PLACE, ints, op=MPI.SUM)
    return [math.ldexp(float(i), -s) for i, s in zip(ints, shifts)]
