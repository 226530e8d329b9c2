"""A uniform grid of cells over a box, for O(N) neighbour searches (SPH lists, kernel-to-node
search of the DEM-CFD coupling). Numba, no MPI.

Cells are at least ``cut`` wide; a point's cell along a periodic axis wraps, along a walled
one it is clamped into the grid, so points slightly outside the box land in the edge cells.
"""

import numba
import numpy as np


@numba.njit(cache=True)
def cell_of(p, lo, length, counts, periodic):
    """The (i, j, k) cell of point p in the grid of :func:`build_grid`."""
    c = np.empty(3, np.int64)
    for k in range(3):
        ck = int(np.floor((p[k] - lo[k]) / length[k] * counts[k]))
        if periodic[k]:
            ck %= counts[k]
        else:
            ck = min(max(ck, 0), counts[k] - 1)
        c[k] = ck
    return c


@numba.njit(cache=True)
def build_grid(points, lo, length, periodic, cut):
    """(counts (3,), start (ncells + 1,), order): points of cell c are order[start[c]:start[c+1]]."""
    counts = np.empty(3, np.int64)
    for k in range(3):
        counts[k] = max(1, int(length[k] / cut))
    ncell = counts[0] * counts[1] * counts[2]
    which = np.empty(points.shape[0], np.int64)
    start = np.zeros(ncell + 1, np.int64)
    for i in range(points.shape[0]):
        c = cell_of(points[i], lo, length, counts, periodic)
        flat = (c[0] * counts[1] + c[1]) * counts[2] + c[2]
        which[i] = flat
        start[flat + 1] += 1
    for c in range(ncell):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(points.shape[0], np.int64)
    for i in range(points.shape[0]):
        order[fill[which[i]]] = i
        fill[which[i]] += 1
    return counts, start, order
