"""Every dolfinx call whose spelling changed after 0.5.2, in one place.

Porting fesed to a newer Debian's dolfinx should touch this file only (see
shared/PLATFORM.md: ``io.gmshio`` became ``io.gmsh`` in 0.10, ``BoundingBoxTree`` became
``bb_tree``, ``FunctionSpace`` became ``functionspace``, ...).
"""


def read_gmsh(path, comm, gdim=3):
    """(mesh, cell_tags, facet_tags) from a ``.msh`` file read on rank 0 and distributed.

    ``gmshio.read_from_msh`` of dolfinx 0.5.2 is broken (it returns an undefined name), so
    the file is opened into the gmsh model on rank 0 and converted with ``model_to_mesh``.
    """
    import gmsh
    from dolfinx.io import gmshio

    gmsh.initialize()
    gmsh.option.setNumber("General.Terminal", 0)
    if comm.Get_rank() == 0:
        gmsh.open(str(path))
    try:
        return gmshio.model_to_mesh(gmsh.model, comm, 0, gdim=gdim)
    finally:
        gmsh.finalize()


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


def evaluate(function, points, comm):
    """Values of ``function`` at ``points`` (n, 3), the same on every rank (collective).

    Each point is evaluated by the lowest rank owning a cell that contains it (points on
    cell boundaries are found by several ranks); a point no rank finds is NaN.
    """
    import numpy as np
    from dolfinx import geometry
    from mpi4py import MPI

    mesh = function.function_space.mesh
    points = np.ascontiguousarray(points, dtype=float).reshape(-1, 3)
    n_owned = mesh.topology.index_map(mesh.topology.dim).size_local
    tree = geometry.BoundingBoxTree(mesh, mesh.topology.dim, np.arange(n_owned, dtype=np.int32))
    cells = geometry.compute_colliding_cells(mesh, geometry.compute_collisions(tree, points), points)
    width = int(np.prod(function.ufl_shape)) if function.ufl_shape else 1
    values = np.zeros((len(points), width))
    owner = np.full(len(points), comm.Get_size(), dtype=np.int64)
    for k in range(len(points)):
        if len(cells.links(k)):
            owner[k] = comm.Get_rank()
    comm.Allreduce(MPI.IN_PLACE, owner, op=MPI.MIN)
    for k in np.flatnonzero(owner == comm.Get_rank()):
        values[k] = function.eval(points[k], cells.links(k)[:1])
    comm.Allreduce(MPI.IN_PLACE, values, op=MPI.SUM)
    values[owner == comm.Get_size()] = np.nan
    return values


def scalar_space(mesh, degree=1):
    """Continuous Lagrange scalar space of the given degree (porosity, pressure-like fields)."""
    from dolfinx import fem

    return fem.FunctionSpace(mesh, ("Lagrange", degree))


def xdmf_file(comm, path, mode="w"):
    """A dolfinx XDMF file (``io.XDMFFile``)."""
    from dolfinx import io

    return io.XDMFFile(comm, str(path), mode)


def vector_space(mesh, degree=1):
    """Continuous Lagrange vector space (P1 for output: 0.5.2 writes P2 as vertex values only)."""
    from dolfinx import fem

    return fem.VectorFunctionSpace(mesh, ("Lagrange", degree))
