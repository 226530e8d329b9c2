r"""The cell-volume ("particle in cell") porosity: particles counted in the boxes of a grid.

The classic DEM-CFD void fraction (the seed's DEM-CFD, seed section 2.1; for the porous block
its mesh is aligned with the lattice, 8 particles per cell, seed section 3): a particle belongs
wholly to the grid cell that holds its centre, and a cell's solid fraction is the volume of
its particles over the cell volume,

.. math:: 1 - \varepsilon_c = \frac{1}{|C_c|}\sum_{j \in c} V_j .

There is no smoothing: a lattice block whose faces are cell faces has its exact porosity up
to its edge (the kernel of fesed/coupling/kernel.py spreads the edge over its radius, which
is what limits the accuracy of the porous-block case there). The price is noise: a grid cell
that is not aligned with the particles holds a fluctuating count, so the cells must hold many
particles or be aligned with a lattice.

The grid is a tensor grid of planes (any spacing per axis, planes at 0 and L included) and the
fluid fields are one value per mesh cell (DG0). The two meet through the exact overlap volumes
:math:`O_{tc}` (fesed/coupling/clipping.py): particle j in grid cell c has the weights
:math:`w_{tj} = O_{tc}/|T_t|` on the tetrahedra t, so :math:`D_j = \sum_t |T_t| w_{tj} = |C_c|`
and the deposit of fesed/coupling/mesh.py gives
:math:`1-\varepsilon_t = \sum_c (O_{tc}/|T_t|)(1-\varepsilon_c)` (the cell porosity averaged over the
tetrahedron) and the read-back the overlap-weighted mean over the cell: the same adjoint pair
as the kernel, so solid volume and momentum exchange balance to round-off.

Periodic axes: the grid's first and last interval along a periodic axis are one cell when the
planes do not fall on 0 (a lattice offset from the origin); :attr:`CellGrid.merged` says where.
"""

import dataclasses
import math

import numpy as np

from fesed.coupling import clipping


@dataclasses.dataclass(frozen=True)
class CellGrid:
    """Plane coordinates per axis [m] (sorted, from 0 to L) and which axes wrap their end cells."""

    planes: tuple
    merged: tuple = (False, False, False)

    @property
    def intervals(self):
        return tuple(len(p) - 1 for p in self.planes)

    @property
    def shape(self):
        """Cells per axis (a merged periodic axis has one fewer than intervals)."""
        return tuple(n - 1 if m else n for n, m in zip(self.intervals, self.merged))

    @property
    def extent(self):
        """(3,) [m] the largest extent of a cell per axis (a merged periodic cell is its two end
        intervals): no particle reaches a mesh cell farther than this from its centre."""
        out = []
        for k, p in enumerate(self.planes):
            widths = np.diff(np.asarray(p, float))
            out.append(max(widths.max(), widths[0] + widths[-1]) if self.merged[k] else widths.max())
        return np.array(out)

    def interval_cells(self, axis):
        """Cell index of each interval along ``axis``."""
        n = self.intervals[axis]
        out = np.arange(n)
        if self.merged[axis]:
            out[-1] = 0
        return out

    def cell_of(self, positions):
        """Flat cell index of each position (n, 3), positions inside the box."""
        x = np.asarray(positions, float).reshape(-1, 3)
        idx = []
        for k in range(3):
            p = np.asarray(self.planes[k])
            i = np.clip(np.searchsorted(p, x[:, k], side="right") - 1, 0, len(p) - 2)
            idx.append(self.interval_cells(k)[i])
        nx, ny, nz = self.shape
        return (idx[0] * ny + idx[1]) * nz + idx[2]

    def flat_cells(self, interval_flat):
        """Flat cell index of flat interval indices (as clipping.grid_overlaps numbers them)."""
        ix, iy, iz = self.intervals
        i, rest = np.divmod(interval_flat, iy * iz)
        j, k = np.divmod(rest, iz)
        nx, ny, nz = self.shape
        return (self.interval_cells(0)[i] * ny + self.interval_cells(1)[j]) * nz + self.interval_cells(2)[k]


def uniform_grid(box, size):
    """Cells of edge close to ``size`` [m]: round(L/size) equal intervals per axis (at least 1)."""
    planes = tuple(np.linspace(0.0, float(L), max(1, int(round(L / size))) + 1) for L in box)
    return CellGrid(planes)


def lattice_grid(first, spacing, box, periodic):
    """The cells of a lattice (one lattice point at the centre of each), continued over the box.

    ``first``: a lattice point (3,) [m]; ``spacing`` (3,) [m]. Planes at first - s/2 + k s
    inside (0, L), plus 0 and L; the cells cut by a wall are the parts inside the box; along a
    periodic axis whose period the lattice does not start on, the two end parts are one cell.
    """
    planes, merged = [], []
    for k in range(3):
        L, s = float(box[k]), float(spacing[k])
        offset = math.fmod(float(first[k]) - 0.5 * s, s)
        if offset < 0:
            offset += s
        inner = offset + s * np.arange(int(math.ceil(L / s)) + 2)
        tol = 1e-9 * s
        inner = inner[(inner > tol) & (inner < L - tol)]
        planes.append(np.concatenate(([0.0], inner, [L])))
        merged.append(bool(periodic[k]) and offset > tol and s - offset > tol and len(planes[-1]) > 2)
    return CellGrid(tuple(planes), tuple(merged))


class CellWeights:
    """Weights of particles on the owned DG0 cells of a mesh through a :class:`CellGrid`.

    ``tets``: (n_owned, 4, 3) vertex coordinates of the owned mesh cells (DG0 dof order).
    :meth:`pairs` returns the CSR (start, node, weight) of fesed/coupling/kernel.py.
    """

    def __init__(self, tets, grid):
        self.grid = grid
        tets = np.ascontiguousarray(tets, float)
        start, intervals, volume = clipping.grid_overlaps(tets, *(np.asarray(p, float) for p in grid.planes))
        tet_of = np.repeat(np.arange(len(tets)), np.diff(start))
        cells = grid.flat_cells(intervals)
        tet_volume = np.abs(np.einsum("ij,ij->i", np.cross(tets[:, 1] - tets[:, 0], tets[:, 2] - tets[:, 0]),
                                      tets[:, 3] - tets[:, 0])) / 6.0
        n_cells = int(np.prod(grid.shape))
        order = np.argsort(cells, kind="stable")
        self.cell_start = np.concatenate(([0], np.cumsum(np.bincount(cells, minlength=n_cells))))
        self.cell_tet = tet_of[order]
        self.cell_weight = (volume / tet_volume[tet_of])[order]
        #: per mesh cell, the sum of its overlaps over its volume (1 to round-off)
        self.tet_coverage = np.bincount(tet_of, weights=volume, minlength=len(tets)) / np.maximum(tet_volume, 1e-300)

    def pairs(self, positions):
        """(start (N+1,), node, weight): the owned mesh cells of each particle's grid cell."""
        c = self.grid.cell_of(positions)
        lo, hi = self.cell_start[c], self.cell_start[c + 1]
        counts = hi - lo
        start = np.concatenate(([0], np.cumsum(counts)))
        idx = np.repeat(lo - start[:-1], counts) + np.arange(start[-1])
        return start, self.cell_tet[idx], self.cell_weight[idx]
