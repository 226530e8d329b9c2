r"""A bilinear form assembled straight into its fixed sparsity pattern.

dolfinx (and dolfinx_mpc on top of it) inserts each cell's element matrix through
``MatSetValuesLocal``: PETSc looks each of a Taylor-Hood cell's 34 x 34 entries up in its row,
about 30 ns an entry, so insertion, not the element kernel, is most of an assembly
(docs/performance.md). Here the positions are worked out once: for every owned cell and every
element entry the pattern keeps, its index into one local CSR array (rows and columns local
dofs, owned and ghost), with the periodic constraint's slaves folded onto their masters and
Dirichlet rows and columns dropped. A step runs FFCx's own kernel cell by cell (called from
numba), adds each kept entry at its position, and hands PETSc the CSR array once; PETSc sends
the ghost rows to their owners.

The result is dolfinx_mpc's ``assemble_matrix(form, mpc, bcs, diagval)`` (:math:`P^T A P` with
the Dirichlet rows and columns of A zeroed, the constrained and Dirichlet rows holding only their
diagonal) restricted to the entries the pattern keeps, for a constraint that gives each slave
one master with coefficient 1 (the periodic one; dolfinx_mpc finds its coefficients by
evaluating basis functions, 1 to within 1e-15, and they are taken as 1; a further master of
coefficient below STRAY_COEFFICIENT is such an evaluation's round-off, and is dropped).
:meth:`PatternAssembler.build` returns None where that does not hold, or where the form has
facet integrals, and the caller keeps using dolfinx_mpc.
"""

import numba
import numba.experimental.function_type  # noqa: F401  (registers the typeof of WrapperAddressProtocol)
import numpy as np
from numba import types
from numba.extending import intrinsic

from fesed.fem.compat import cell_data, cell_dofs, cell_kernel, geometry_dofs

_P = types.CPointer
#: ufcx's tabulate_tensor_float64(A, w, c, coordinate_dofs, entity_local_index, quadrature_permutation)
_SIGNATURE = types.void(_P(types.float64), _P(types.float64), _P(types.float64), _P(types.float64),
                        _P(types.int32), _P(types.uint8))


class _Kernel(types.WrapperAddressProtocol):
    """An FFCx element kernel as a first-class numba function (so the loop that calls it
    compiles once and is cached, whichever form's kernel it is given)."""

    def __init__(self, address):
        self._address = address

    def __wrapper_address__(self):
        return self._address

    def signature(self):
        return _SIGNATURE


@intrinsic
def _pointer(typingctx, array):
    """The data pointer of a numpy array inside nopython code."""
    def codegen(context, builder, signature, args):
        return context.make_array(array)(context, builder, args[0]).data
    return _P(array.dtype)(array), codegen


@numba.njit(cache=True)
def _entry(dofs, kept, target, is_bc, k, e):
    """(row, col) of kept entry e of cell k after the constraint; (-1, -1) where it is dropped."""
    n_dofs = dofs.shape[1]
    i, j = dofs[k, kept[e] // n_dofs], dofs[k, kept[e] % n_dofs]
    if is_bc[i] or is_bc[j]:
        return -1, -1
    return target[i], target[j]


@numba.njit(cache=True)
def _pattern(dofs, kept, target, is_bc, diagonal, n_rows):
    """CSR (indptr, sorted unique column indices) of the cells' kept entries and of the
    diagonal entries of the rows ``diagonal``; and the index into it of each cell's kept entry
    (-1 where dropped). Two passes over the cells (count, fill), so that no list of all
    (row, col) pairs is held."""
    n_cells = dofs.shape[0]
    counts = np.zeros(n_rows + 1, np.int64)
    for k in range(n_cells):
        for e in range(len(kept)):
            r, c = _entry(dofs, kept, target, is_bc, k, e)
            if r >= 0:
                counts[r + 1] += 1
    for r in diagonal:
        counts[r + 1] += 1
    start = np.cumsum(counts)
    fill = np.empty(start[-1], np.int32)
    at = start[:-1].copy()
    for k in range(n_cells):
        for e in range(len(kept)):
            r, c = _entry(dofs, kept, target, is_bc, k, e)
            if r >= 0:
                fill[at[r]] = c
                at[r] += 1
    for r in diagonal:
        fill[at[r]] = r
        at[r] += 1
    indptr = np.zeros(n_rows + 1, np.int32)
    out = 0
    for r in range(n_rows):
        seg = np.sort(fill[start[r]:start[r + 1]])
        for n in range(len(seg)):
            if n == 0 or seg[n] != seg[n - 1]:
                fill[out] = seg[n]
                out += 1
        indptr[r + 1] = out
    indices = fill[:out].copy()
    pos = np.empty((n_cells, len(kept)), np.int32)
    for k in range(n_cells):
        for e in range(len(kept)):
            r, c = _entry(dofs, kept, target, is_bc, k, e)
            pos[k, e] = -1 if r < 0 else indptr[r] + np.searchsorted(indices[indptr[r]:indptr[r + 1]], c)
    return indptr, indices, pos


@numba.njit(cache=True)
def _assemble(kernel, size, kept, pos, coefficients, constants, x, geometry, values):
    """values[pos[k, e]] += A_k[kept[e]] over the owned cells k (A_k the cell's element matrix)."""
    n_nodes = geometry.shape[1]
    element = np.zeros(size)
    coords = np.zeros((n_nodes, 3))
    entity = np.zeros(1, np.int32)
    permutation = np.zeros(1, np.uint8)
    for k in range(pos.shape[0]):
        for a in range(n_nodes):
            for d in range(3):
                coords[a, d] = x[geometry[k, a], d]
        element[:] = 0.0
        kernel(_pointer(element), _pointer(coefficients[k]), _pointer(constants), _pointer(coords),
               _pointer(entity), _pointer(permutation))
        for e in range(len(kept)):
            p = pos[k, e]
            if p >= 0:
                values[p] += element[kept[e]]


#: A periodic slave's coefficient on a further master up to this is round-off: dolfinx_mpc
#: evaluates the basis functions at the slave's image, which can fall a rounding error off its
#: master node (1.2e-13 on three dofs of the seed's eps = 0.8 block mesh).
STRAY_COEFFICIENT = 1e-10


def periodic_masters(first, links, coefficients):
    """For each slave (its masters at ``first[s]:first[s] + links[s]`` of the constraint's
    flat arrays), the flat index of the master it copies: the one of coefficient 1 (to 1e-12),
    all others at most STRAY_COEFFICIENT in sum. None where some slave has no such master."""
    first, links = np.asarray(first, dtype=np.int64), np.asarray(links, dtype=np.int64)
    if len(links) and links.min() < 1:
        return None
    master = first.copy()
    for s in np.flatnonzero(links > 1):
        c = np.abs(coefficients[first[s]:first[s] + links[s]])
        master[s] = first[s] + np.argmax(c)
        if c.sum() - c.max() > STRAY_COEFFICIENT:
            return None
    if len(master) and np.abs(coefficients[master] - 1.0).max() > 1e-12:
        return None
    return master


class PatternAssembler:
    """Assembles one compiled bilinear ``form`` on a constrained space into a PETSc matrix whose
    pattern holds the kept entries. Build it with :meth:`build`."""

    def __init__(self, form, kernel, n_dofs, kept, pos, indptr, indices, fixed, mesh):
        self.form, self._kernel, self._size = form, _Kernel(kernel), n_dofs * n_dofs
        self._kept, self._pos = kept, pos
        self._indptr, self._indices, self._fixed = indptr, indices, fixed
        self._values = np.zeros(len(indices))
        self._x = mesh.geometry.x
        self._geometry = geometry_dofs(mesh)[:pos.shape[0]].astype(np.int32)

    @property
    def entries(self):
        """How many element entries an assembly adds (owned cells x kept entries per cell)."""
        return self._pos.size

    @classmethod
    def build(cls, form, mpc, bcs, reference, labels, keep):
        """The assembler of ``form`` (compiled, one cell integral, trial space = test space = the
        constraint's) under ``mpc`` and the Dirichlet ``bcs``, or None where the fast path does
        not apply (see the module docstring). ``reference``: the operator dolfinx_mpc assembled
        for the same form and conditions, whose diagonal on the constrained and Dirichlet rows
        the pattern keeps; ``labels`` a small integer per local dof (its field) and ``keep`` a
        boolean table: an entry (i, j) is kept when ``keep[labels[i], labels[j]]``.
        Collective: every rank takes the fast path, or none does."""
        from fesed.parallel import all_agree

        space = mpc.function_space
        kernel, layout = cell_kernel(form), None
        mesh = space.mesh
        n_cells = mesh.topology.index_map(mesh.topology.dim).size_local
        imap = space.dofmap.index_map
        n_local = imap.size_local + imap.num_ghosts
        masters, slaves = mpc.masters, np.asarray(mpc.slaves, dtype=np.int32)
        offsets = np.asarray(masters.offsets)
        # masters listed by local dof (up to the last slave; dolfinx_mpc 0.5 and 0.9) or by slave
        by_dof = len(slaves) == 0 or masters.num_nodes > slaves.max()
        first = offsets[slaves] if by_dof else offsets[:-1]
        links = np.diff(offsets)[slaves] if by_dof else np.diff(offsets)
        master = periodic_masters(first, links, np.asarray(mpc.coefficients()[0]))
        dofs = cell_dofs(space)[:n_cells].astype(np.int32)
        cell_labels = labels[dofs]
        if n_cells and np.all(cell_labels == cell_labels[:1]):  # one layout for every cell
            layout = cell_labels[0]
        ok = (kernel is not None and not space.element.needs_dof_transformations and space.dofmap.index_map_bs == 1
              and (by_dof or masters.num_nodes == len(slaves)) and master is not None
              and (layout is not None or n_cells == 0))
        if not all_agree(ok, mesh.comm):
            return None
        if layout is None:                                      # no cells here
            layout = np.zeros(dofs.shape[1], dtype=labels.dtype)
        kept = np.flatnonzero(np.asarray(keep)[layout[:, None], layout[None, :]].ravel()).astype(np.int32)
        target = np.arange(n_local, dtype=np.int32)
        target[slaves] = np.asarray(masters.array)[master]
        is_bc = np.zeros(n_local, dtype=np.bool_)
        for bc in bcs:
            is_bc[bc.dof_indices()[0]] = True
        is_slave = np.zeros(n_local, dtype=np.bool_)
        is_slave[slaves] = True
        fixed_rows = np.flatnonzero((is_slave | is_bc)[:imap.size_local]).astype(np.int32)
        indptr, indices, pos = _pattern(dofs, kept, target, is_bc, fixed_rows, n_local)
        fixed_pos = np.array([indptr[r] + np.searchsorted(indices[indptr[r]:indptr[r + 1]], r) for r in fixed_rows],
                             dtype=np.int32)
        fixed = (fixed_pos, reference.getDiagonal().array[fixed_rows].copy())
        return cls(form, kernel, dofs.shape[1], kept, pos, indptr, indices, fixed, mesh)

    def assemble(self, A):
        """Zero ``A`` and assemble the form at its current coefficients into it. Collective."""
        from petsc4py import PETSc

        coefficients, constants = cell_data(self.form)
        values = self._values
        values[:] = 0.0
        _assemble(self._kernel, self._size, self._kept, self._pos, coefficients, constants, self._x,
                  self._geometry, values)
        values[self._fixed[0]] += self._fixed[1]
        A.zeroEntries()
        A.setValuesLocalCSR(self._indptr, self._indices, values, addv=PETSc.InsertMode.ADD_VALUES)
        A.assemble()
