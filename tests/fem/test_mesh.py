"""gmsh column meshes: named sides, volume, identical nodes on periodic faces, the cache."""

import numpy as np
import pytest

from fesed.fem.mesh import FACETS, column_mesh, column_mesh_file

SIZE = (4e-3, 4e-3, 6e-3)


@pytest.fixture(scope="module")
def mesh_dir(shared_tmp, comm):
    return str(shared_tmp("meshes"))


def test_column_mesh(comm, mesh_dir):
    import ufl
    from dolfinx import fem

    path = column_mesh_file(SIZE, 1e-3, (True, True, False), comm, directory=mesh_dir)
    mesh, cells, facets = column_mesh(comm, SIZE, 1e-3, path=path)
    tags = set().union(*comm.allgather(set(np.unique(facets.values).tolist())))
    assert tags == set(FACETS.values())
    volume = comm.allreduce(fem.assemble_scalar(fem.form(fem.Constant(mesh, 1.0) * ufl.dx(domain=mesh))))
    assert volume == pytest.approx(np.prod(SIZE), rel=1e-12)
    # periodic faces carry the same nodes, shifted by the period
    x = np.concatenate(comm.allgather(mesh.geometry.x))
    tol = 1e-9 * SIZE[0]
    for axis in (0, 1):
        lo = x[np.abs(x[:, axis]) < tol]
        hi = x[np.abs(x[:, axis] - SIZE[axis]) < tol]
        def key(p):
            return np.unique(np.round(np.delete(p, axis, axis=1) / tol).astype(np.int64), axis=0)

        np.testing.assert_array_equal(key(lo), key(hi))
    # the bottom is not periodic with the top in this column: nothing forces their nodes to agree
    assert len(x[np.abs(x[:, 2]) < tol]) > 0


def test_mesh_cache_is_reused(comm, mesh_dir):
    first = column_mesh_file(SIZE, 1e-3, (True, True, False), comm, directory=mesh_dir)
    stamp = comm.bcast(first.stat().st_mtime_ns if comm.Get_rank() == 0 else None)
    again = column_mesh_file(SIZE, 1e-3, (True, True, False), comm, directory=mesh_dir)
    assert again == first
    if comm.Get_rank() == 0:
        assert again.stat().st_mtime_ns == stamp
    other = column_mesh_file(SIZE, 1e-3, (True, False, False), comm, directory=mesh_dir)
    assert other != first


MAKE = ("import sys; from fesed.fem.mesh import make_column_msh\n"
        "from mpi4py import MPI\n"
        "if MPI.COMM_WORLD.Get_rank() == 0:\n"
        "    make_column_msh(sys.argv[1], (4e-3, 4e-3, 6e-3), 1e-3)\n")


def test_mesh_is_the_same_file_serially_under_mpirun_and_after_other_meshes(rank0_only, tmp_path):
    """gmsh writes the periodic node pairs in a hash map's order; fesed sorts them and fixes
    gmsh's threads and seed, so one key is one file whatever made it."""
    import subprocess

    from fesed.fem.mesh import make_column_msh
    from tests.test_cli import PY, clean_env

    make_column_msh(tmp_path / "other.msh", SIZE, 7e-4)                  # an earlier mesh in this process
    make_column_msh(tmp_path / "here.msh", SIZE, 1e-3)
    runs = {"serial": [PY, "-c", MAKE, tmp_path / "serial.msh"],
            "mpirun": ["mpirun", "-n", "2", PY, "-c", MAKE, tmp_path / "mpirun.msh"]}
    for name, cmd in runs.items():
        p = subprocess.run([str(c) for c in cmd], env=clean_env(), capture_output=True, text=True, timeout=120)
        assert p.returncode == 0, p.stderr
    here = (tmp_path / "here.msh").read_bytes()
    assert (tmp_path / "serial.msh").read_bytes() == here
    assert (tmp_path / "mpirun.msh").read_bytes() == here


def test_cache_remakes_a_file_that_does_not_match_its_key(comm, mesh_dir):
    import json

    path = column_mesh_file(SIZE, 1e-3, (True, True, False), comm, directory=mesh_dir)
    good = path.read_bytes() if comm.Get_rank() == 0 else None
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta["settings"]["cell_size"] == 1e-3 and len(meta["sha256"]) == 64
    comm.Barrier()
    if comm.Get_rank() == 0:                            # another mesh under this key's name
        path.write_bytes(good.replace(b"$EndNodes", b"$EndNodes\n", 1))
    comm.Barrier()
    again = column_mesh_file(SIZE, 1e-3, (True, True, False), comm, directory=mesh_dir)
    if comm.Get_rank() == 0:
        assert again.read_bytes() == good


def test_structured_mesh_is_the_tensor_grid_split_into_equal_tetrahedra(comm, mesh_dir):
    """round(L/h) layers per edge (two stacked boxes here, cut at an interior plane): the nodes
    are the tensor grid and nothing else, every box holds six tetrahedra of equal volume. A mesh
    fixed by the geometry alone is the same from every gmsh version (4.8 and 4.13 here)."""
    import ufl
    from dolfinx import fem

    from fesed.fem.compat import scalar_space

    h, cut = 1e-3, 2.5e-3
    path = column_mesh_file(SIZE, h, (True, True, False), comm, directory=mesh_dir, planes_z=(cut,), kind="structured")
    mesh, _, facets = column_mesh(comm, SIZE, h, path=path)
    zs = np.concatenate([np.linspace(0, cut, 4)[:-1], np.linspace(cut, SIZE[2], 5)])   # 3 + 4 layers
    grid = np.stack(np.meshgrid(np.linspace(0, SIZE[0], 5), np.linspace(0, SIZE[1], 5), zs, indexing="ij"), -1)
    x = np.concatenate(comm.allgather(mesh.geometry.x))
    key = lambda p: np.unique(np.round(np.asarray(p).reshape(-1, 3) / 1e-9).astype(np.int64), axis=0)  # noqa: E731
    np.testing.assert_array_equal(key(x), key(grid))
    cells = mesh.topology.index_map(3).size_global
    assert cells == 6 * 4 * 4 * (3 + 4)
    w = ufl.TestFunction(scalar_space(mesh, 0, "DG"))
    vol = fem.assemble_vector(fem.form(w * ufl.dx)).array[: mesh.topology.index_map(3).size_local]
    layer_volumes = {round(v / (SIZE[0] / 4 * SIZE[1] / 4 / 6), 12) for v in vol}
    assert layer_volumes <= {round(cut / 3, 12), round((SIZE[2] - cut) / 4, 12)}
