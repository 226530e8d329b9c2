"""Every dolfinx call whose spelling changed after 0.5.2, in one place.

Porting fesed to a newer Debian's dolfinx should touch this file only (see
docs/platform.md: ``io.gmshio`` became ``io.gmsh`` in 0.10, ``BoundingBoxTree`` became
``bb_tree``, ``FunctionSpace`` became ``functionspace``, ...).
"""

import numpy as np


def read_gmsh(path, comm, gdim=3):
    """(mesh, cell_tags, facet_tags) from a ``.msh`` file read on rank 0 and distributed.

    ``gmshio.read_from_msh`` of dolfinx 0.5.2 is broken (it returns an undefined name), so
    the file is opened into the gmsh model on rank 0 and converted with ``model_to_mesh``.
    The cells are distributed by :func:`slab_partitioner` instead of the default SCOTCH
    partitioner, which is not deterministic here (measured: the same mesh on 2 ranks splits
    279/288, 283/284, 285/282 cells in three calls), so that a restarted run gets the
    partition, and therefore the arithmetic, of the run it continues.
    """
    import gmsh
    from dolfinx import mesh as dmesh
    from dolfinx.io import gmshio

    gmsh.initialize()
    gmsh.option.setNumber("General.Terminal", 0)
    if comm.Get_rank() == 0:
        gmsh.open(str(path))
    default = gmshio.create_mesh

    def create_mesh(comm_, cells, x, domain, ghost_mode=dmesh.GhostMode.shared_facet, partitioner=None):
        part = _cpp_mesh().create_cell_partitioner(slab_partitioner(cells, x, comm_))
        return default(comm_, cells, x, domain, ghost_mode, part)

    gmshio.create_mesh = create_mesh            # model_to_mesh of 0.5.2 takes no partitioner
    try:
        return gmshio.model_to_mesh(gmsh.model, comm, 0, gdim=gdim)
    finally:
        gmshio.create_mesh = default
        gmsh.finalize()


def _cpp_mesh():
    import dolfinx.cpp.mesh

    return dolfinx.cpp.mesh


def slab_partitioner(cells, x, comm):
    """A graph partitioner (dolfinx 0.5 signature) that gives cell i to the rank of its
    centroid's slab along the mesh's longest side a (z in the seed's column; the last of equal
    sides), ``floor(P (x_c - x_min) / (x_max - x_min))`` along a, and ghosts it on the ranks of
    its facet neighbours. Deterministic. Needs every cell on one rank (as read from gmsh).

    Slabs across the longest side have the smallest interface a slab cut can have, and across
    z they do not cut the periodic x and y faces apart: a cut along x (the DEM's split) also
    made the periodic constraint couple the two ranks at x = 0 and x = Lx, and at 135k dofs it
    gave a 2-rank speed-up of 1.20 against 1.55 for the cut along z, measured back to back.
    The coupling does not depend on the fluid's partition (it gathers the particles)."""
    import dolfinx.cpp.graph

    cells = np.asarray(cells)
    x = np.asarray(x)
    lows = [comm.allreduce(float(x[:, k].min(initial=np.inf)), op=_min()) for k in range(3)]
    highs = [comm.allreduce(float(x[:, k].max(initial=-np.inf)), op=_max()) for k in range(3)]
    sides = np.subtract(highs, lows)
    axis = int(np.flatnonzero(sides >= sides.max() * (1 - 1e-9))[-1])
    centroid = x[cells, axis].mean(axis=1) if len(cells) else np.zeros(0)
    lo, hi = lows[axis], highs[axis]

    def partition(comm_, nparts, graph, ghosting):
        n = graph.num_nodes
        if n and n != len(cells):
            raise RuntimeError("slab_partitioner: the graph is not the cells it was made for")
        owner = np.clip(np.floor(nparts * (centroid - lo) / (hi - lo)), 0, nparts - 1).astype(np.int32)
        if not ghosting or nparts == 1:
            return dolfinx.cpp.graph.AdjacencyList_int32(owner.reshape(-1, 1))
        offsets, links = np.asarray(graph.offsets), np.asarray(graph.array)
        data, offs = [], [0]
        for i in range(n):
            ghosts = set(owner[links[offsets[i]:offsets[i + 1]]].tolist()) - {int(owner[i])}
            data += [int(owner[i]), *sorted(ghosts)]
            offs.append(len(data))
        return dolfinx.cpp.graph.AdjacencyList_int32(np.asarray(data, np.int32), np.asarray(offs, np.int32))

    return partition


def _min():
    from mpi4py import MPI

    return MPI.MIN


def _max():
    from mpi4py import MPI

    return MPI.MAX


def taylor_hood_space(mesh):
    """The Taylor-Hood (P2 velocity, P1 pressure) mixed space on ``mesh``."""
    import ufl
    from dolfinx import fem

    cell = mesh.ufl_cell()
    element = ufl.MixedElement([ufl.VectorElement("Lagrange", cell, 2), ufl.FiniteElement("Lagrange", cell, 1)])
    return fem.FunctionSpace(mesh, element)


def petsc_vector(function):
    """The PETSc vector behind a Function (``u.x.petsc_vec`` in newer dolfinx)."""
    return function.vector


def evaluate(function, points, comm, tolerance=1e-10):
    """Values of ``function`` at ``points`` (n, 3), the same on every rank (collective).

    Each point is evaluated by the lowest rank owning a cell that contains it (points on
    cell boundaries are found by several ranks). ``compute_colliding_cells`` misses some
    points lying exactly on mesh vertices or a round-off outside the boundary
    (docs/platform.md), so a point no rank finds goes to the closest owned cell of any rank,
    if that cell is within ``tolerance`` times the mesh extent; beyond that it is NaN.
    """
    import numpy as np
    from dolfinx import geometry
    from mpi4py import MPI

    mesh = function.function_space.mesh
    tdim = mesh.topology.dim
    points = np.ascontiguousarray(points, dtype=float).reshape(-1, 3)
    n_owned = mesh.topology.index_map(tdim).size_local
    owned = np.arange(n_owned, dtype=np.int32)
    tree = geometry.BoundingBoxTree(mesh, tdim, owned)
    cells = geometry.compute_colliding_cells(mesh, geometry.compute_collisions(tree, points), points)
    width = int(np.prod(function.ufl_shape)) if function.ufl_shape else 1
    values = np.zeros((len(points), width))
    size, rank = comm.Get_size(), comm.Get_rank()
    owner = np.full(len(points), size, dtype=np.int64)
    cell_of = np.full(len(points), -1, dtype=np.int32)
    for k in range(len(points)):
        found = cells.links(k)
        if len(found):
            owner[k], cell_of[k] = rank, found[0]
    comm.Allreduce(MPI.IN_PLACE, owner, op=MPI.MIN)
    missing = np.flatnonzero(owner == size)
    if len(missing):
        x = mesh.geometry.x
        extent = comm.allreduce(float(np.ptp(x, axis=0).max()) if len(x) else 0.0, op=MPI.MAX)
        distance = np.full(len(missing), np.inf)
        if n_owned:
            midpoints = geometry.create_midpoint_tree(mesh, tdim, owned)
            closest = np.asarray(geometry.compute_closest_entity(tree, midpoints, mesh, points[missing]),
                                 dtype=np.int32)
            distance = np.sqrt(geometry.squared_distance(mesh, tdim, closest, points[missing]))
        pairs = comm.allgather(distance)
        best = np.argmin(np.vstack(pairs), axis=0)
        near = np.min(np.vstack(pairs), axis=0) <= tolerance * extent
        owner[missing[near]] = best[near]
        mine = near & (best == rank)
        cell_of[missing[mine]] = closest[mine]
    for k in np.flatnonzero(owner == rank):
        values[k] = function.eval(points[k], cell_of[k:k + 1])
    comm.Allreduce(MPI.IN_PLACE, values, op=MPI.SUM)
    values[owner == size] = np.nan
    return values


def scalar_space(mesh, degree=1, family="Lagrange"):
    """Scalar space of the given family and degree: continuous Lagrange (porosity,
    pressure-like fields) or "DG" (degree 0: one value per cell, the cell-volume porosity)."""
    from dolfinx import fem

    return fem.FunctionSpace(mesh, (family, degree))


def xdmf_file(comm, path, mode="w"):
    """A dolfinx XDMF file (``io.XDMFFile``)."""
    from dolfinx import io

    return io.XDMFFile(comm, str(path), mode)


def vector_space(mesh, degree=1, family="Lagrange"):
    """Vector space of the given family (P1 for output: 0.5.2 writes P2 as vertex values only)."""
    from dolfinx import fem

    return fem.VectorFunctionSpace(mesh, (family, degree))


def cell_tetrahedra(space):
    """Vertex coordinates (n, 4, 3) of the owned cells of a DG0 space's mesh, in the order of
    the space's owned dofs (row i is the cell of dof i). Affine tetrahedra only."""
    mesh = space.mesh
    n = space.dofmap.index_map.size_local
    n_cells = mesh.topology.index_map(mesh.topology.dim).size_local
    if n != n_cells or space.dofmap.index_map_bs != 1:
        raise ValueError("cell_tetrahedra needs a scalar space with one dof per cell (DG0)")
    geometry = np.asarray(mesh.geometry.dofmap.array).reshape(-1, 4)[:n_cells]
    dofs = np.asarray(space.dofmap.list.array).reshape(-1)[:n_cells]
    out = np.empty((n, 4, 3))
    owned = dofs < n
    out[dofs[owned]] = mesh.geometry.x[geometry[owned]]
    if not np.all(owned) or len(np.unique(dofs[owned])) != n:
        raise RuntimeError("cell_tetrahedra: owned cells and owned DG0 dofs do not match one to one")
    return out
