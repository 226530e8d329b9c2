"""Verlet neighbour lists built from a cell list, in O(N).

Local particles are stored real first (``0 <= i < n_real``) then ghosts (periodic images
and other ranks' halo copies, already shifted into place), so the lists need no minimum
image. The list is half for real-real pairs (``j > i``) and holds every real-ghost pair
(the ghost's owner computes the mirror pair), with a skin so that it stays valid until some
particle has moved half the skin. Partner indices are unsigned (``uint32``): Numba indexes
with them without the code for negative indices.
"""

import numba
import numpy as np


@numba.njit(cache=True)
def build_verlet_list(x, radius, n_real, n_total, skin, cell_size, nbr_start, nbr_list):
    """Fill CSR ``nbr_start`` (n_real+1) / ``nbr_list``; return the pair count.

    A pair is listed when the gap between the spheres is below ``skin``. ``cell_size`` must
    be at least the largest ``r_i + r_j + skin``. Returns -(needed length) when
    ``nbr_list`` is too short (the caller grows it and calls again).
    """
    lo = np.empty(3)
    hi = np.empty(3)
    for k in range(3):
        lo[k] = x[0, k]
        hi[k] = x[0, k]
    for i in range(n_total):
        for k in range(3):
            lo[k] = min(lo[k], x[i, k])
            hi[k] = max(hi[k], x[i, k])
    nc = np.empty(3, dtype=np.int64)
    for k in range(3):
        nc[k] = max(1, int((hi[k] - lo[k]) / cell_size) + 1)
    ncells = nc[0] * nc[1] * nc[2]
    cell_of = np.empty(n_total, dtype=np.int64)
    count = np.zeros(ncells + 1, dtype=np.int64)
    for i in range(n_total):
        cx = int((x[i, 0] - lo[0]) / cell_size)
        cy = int((x[i, 1] - lo[1]) / cell_size)
        cz = int((x[i, 2] - lo[2]) / cell_size)
        c = (cx * nc[1] + cy) * nc[2] + cz
        cell_of[i] = c
        count[c + 1] += 1
    for c in range(ncells):
        count[c + 1] += count[c]
    fill = count[:-1].copy()
    members = np.empty(n_total, dtype=np.int64)
    for i in range(n_total):
        c = cell_of[i]
        members[fill[c]] = i
        fill[c] += 1

    npairs = 0
    cap = nbr_list.shape[0]
    for i in range(n_real):
        nbr_start[i] = npairs
        c = cell_of[i]
        cz = c % nc[2]
        cy = (c // nc[2]) % nc[1]
        cx = c // (nc[1] * nc[2])
        for dx in range(-1, 2):
            ax = cx + dx
            if ax < 0 or ax >= nc[0]:
                continue
            for dy in range(-1, 2):
                ay = cy + dy
                if ay < 0 or ay >= nc[1]:
                    continue
                for dz in range(-1, 2):
                    az = cz + dz
                    if az < 0 or az >= nc[2]:
                        continue
                    cc = (ax * nc[1] + ay) * nc[2] + az
                    for m in range(count[cc], count[cc + 1]):
                        j = members[m]
                        if j < n_real and j <= i:
                            continue
                        d0 = x[j, 0] - x[i, 0]
                        d1 = x[j, 1] - x[i, 1]
                        d2 = x[j, 2] - x[i, 2]
                        reach = radius[i] + radius[j] + skin
                        if d0 * d0 + d1 * d1 + d2 * d2 < reach * reach:
                            if npairs < cap:
                                nbr_list[npairs] = j
                            npairs += 1
    nbr_start[n_real] = npairs
    if npairs > cap:
        return -npairs
    return npairs


def verlet_list(x, radius, n_real, n_total, skin, nbr_list=None):
    """Build the list, growing the pair buffer as needed; returns (start, list, npairs)."""
    start = np.zeros(n_real + 1, dtype=np.int64)
    if nbr_list is None:
        nbr_list = np.empty(max(16, 8 * n_real), dtype=np.uint32)
    if n_real == 0:
        return start, nbr_list, 0
    cell = 2.0 * float(radius[:n_total].max()) + skin
    if nbr_list is None:
        nbr_list = np.empty(max(16, 8 * n_real), dtype=np.uint32)
    while True:
        n = build_verlet_list(x, radius, n_real, n_total, skin, cell, start, nbr_list)
        if n >= 0:
            return start, nbr_list, n
        nbr_list = np.empty(int(-n * 1.3) + 16, dtype=np.uint32)
