"""The cell-volume porosity (fesed.coupling.cells, fesed.coupling.clipping): exact tetrahedron-box
overlaps against inclusion-exclusion, overlaps that tile, the lattice grid, and the exchange on a
DG0 mesh: brute-force cell counts, conservation, momentum balance, 2 ranks against 1; the DG0
fluid with jumps in eps: hydrostatics and the fluid displaced by a moving porous slab."""

from math import comb

import numpy as np
import pytest
from mpi4py import MPI

from fesed.coupling import clipping
from fesed.coupling.cells import CellGrid, lattice_grid, uniform_grid
from fesed.coupling.mesh import MeshCoupling
from fesed.fem.compat import evaluate, integrals
from fesed.fem.mesh import column_mesh_file
from fesed.fem.vans import FluidTerms, VANSSolver

from tests.coupling.test_mesh_coupling import (assert_balanced, assert_conserved, assert_exact_read_back,
                                                assert_same_exchange, measure, share)

BOX = (4e-3, 4e-3, 6e-3)
PERIODIC = (True, True, False)
PLANES = (2e-3, 4e-3)
D = 1e-4
RHO, MU = 1000.0, 8.9e-4


@pytest.fixture(scope="module")
def mesh_dir(shared_tmp):
    return str(shared_tmp("cell_meshes"))


def scratch():
    return np.empty((clipping.MAX_PIECES, 4, 3)), np.empty((clipping.MAX_PIECES, 4, 3))


@pytest.mark.parametrize("a", [0.2, 0.3, 0.45, 0.5, 0.7, 0.9, 1.0, 1.7])
def test_corner_tetrahedron_in_a_cube_equals_inclusion_exclusion(a):
    """|{x, y, z >= 0, x + y + z <= 1} cap [0, a]^3| = sum_k (-1)^k C(3, k) max(0, 1 - k a)^3 / 6:
    every clipping case (1, 2 and 3 vertices kept) is met along the way."""
    tet = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    exact = sum((-1) ** k * comb(3, k) * max(0.0, 1 - k * a) ** 3 for k in range(4)) / 6
    got = clipping.tet_box_volume(tet, np.zeros(3), np.full(3, a), *scratch())
    assert got == pytest.approx(exact, rel=1e-13, abs=1e-16)


def test_overlaps_of_random_tetrahedra_add_up_to_their_volumes():
    rng = np.random.default_rng(1)
    tets = rng.random((300, 4, 3))
    planes = (np.sort(np.r_[0, rng.random(6), 1]), np.linspace(0, 1, 4), np.linspace(0, 1, 9))
    start, cells, vol = clipping.grid_overlaps(tets, *planes)
    exact = np.abs(np.linalg.det(tets[:, 1:] - tets[:, :1])) / 6
    assert np.abs(np.add.reduceat(vol, start[:-1]) - exact).max() <= 1e-14 * exact.max()
    assert cells.max() < 7 * 3 * 8 and np.all(vol > 0)


def test_volume_below_a_plane_equals_clipping_also_with_coincident_heights():
    """The closed form of |T cap {z <= c}| against clipping by the box below c, on random
    tetrahedra whose heights are snapped to a coarse grid half of the time (equal heights: the
    faces in grid planes of a structured mesh), at random c and at the vertex heights."""
    rng = np.random.default_rng(7)
    low, high = np.full(3, -1.0), np.full(3, 2.0)
    for n in range(400):
        tet = rng.random((4, 3))
        if n % 2:
            tet[:, 2] = np.round(tet[:, 2] * 3) / 3
        for c in (*rng.uniform(-0.1, 1.1, 4), *tet[:, 2]):
            high[2] = c
            exact = clipping.tet_box_volume(tet, low, high, *scratch()) if c > low[2] else 0.0
            assert clipping._volume_below(tet, c) == pytest.approx(exact, rel=1e-12, abs=1e-15)


def test_each_overlap_equals_clipping_by_the_cell_itself():
    """grid_overlaps pair by pair against tet_box_volume of the same cell: the Kuhn tetrahedra of
    a 2 x 2 x 3 block grid on a grid finer than them (each spans dozens of cells), whose planes
    include the blocks' faces, and every cell a tetrahedron meets with volume is listed."""
    perms = ((0, 1, 2), (0, 2, 1), (1, 0, 2), (1, 2, 0), (2, 0, 1), (2, 1, 0))
    tets = []
    for corner in np.ndindex(2, 2, 3):
        for p in perms:
            v = [np.array(corner, float)]
            for axis in p:
                v.append(v[-1] + np.eye(3)[axis])
            tets.append(v)
    tets = np.array(tets) * 0.5
    planes = (np.linspace(0, 1, 9), np.r_[0, np.sort(np.random.default_rng(2).random(5)), 1], np.linspace(0, 1.5, 7))
    start, cells, vol = clipping.grid_overlaps(tets, *planes)
    ny, nz = len(planes[1]) - 1, len(planes[2]) - 1
    for t in range(len(tets)):
        got = dict(zip(cells[start[t]:start[t + 1]], vol[start[t]:start[t + 1]]))
        for i, j, k in np.ndindex(len(planes[0]) - 1, ny, nz):
            lo = np.array([planes[0][i], planes[1][j], planes[2][k]])
            hi = np.array([planes[0][i + 1], planes[1][j + 1], planes[2][k + 1]])
            exact = clipping.tet_box_volume(tets[t], lo, hi, *scratch())
            assert got.get((i * ny + j) * nz + k, 0.0) == pytest.approx(exact, abs=1e-14 * np.prod(hi - lo))


def test_lattice_grid_puts_each_lattice_point_alone_at_a_cell_centre():
    s = np.array([0.4e-3, 0.5e-3, 0.3e-3])
    first = np.array([0.2e-3, 0.25e-3, 1.15e-3])           # lattice tiles x, y; starts inside in z
    grid = lattice_grid(first, s, BOX, PERIODIC)
    assert grid.shape[:2] == (10, 8) and grid.merged == (False, False, False)
    pts = np.stack(np.meshgrid(*[first[k] + s[k] * np.arange(n) for k, n in enumerate((10, 8, 5))],
                               indexing="ij"), -1).reshape(-1, 3)
    assert len(np.unique(grid.cell_of(pts))) == len(pts)
    assert np.isclose(grid.planes[2], 1.0e-3).any() and np.isclose(grid.planes[2], 2.5e-3).any()
    shifted = lattice_grid(first + [0.1e-3, 0, 0], s, BOX, PERIODIC)     # offset: the end parts are one cell
    assert shifted.merged[0] and shifted.shape[0] == 10
    assert shifted.cell_of([[0.05e-3, 1e-3, 1e-3]]) == shifted.cell_of([[3.95e-3, 1e-3, 1e-3]])


def dg0_fluid(comm, directory, h=1e-3, terms=None, box=BOX, **kw):
    from fesed.fem.compat import read_gmsh

    path = column_mesh_file(box, h, PERIODIC, MPI.COMM_WORLD, directory=directory, planes_z=PLANES)
    mesh, _, facets = read_gmsh(path, comm)
    terms = terms or FluidTerms(density=RHO, viscosity=MU, porosity=True, exchange=True)
    return VANSSolver(mesh, facets, box, terms, solver="mumps", options_prefix="cells_test_",
                      coupling_space="DG0", **kw)


def particles(n=400, seed=5):
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, 1, (n, 3)) * BOX
    x[:10, 0] = rng.uniform(0, 1e-6, 10)                           # on the periodic faces
    x[10:20, 2] = rng.uniform(0, 1e-6, 10)                         # on the bottom wall
    v = rng.normal(0, 1e-3, (n, 3))
    gamma = 3 * np.pi * MU * D * rng.uniform(0.5, 2.0, n)
    return x, v, gamma, np.full(n, np.pi / 6 * D**3)


#: cells whose faces are the mesh's planes and the walls (layers spanning the cross-section):
#: every mesh cell lies inside one
GRID = CellGrid((np.array([0.0, BOX[0]]), np.array([0.0, BOX[1]]), np.array([0.0, *PLANES, BOX[2]])))


def exchange(comm, directory):
    fluid = dg0_fluid(comm, directory)
    c = MeshCoupling(fluid, BOX, PERIODIC, porosity_floor=0.05, grid=GRID)
    x, v, gamma, vol = particles()
    out = measure(fluid, c, x, v, gamma, vol)
    # brute force: the porosity of each grid cell from its count, at the mesh cells' centroids
    cell = GRID.cell_of(x)
    sizes = [np.diff(p) for p in GRID.planes]
    volume = np.einsum("i,j,k->ijk", *sizes).ravel()
    expected = 1.0 - np.bincount(cell, weights=vol, minlength=volume.size) / volume
    centroids = fluid.eps.function_space.tabulate_dof_coordinates()[: c.n_owned]
    out["eps_error"] = comm.allreduce(float(np.abs(fluid.eps.x.array[: c.n_owned]
                                                   - expected[GRID.cell_of(centroids)]).max(initial=0.0)), op=MPI.MAX)
    out["eps_bar_error"] = float(np.abs(out["eps_bar"] - expected[cell]).max())
    fluid.destroy()
    return out


@pytest.fixture(scope="module")
def world(comm, mesh_dir):
    return exchange(comm, mesh_dir)


def test_cell_porosity_is_the_count_over_the_cell_volume(world):
    assert world["eps_error"] <= 1e-12 and world["eps_bar_error"] <= 1e-12


def test_cell_deposit_conserves_and_balances(world):
    assert_conserved(world)
    assert_balanced(world)
    assert_exact_read_back(world)


def test_cell_exchange_two_ranks_equal_one_rank(comm, mesh_dir, world):
    if comm.Get_size() == 1:
        pytest.skip("needs 2 ranks")
    assert_same_exchange(world, exchange(MPI.COMM_SELF, mesh_dir))


def test_unaligned_grid_conserves_solid_volume(comm, mesh_dir):
    """Cells that cut mesh cells: the overlaps share each count among the mesh cells it covers."""
    fluid = dg0_fluid(comm, mesh_dir)
    c = MeshCoupling(fluid, BOX, PERIODIC, grid=uniform_grid(BOX, 0.7e-3))
    x, v, gamma, vol = particles(seed=8)
    mine = share(comm, len(x))
    c.locate(x[mine])
    c.project(vol[mine], gamma[mine], v[mine])
    assert abs(integrals(comm, [1.0 - fluid.eps])[0] - vol.sum()) <= 1e-10 * vol.sum()
    assert comm.allreduce(float(np.abs(c.cells.tet_coverage - 1).max(initial=0.0)), op=MPI.MAX) <= 1e-12
    fluid.destroy()


def slab_porosity(X, eps=0.6):
    return np.where((X[2] > PLANES[0]) & (X[2] < PLANES[1]), eps, 1.0)


def test_hydrostatics_with_a_porosity_jump(comm, mesh_dir):
    """eps = 0.6 in a slab and 1 around it, one value per cell: u = 0 and grad p = rho g still
    (eps grad p = eps rho g cell by cell)."""
    fluid = dg0_fluid(comm, mesh_dir, terms=FluidTerms(density=RHO, viscosity=MU, porosity=True),
                      gravity=(0.0, 0.0, -9.81))
    fluid.eps.interpolate(slab_porosity)
    fluid.solve()
    assert comm.allreduce(np.abs(fluid.u.x.array).max(initial=0.0), op=MPI.MAX) <= 1e-10
    p = evaluate(fluid.p, np.array([[1e-3, 2e-3, 1e-3], [1e-3, 2e-3, 5e-3]]), comm)[:, 0]
    assert (p[0] - p[1]) / 4e-3 == pytest.approx(RHO * 9.81, rel=1e-8)
    fluid.destroy()


def test_a_moving_slab_displaces_the_fluid_through_its_flux(comm, mesh_dir):
    """A porous slab (eps = 0.6, 2 mm thick) moving down at V inside its cells: eps constant in
    time, the source is div J with J = (1 - eps) V. Continuity: eps w + (1 - eps) V = 0, so the
    fluid rises through the slab at w = -(1 - eps) V / eps and is at rest outside it (a closed
    periodic column: the flow is 1-D, so a 1 x 1 mm cross-section shows it). The P2 velocity
    cannot jump at the slab's faces (it overshoots by about 20 % there); over the slab's middle
    half (0.75-1.25 mm from them) the error is at most 0.4 % of the jump at h = 0.5 and 0.25 mm,
    0.03 % at 0.125 mm (measured); at its centre, 0.4 % and 0.03 % at h = 0.5 and 0.25 mm."""
    eps, V = 0.6, -1e-3
    terms = FluidTerms(density=RHO, viscosity=MU, inertia=True, porosity=True, porosity_source=True,
                       porosity_flux=True)
    fluid = dg0_fluid(comm, mesh_dir, h=2.5e-4, terms=terms, box=(1e-3, 1e-3, BOX[2]))
    fluid.eps.interpolate(slab_porosity)
    fluid.start_porosity()
    fluid.solid_flux.interpolate(lambda X: np.vstack([0 * X[0], 0 * X[0], (1.0 - slab_porosity(X)) * V]))
    fluid.step(1e-2)
    pts = np.array([[x, y, z] for z in (3e-3, 1e-3, 5e-3) for x, y in ((0.31e-3, 0.47e-3), (0.8e-3, 0.15e-3))])
    w = evaluate(fluid.u, pts, comm)[:, 2]
    jump = -(1 - eps) * V / eps
    assert np.abs(w[:2] - jump).max() <= 0.01 * jump
    assert np.abs(w[2:]).max() <= 0.01 * jump
    assert fluid.continuity_residual()[1] <= 1e-6
    fluid.destroy()
