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
