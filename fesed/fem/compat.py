"""Every dolfinx call whose spelling or meaning differs between 0.5.2 (Debian 12) and 0.9.0
(Debian 13), in one place; nothing else in fesed knows which one it runs on.

The differences handled here (docs/platform.md has the table): elements and spaces
(``ufl.MixedElement`` + ``fem.FunctionSpace`` -> ``basix.ufl`` + ``fem.functionspace``), the
PETSc vector of a Function (``.vector`` -> ``.x.petsc_vec``), point location
(``BoundingBoxTree`` -> ``bb_tree``, ``compute_collisions`` -> ``compute_collisions_points``),
flattened dofmaps, and the custom partitioner, whose ghost mode must be asked for on 0.9
(its default there is none; 0.5.2 ghosts shared facets). Other versions are refused at import.
"""

import contextlib
import pathlib

import dolfinx
import numpy as np

DOLFINX = tuple(int(p) for p in dolfinx.__version__.split(".")[:2])
if DOLFINX not in ((0, 5), (0, 9)):
    raise ImportError(f"fesed runs on dolfinx 0.5.x (Debian 12) and 0.9.x (Debian 13); this is dolfinx "
                      f"{dolfinx.__version__} ({dolfinx.__file__})")
NEW = DOLFINX >= (0, 9)
"""True on dolfinx 0.9."""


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

    if NEW:   # 0.9 calls create_mesh(comm, cells, x, domain, partitioner)
        def create_mesh(comm_, cells, x, domain, partitioner=None):  # noqa: F811
            part = dmesh.create_cell_partitioner(slab_partitioner(cells, x, comm_), dmesh.GhostMode.shared_facet)
            return default(comm_, cells, x, domain, part)

    gmshio.create_mesh = create_mesh            # the partition needs the cells and x, known only here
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
    from dolfinx import fem

    if NEW:
        import basix.ufl

        cell, d = mesh.basix_cell(), mesh.geometry.dim
        element = basix.ufl.mixed_element([basix.ufl.element("Lagrange", cell, 2, shape=(d,)),
                                           basix.ufl.element("Lagrange", cell, 1)])
        return fem.functionspace(mesh, element)
    import ufl

    cell = mesh.ufl_cell()
    element = ufl.MixedElement([ufl.VectorElement("Lagrange", cell, 2), ufl.FiniteElement("Lagrange", cell, 1)])
    return fem.FunctionSpace(mesh, element)


def petsc_vector(function):
    """The PETSc vector behind a Function."""
    return function.x.petsc_vec if NEW else function.vector


def evaluate(function, points, comm, tolerance=1e-10):
    """Values of ``function`` at ``points`` (n, 3), the same on every rank (collective).

    Each point is evaluated by the lowest rank owning a cell that contains it (points on
    cell boundaries are found by several ranks). ``compute_colliding_cells`` misses some
    points lying exactly on mesh vertices or a round-off outside the boundary
    (docs/platform.md), so a point no rank finds goes to the closest owned cell of any rank,
    if that cell is within ``tolerance`` times the mesh extent; beyond that it is NaN. 0.9
    "finds" points up to 1e-6 (absolute, i.e. 1 µm in SI units) outside a cell; those farther
    than the tolerance are dropped again, so that both versions find the same points.
    """
    import numpy as np
    from dolfinx import geometry
    from mpi4py import MPI

    mesh = function.function_space.mesh
    tdim = mesh.topology.dim
    points = np.ascontiguousarray(points, dtype=float).reshape(-1, 3)
    n_owned = mesh.topology.index_map(tdim).size_local
    owned = np.arange(n_owned, dtype=np.int32)
    if NEW:
        tree = geometry.bb_tree(mesh, tdim, owned)
        candidates = geometry.compute_collisions_points(tree, points)
    else:
        tree = geometry.BoundingBoxTree(mesh, tdim, owned)
        candidates = geometry.compute_collisions(tree, points)
    cells = geometry.compute_colliding_cells(mesh, candidates, points)
    width = int(np.prod(function.ufl_shape)) if function.ufl_shape else 1
    values = np.zeros((len(points), width))
    size, rank = comm.Get_size(), comm.Get_rank()
    owner = np.full(len(points), size, dtype=np.int64)
    cell_of = np.full(len(points), -1, dtype=np.int32)
    for k in range(len(points)):
        found = cells.links(k)
        if len(found):
            owner[k], cell_of[k] = rank, found[0]
    if NEW:
        reach = tolerance * _extent(mesh, comm)
        hit = np.flatnonzero(cell_of >= 0)
        if len(hit):
            far = np.sqrt(geometry.squared_distance(mesh, tdim, cell_of[hit], points[hit])) > reach
            owner[hit[far]], cell_of[hit[far]] = size, -1
    comm.Allreduce(MPI.IN_PLACE, owner, op=MPI.MIN)
    missing = np.flatnonzero(owner == size)
    if len(missing):
        extent = _extent(mesh, comm)
        distance, closest = np.full(len(missing), np.inf), np.full(len(missing), -1, dtype=np.int32)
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


def _extent(mesh, comm):
    """The mesh's largest side [m] (collective)."""
    from mpi4py import MPI

    x = mesh.geometry.x
    return comm.allreduce(float(np.ptp(x, axis=0).max()) if len(x) else 0.0, op=MPI.MAX)


def scalar_space(mesh, degree=1, family="Lagrange"):
    """Scalar space of the given family and degree: continuous Lagrange (porosity,
    pressure-like fields) or "DG" (degree 0: one value per cell, the cell-volume porosity)."""
    from dolfinx import fem

    return fem.functionspace(mesh, (family, degree)) if NEW else fem.FunctionSpace(mesh, (family, degree))


@contextlib.contextmanager
def xdmf_file(comm, path, mode="w"):
    """A dolfinx XDMF file (``io.XDMFFile``), as a context manager.

    0.9 declares the XInclude namespace as ``https://www.w3.org/2001/XInclude``, which is not
    XInclude's name (``http://``): its ``xi:include`` of the mesh is then not resolved and
    ParaView 5.13's XDMF reader crashes on the file. Rank 0 writes the right name back after
    each close."""
    from dolfinx import io

    with io.XDMFFile(comm, str(path), mode) as f:
        yield f
    if NEW and comm.Get_rank() == 0:
        text = pathlib.Path(path).read_text()
        wrong = 'xmlns:xi="https://www.w3.org/2001/XInclude"'
        if wrong in text:
            pathlib.Path(path).write_text(text.replace(wrong, 'xmlns:xi="http://www.w3.org/2001/XInclude"'))


def vector_space(mesh, degree=1, family="Lagrange"):
    """Vector space of the given family (P1 for output: 0.5.2 writes P2 as vertex values
    only, 0.9 refuses it)."""
    from dolfinx import fem

    if NEW:
        return fem.functionspace(mesh, (family, degree, (mesh.geometry.dim,)))
    return fem.VectorFunctionSpace(mesh, (family, degree))


def cell_tetrahedra(space):
    """Vertex coordinates (n, 4, 3) of the owned cells of a DG0 space's mesh, in the order of
    the space's owned dofs (row i is the cell of dof i). Affine tetrahedra only."""
    mesh = space.mesh
    n = space.dofmap.index_map.size_local
    n_cells = mesh.topology.index_map(mesh.topology.dim).size_local
    if n != n_cells or space.dofmap.index_map_bs != 1:
        raise ValueError("cell_tetrahedra needs a scalar space with one dof per cell (DG0)")
    geometry = _array(mesh.geometry.dofmap).reshape(-1, 4)[:n_cells]
    dofs = _array(space.dofmap.list).reshape(-1)[:n_cells]
    out = np.empty((n, 4, 3))
    owned = dofs < n
    out[dofs[owned]] = mesh.geometry.x[geometry[owned]]
    if not np.all(owned) or len(np.unique(dofs[owned])) != n:
        raise RuntimeError("cell_tetrahedra: owned cells and owned DG0 dofs do not match one to one")
    return out


def cell_dofs(space):
    """(local cells, dofs per cell) array of a space's cell dofs, owned and ghost cells."""
    mesh = space.mesh
    imap = mesh.topology.index_map(mesh.topology.dim)
    return _array(space.dofmap.list).reshape(imap.size_local + imap.num_ghosts, -1)


def _array(adjacency):
    """The links of a fixed-width AdjacencyList (0.5.2) or the 2-D array that replaced it (0.9)."""
    return np.asarray(getattr(adjacency, "array", adjacency))


def cell_kernel(form):
    """The address of the float64 tabulate_tensor of ``form``'s one cell integral over every
    cell, or None where the form has any other integral. The ufcx layout differs: 0.5.2 lists a
    type's integrals through functions, 0.9 through offsets into one array."""
    import cffi

    ufcx = form.ufcx_form
    if NEW:
        offsets = [ufcx.form_integral_offsets[k] for k in range(4)]
        counts = [offsets[k + 1] - offsets[k] for k in range(3)]
        ids = [ufcx.form_integral_ids[i] for i in range(offsets[0], offsets[1])]
        integral = ufcx.form_integrals[offsets[0]] if counts[0] else None
    else:
        counts = [ufcx.num_integrals(k) for k in range(3)]
        ids = [ufcx.integral_ids(0)[i] for i in range(counts[0])]
        integral = ufcx.integrals(0)[0] if counts[0] else None
    if counts != [1, 0, 0] or ids != [-1]:
        return None
    return int(cffi.FFI().cast("uintptr_t", integral.tabulate_tensor_float64))


def cell_data(form):
    """(coefficients packed per owned cell, shape (cells, values); constants) of a form with
    one cell integral (:func:`cell_kernel`), as its kernel reads them."""
    from dolfinx import cpp

    cpp_form = form._cpp_object if NEW else form
    coefficients = cpp.fem.pack_coefficients(cpp_form)
    (key,) = coefficients
    return (np.ascontiguousarray(coefficients[key], dtype=np.float64),
            np.ascontiguousarray(cpp.fem.pack_constants(cpp_form), dtype=np.float64))


def geometry_dofs(mesh):
    """(local cells, nodes per cell) array of the mesh geometry's nodes, owned and ghost cells."""
    imap = mesh.topology.index_map(mesh.topology.dim)
    return _array(mesh.geometry.dofmap).reshape(imap.size_local + imap.num_ghosts, -1)


def forms(comm, ufl_forms):
    """``fem.form`` of each UFL form of the dict (None stays None), their kernels compiled
    spread over the ranks.

    dolfinx compiles a form on rank 0 while the other ranks wait (about 0.3 s each, mostly the C
    compiler); a solver's dozen forms then cost the sum on any rank count. Here each rank first
    compiles its share on its own (COMM_SELF, with the options ``fem.form`` passes, so that the
    cache entry is the one ``fem.form`` looks up), then every ``fem.form`` loads from the cache.
    A rank whose compile fails leaves that form to ``fem.form``, which reports the error on
    every rank."""
    from dolfinx import fem, jit
    from mpi4py import MPI

    size = comm.Get_size()
    todo = list({f.signature(): f for f in ufl_forms.values() if f is not None}.values())
    if size > 1 and len(todo) > 1:
        options = {"form_compiler_options": {"scalar_type": np.float64}} if NEW else \
            {"form_compiler_params": {"scalar_type": "double"}, "jit_params": {}}
        for f in todo[comm.Get_rank()::size]:
            with contextlib.suppress(Exception):
                jit.ffcx_jit(MPI.COMM_SELF, f, **options)
        comm.Barrier()
    return {k: None if f is None else fem.form(f) for k, f in ufl_forms.items()}


def integrals(comm, integrands, degree=None):
    """The integrals over the mesh of scalar UFL expressions (array, in their order), the forms
    compiled side by side on the ranks (:func:`forms`); ``degree``: the quadrature degree (None:
    UFL's estimate). Collective."""
    import ufl
    from dolfinx import fem

    dx = ufl.dx if degree is None else ufl.dx(degree=degree)
    made = forms(comm, {k: e * dx for k, e in enumerate(integrands)})
    return np.array([comm.allreduce(fem.assemble_scalar(made[k])) for k in range(len(made))])
