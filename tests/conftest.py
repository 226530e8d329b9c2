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


#: Small runs that compile the package's kernels, split between ranks 0 and 1 (see jit_warm_up) so
#: that each rank's share takes about as long into empty caches (side by side: 24.5-27.5 / 19.0-21.8 s).
WARM_UP = {
    0: [("sps_air_two_way.toml", (), 1),                                # SPH-DEM: the SPH kernels
        ("cpb_060.toml", ("domain.size=[1e-3, 1e-3, 6e-3]", "particles.arrangement.center=[5e-4, 5e-4, 3e-3]",
                          "particles.arrangement.extent=[1e-3, 1e-3, 4e-3]", "numerics.cell_size=5e-4"), 1)],  # cell volumes
    1: [("sps_water.toml", ("numerics.cell_size=1e-3", "numerics.kernel_width=2e-3"), 1),  # VANS forms, kernel deposit
        ("pour_bed.toml", ("particles.arrangement.count=50",), 2)],   # DEM contacts
}


@pytest.fixture(scope="session", autouse=True)
def jit_warm_up(comm):
    """Compile the kernels once, half on each rank, before the tests.

    On a fresh cache every rank compiles each Numba kernel itself, and dolfinx compiles each
    form on rank 0 while the others wait: the JIT of a 2-rank test run is mostly serial or
    duplicated. Here rank 0 runs the SPH-DEM and cell-volume scenes and rank 1 the kernel DEM-CFD
    and contact ones, each on its own (COMM_SELF), into the shared caches; the tests then load
    what they compiled.
    Nothing is tested here; the runs write to throw-away folders."""
    import tempfile

    from mpi4py import MPI

    if comm.Get_size() > 1 and comm.Get_rank() in WARM_UP:
        from fesed.parallel import load_case_collective
        from fesed.runs.case import run_case

        with tempfile.TemporaryDirectory() as out:
            for k, (name, sets, steps) in enumerate(WARM_UP[comm.Get_rank()]):
                case = load_case_collective(CASES / name, (*sets, "output.xdmf=false", "output.progress_interval=0"),
                                            MPI.COMM_SELF)
                run_case(case, MPI.COMM_SELF, out=f"{out}/{k}", max_steps=steps, log=lambda *a, **kw: None)
    if comm.Get_size() > 1:
        _sleep_until_every_rank_arrives(comm)
    yield


@pytest.fixture(autouse=True)
def _collect_and_barrier():
    """Destructors may be collective (PETSc objects): collect, then meet, after each test.

    What survives a test is then frozen (gc.freeze): a full collection walks every live object,
    and the heap of compiled kernels and forms made that cost about 0.2 s per test (a fifth of
    the run); the next collection walks only what later tests create."""
    yield
    gc.collect()
    gc.freeze()
    from mpi4py import MPI

    MPI.COMM_WORLD.Barrier()


@pytest.fixture(scope="session")
def one_way_run(tmp_path_factory, comm):
    """``fesed run cases/sps_water.toml --one-way --max-steps 25`` (serial), made once for the
    tests that read it: (CompletedProcess, results folder) on rank 0, None on the others."""
    if comm.Get_rank() != 0:
        return None
    from tests.test_cli import fesed

    out = tmp_path_factory.mktemp("one_way") / "out"
    return fesed("run", CASES / "sps_water.toml", "--one-way", "--out", out, "--max-steps", 25), out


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


def particle_file_case(path):
    """True for a case that starts from another run's particles file (arrangement type "file")."""
    import tomllib

    arr = tomllib.loads(pathlib.Path(path).read_text()).get("particles", {}).get("arrangement", {})
    return isinstance(arr, dict) and arr.get("type") == "file"


@pytest.fixture(scope="session")
def stand_in_bed(shared_tmp, comm):
    """A particles file for the cases that start from another run's end state (the frozen
    poured bed): a lattice of porosity 0.45 on the bottom of a 1 x 1 mm column, written on rank
    0 with the columns a run's particles_final.csv has."""
    import csv

    from fesed.config.schema import Block
    from fesed.dem.arrangements import lattice_block

    path = shared_tmp("stand_in_bed") / "particles_final.csv"
    if comm.Get_rank() == 0:
        block = Block(porosity=0.45, center=(5e-4, 5e-4, 6.5e-4), extent=(1e-3, 1e-3, 1.2e-3), fixed=True)
        pos, _ = lattice_block(block, 1e-4, (1e-3, 1e-3, 3e-3), (True, True, False))
        with open(path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["id", "x [m]", "y [m]", "z [m]", "vx [m/s]", "vy [m/s]", "vz [m/s]", "diameter [m]"])
            for i, x in enumerate(pos):
                w.writerow([i, *map(repr, map(float, x)), 0.0, 0.0, 0.0, 1e-4])
    comm.Barrier()
    return path
