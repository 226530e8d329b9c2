r"""Kernel weights between particles and mesh nodes, and the sums that use them (Numba, no MPI).

The smoothing kernel is the Wendland C2 function of support radius R (the case's
``numerics.kernel_width``),

.. math:: w(r) = (1 - r/R)^4 (1 + 4 r/R), \quad r < R,

summed over the images of the particle: periodic copies along a periodic axis, mirror copies
(x -> -x, x -> 2L - x) along a walled one, so a particle near a wall keeps its shape and
its whole volume inside the box. Its normalisation is discrete, not analytic: particle j's
weights are divided by :math:`D_j = \sum_i M_i w_{ij}` with :math:`M_i = \int\phi_i\,dx` the
lumped P1 mass of node i, so that any P1 field deposited as
:math:`a_i = \sum_j q_j w_{ij}/D_j` integrates to :math:`\sum_j q_j` exactly (to round-off),
whatever the mesh and the kernel width. The same weights read the mesh back at the
particle, :math:`\bar u_j = \sum_i w_{ij} U_i / D_j` with :math:`U_i = \int\phi_i u\,dx`, so the
two directions are adjoint and the momentum exchange balances exactly (fesed/coupling/mesh.py).

Pairs are stored compressed by particle: ``start[j]:start[j+1]`` index ``node`` and ``weight``.
"""

import math

import numba
import numpy as np

from fesed.buckets import build_grid


@numba.njit(cache=True)
def wendland_c2(q):
    """Unnormalised Wendland C2 kernel of q = r/R (0 for q >= 1)."""
    if q >= 1.0:
        return 0.0
    a = 1.0 - q
    return a * a * a * a * (1.0 + 4.0 * q)


@numba.njit(cache=True)
def _images(x, box, periodic, radius, out):
    """Positions of a particle's images that can reach the box (within ``radius`` of it on every
    axis): itself, +-L along periodic axes, mirrors -x and 2L - x along walled ones, in the
    order of the 27 shifts (0, 1, 2 per axis). Returns how many were written to out."""
    n = 0
    for a in range(3):
        for b in range(3):
            for c in range(3):
                shift = (a, b, c)
                inside = True
                for k in range(3):
                    s = shift[k]
                    if s == 0:
                        v = x[k]
                    elif periodic[k]:
                        v = x[k] - box[k] if s == 1 else x[k] + box[k]
                    else:
                        v = -x[k] if s == 1 else 2.0 * box[k] - x[k]
                    if v < -radius or v > box[k] + radius:
                        inside = False
                        break
                    out[n, k] = v
                if inside:
                    n += 1
    return n


@numba.njit(cache=True)
def _visit(nodes, counts, cell_start, order, box, radius, x, periodic, images, node_out, w_out, count_only):
    """Add particle x's weights to every node within ``radius`` of one of its images."""
    n_img = _images(x, box, periodic, radius, images)
    found = 0
    r2max = radius * radius
    h0, h1, h2 = box[0] / counts[0], box[1] / counts[1], box[2] / counts[2]
    for m in range(n_img):
        lo0 = max(0, int(math.floor((images[m, 0] - radius) / h0)))
        hi0 = min(counts[0] - 1, int(math.floor((images[m, 0] + radius) / h0)))
        lo1 = max(0, int(math.floor((images[m, 1] - radius) / h1)))
        hi1 = min(counts[1] - 1, int(math.floor((images[m, 1] + radius) / h1)))
        lo2 = max(0, int(math.floor((images[m, 2] - radius) / h2)))
        hi2 = min(counts[2] - 1, int(math.floor((images[m, 2] + radius) / h2)))
        for cx in range(lo0, hi0 + 1):
            for cy in range(lo1, hi1 + 1):
                for cz in range(lo2, hi2 + 1):
                    c = (cx * counts[1] + cy) * counts[2] + cz
                    for p in range(cell_start[c], cell_start[c + 1]):
                        i = order[p]
                        r2 = 0.0
                        for k in range(3):
                            d = nodes[i, k] - images[m, k]
                            r2 += d * d
                        if r2 >= r2max:
                            continue
                        if not count_only:
                            node_out[found] = i
                            w_out[found] = wendland_c2(math.sqrt(r2) / radius)
                        found += 1
    return found


@numba.njit(cache=True)
def kernel_pairs(nodes, counts, cell_start, order, box, periodic, radius, particles):
    """All (particle, node, weight) with the node within ``radius`` of an image of the particle.

    ``periodic`` is a (3,) bool array. A node reached by two images of one particle appears
    twice (the weights add). Returns (start (np+1,), node, weight).
    """
    npart = particles.shape[0]
    images = np.empty((27, 3))
    start = np.zeros(npart + 1, np.int64)
    dummy_i = np.empty(0, np.int64)
    dummy_w = np.empty(0)
    count = np.bool_(True)        # not a literal: one compiled _visit for both passes
    for j in range(npart):
        start[j + 1] = start[j] + _visit(nodes, counts, cell_start, order, box, radius, particles[j], periodic,
                                         images, dummy_i, dummy_w, count)
    node = np.empty(start[npart], np.int64)
    weight = np.empty(start[npart])
    for j in range(npart):
        _visit(nodes, counts, cell_start, order, box, radius, particles[j], periodic, images,
               node[start[j]:start[j + 1]], weight[start[j]:start[j + 1]], not count)
    return start, node, weight


@numba.njit(cache=True)
def particle_sums(start, node, weight, nodal):
    """out[j, :] = sum_i w_ij nodal[i, :] over the pairs of particle j (nodal: (nnodes, k))."""
    npart = start.shape[0] - 1
    out = np.zeros((npart, nodal.shape[1]))
    for j in range(npart):
        for p in range(start[j], start[j + 1]):
            i = node[p]
            for k in range(nodal.shape[1]):
                out[j, k] += weight[p] * nodal[i, k]
    return out


@numba.njit(cache=True)
def deposit(start, node, weight, scale, charges, nnodes):
    """out[i, :] = sum_j charges[j, :] scale[j] w_ij: particle quantities onto nodes."""
    npart = start.shape[0] - 1
    out = np.zeros((nnodes, charges.shape[1]))
    for j in range(npart):
        s = scale[j]
        if s == 0.0:
            continue
        for p in range(start[j], start[j + 1]):
            i = node[p]
            for k in range(charges.shape[1]):
                out[i, k] += charges[j, k] * s * weight[p]
    return out


def node_search(nodes, box, radius):
    """The nodes bucketed in a grid over the box (fesed/buckets.py, no wrapping) with cells no
    smaller than the kernel radius: (counts (3,), cell_start (ncells+1,), order), the nodes of
    cell c being ``order[cell_start[c]:cell_start[c+1]]``."""
    nodes = np.ascontiguousarray(nodes, dtype=float).reshape(-1, 3)
    return build_grid(nodes, np.zeros(3), np.asarray(box, float), np.zeros(3, np.bool_), float(radius))
