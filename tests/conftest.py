"""Shared fixtures. The suite runs on every rank of ``mpirun -n 2`` (scripts/test.sh)."""

import gc
import pathlib

import pytest
from petsc4py import PETSc  # noqa: F401  (PetscInitialize is collective: every rank, before any rank-0-only test)

REPO = pathlib.Path(__file__).resolve().parents[1]
CASES = REPO / "cases"


@pytest.fixture(scope="session")
def comm():
    from mpi4py import MPI

    return MPI.COMM_WORLD


@pytest.fixture(autouse=True)
def _collect_and_barrier():
    """Destructors may be collective (PETSc objects): collect, then meet, after each test."""
    yield
    gc.collect()
    from mpi4py import MPI

    MPI.COMM_WORLD.Barrier()


@pytest.fixture
def rank_tmp(tmp_path, comm):
    """A temporary folder private to this rank."""
    p = tmp_path / f"rank{comm.Get_rank()}"
    p.mkdir()
    return p


@pytest.fixture(scope="session")
def shared_tmp(tmp_path_factory, comm):
    """``shared_tmp(name)``: a new folder made on rank 0 whose path every rank gets (a run's
    results folder, written by rank 0 and read by all)."""

    def make(name="run"):
        path = str(tmp_path_factory.mktemp(name)) if comm.Get_rank() == 0 else None
        return pathlib.Path(comm.bcast(path, root=0))

    return make


@pytest.fixture
def rank0_only(comm):
    """Nested runs start processes of their own (usually 2 ranks): do them once, on rank 0.
    The other ranks wait for rank 0 asleep rather than spinning in an MPI call, which would
    take a core from the nested ranks."""
    if comm.Get_rank() != 0:
        _sleep_until_every_rank_arrives(comm)
        pytest.skip("nested command-line runs happen on rank 0 only")
    try:
        yield
    finally:
        _sleep_until_every_rank_arrives(comm)


def _sleep_until_every_rank_arrives(comm):
    import time

    request = comm.Ibarrier()
    while not request.Test():
        time.sleep(0.01)


def pytest_configure(config):
    config.addinivalue_line("markers", "two_ranks: needs at least 2 MPI ranks (skipped on 1)")


def pytest_collection_modifyitems(config, items):
    from mpi4py import MPI

    if MPI.COMM_WORLD.Get_size() >= 2:
        return
    skip = pytest.mark.skip(reason="needs 2 MPI ranks (run under scripts/test.sh)")
    for item in items:
        if "two_ranks" in item.keywords:
            item.add_marker(skip)
