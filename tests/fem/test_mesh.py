"""gmsh column meshes: named sides, volume, identical nodes on periodic faces, the cache."""

import numpy as np
import pytest

from fesed.fem.mesh import FACETS, column_mesh, column_mesh_file

SIZE = (4e-3, 4e-3, 6e-3)


@pytest.fixture(scope="module")
def mesh_dir(tmp_path_factory, comm):
    return comm.bcast(str(tmp_path_factory.mktemp("meshes")) if comm.Get_rank() == 0 else None)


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
        key = lambda p: np.unique(np.round(np.delete(p, axis, axis=1) / tol).astype(np.int64), axis=0)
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
