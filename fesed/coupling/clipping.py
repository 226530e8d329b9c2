r"""Exact overlap volumes of tetrahedra with the cells of an axis-aligned tensor grid (Numba).

The cell-volume ("particle in cell") porosity of fesed/coupling/cells.py lives on a grid of
boxes; the fluid's porosity is a field on the tetrahedra of the mesh. The two are joined by
the overlap volumes :math:`O_{tc} = |T_t \cap C_c|`, which are exact (to round-off) because a
convex polyhedron clipped by a plane stays a union of tetrahedra: a tetrahedron cut by a
plane leaves, on the kept side, a tetrahedron (one vertex kept) or a triangular prism (two or
three vertices kept), and a prism is three tetrahedra. Clipping by the six faces of a cell in
turn gives :math:`T \cap C` as a list of tetrahedra whose volumes add up; then
:math:`\sum_c O_{tc} = |T_t|` and :math:`\sum_t O_{tc} = |C_c|` hold to round-off, which is
what makes the cell scheme conserve solid volume exactly.
"""

import numba
import numpy as np

#: Room for the pieces of one tetrahedron clipped by six planes (each clip at most triples a
#: piece count; in practice a few dozen).
MAX_PIECES = 2048


@numba.njit(cache=True, inline="always")
def _tet_volume(t):
    """|det(b - a, c - a, d - a)| / 6 of a (4, 3) vertex array."""
    ax, ay, az = t[1, 0] - t[0, 0], t[1, 1] - t[0, 1], t[1, 2] - t[0, 2]
    bx, by, bz = t[2, 0] - t[0, 0], t[2, 1] - t[0, 1], t[2, 2] - t[0, 2]
    cx, cy, cz = t[3, 0] - t[0, 0], t[3, 1] - t[0, 1], t[3, 2] - t[0, 2]
    det = ax * (by * cz - bz * cy) - ay * (bx * cz - bz * cx) + az * (bx * cy - by * cx)
    return abs(det) / 6.0


@numba.njit(cache=True, inline="always")
def _cut(p, q, sp, sq, out, k):
    """Write the point where the segment p-q crosses the plane (signed distances sp, sq of
    opposite sign) into out[k]."""
    s = sp / (sp - sq)
    for a in range(3):
        out[k, a] = p[a] + s * (q[a] - p[a])


@numba.njit(cache=True)
def _prism(a, b, c, a2, b2, c2, dst, n):
    """Append the three tetrahedra of the prism (a, b, c) -> (a2, b2, c2) to dst[n:]."""
    for m, quad in enumerate(((a, b, c, a2), (b, c, a2, b2), (c, a2, b2, c2))):
        for v in range(4):
            for x in range(3):
                dst[n + m, v, x] = quad[v][x]
    return n + 3


@numba.njit(cache=True)
def _clip(src, n_src, axis, value, keep_below, dst):
    """Clip the pieces src[:n_src] by the plane x[axis] = value, keeping x[axis] <= value
    (``keep_below``) or >= value. Returns the number of pieces written to dst."""
    n = 0
    sign = 1.0 if keep_below else -1.0
    s = np.empty(4)
    pts = np.empty((6, 3))
    for t in range(n_src):
        tet = src[t]
        inside = 0
        for v in range(4):
            s[v] = sign * (tet[v, axis] - value)
            if s[v] <= 0.0:
                inside += 1
        if inside == 4:
            dst[n] = tet
            n += 1
            continue
        if inside == 0:
            continue
        kept = [v for v in range(4) if s[v] <= 0.0]
        gone = [v for v in range(4) if s[v] > 0.0]
        if inside == 1:
            a = kept[0]
            for m in range(3):
                _cut(tet[a], tet[gone[m]], s[a], s[gone[m]], pts, m)
            dst[n, 0] = tet[a]
            dst[n, 1] = pts[0]
            dst[n, 2] = pts[1]
            dst[n, 3] = pts[2]
            n += 1
        elif inside == 3:              # prism: the kept face and its cuts towards the lost vertex
            d = gone[0]
            for m in range(3):
                _cut(tet[kept[m]], tet[d], s[kept[m]], s[d], pts, m)
            n = _prism(tet[kept[0]], tet[kept[1]], tet[kept[2]], pts[0], pts[1], pts[2], dst, n)
        else:                          # two kept (a, b): the prism (a, a-c, a-d) -> (b, b-c, b-d)
            a, b = kept[0], kept[1]
            c, d = gone[0], gone[1]
            _cut(tet[a], tet[c], s[a], s[c], pts, 0)
            _cut(tet[a], tet[d], s[a], s[d], pts, 1)
            _cut(tet[b], tet[c], s[b], s[c], pts, 2)
            _cut(tet[b], tet[d], s[b], s[d], pts, 3)
            n = _prism(tet[a], pts[0], pts[1], tet[b], pts[2], pts[3], dst, n)
    return n


@numba.njit(cache=True)
def tet_box_volume(tet, lo, hi, buf_a, buf_b):
    """|T cap [lo, hi]| for a (4, 3) tetrahedron; buf_a, buf_b: (MAX_PIECES, 4, 3) scratch."""
    buf_a[0] = tet
    n = 1
    src, dst = buf_a, buf_b
    for axis in range(3):
        tmin = min(tet[0, axis], tet[1, axis], tet[2, axis], tet[3, axis])
        tmax = max(tet[0, axis], tet[1, axis], tet[2, axis], tet[3, axis])
        if tmin < lo[axis]:
            n = _clip(src, n, axis, lo[axis], False, dst)
            src, dst = dst, src
        if n > 0 and tmax > hi[axis]:
            n = _clip(src, n, axis, hi[axis], True, dst)
            src, dst = dst, src
        if n == 0:
            return 0.0
    total = 0.0
    for t in range(n):
        total += _tet_volume(src[t])
    return total


@numba.njit(cache=True)
def _span(planes, a, b):
    """Indices [i0, i1] of the grid intervals planes[i]..planes[i+1] that [a, b] touches."""
    i0 = np.searchsorted(planes, a, side="right") - 1
    i1 = np.searchsorted(planes, b, side="left") - 1
    return max(i0, 0), min(i1, planes.shape[0] - 2)


@numba.njit(cache=True)
def grid_overlaps(tets, px, py, pz):
    """Overlaps of tetrahedra (n, 4, 3) with the tensor grid of plane coordinates px, py, pz.

    Cell (i, j, k) = [px[i], px[i+1]] x [py[j], py[j+1]] x [pz[k], pz[k+1]] has the flat index
    (i * ny + j) * nz + k. Returns CSR by tetrahedron: (start (n+1,), cell, volume); overlaps
    of zero volume (a tetrahedron touching a cell face only) are left out.
    """
    ntet = tets.shape[0]
    ny, nz = py.shape[0] - 1, pz.shape[0] - 1
    buf_a = np.empty((MAX_PIECES, 4, 3))
    buf_b = np.empty((MAX_PIECES, 4, 3))
    lo = np.empty(3)
    hi = np.empty(3)
    cap = 8 * ntet + 64
    cells = np.empty(cap, np.int64)
    vols = np.empty(cap)
    start = np.zeros(ntet + 1, np.int64)
    n = 0
    for t in range(ntet):
        tet = tets[t]
        ix = _span(px, tet[:, 0].min(), tet[:, 0].max())
        iy = _span(py, tet[:, 1].min(), tet[:, 1].max())
        iz = _span(pz, tet[:, 2].min(), tet[:, 2].max())
        for i in range(ix[0], ix[1] + 1):
            lo[0], hi[0] = px[i], px[i + 1]
            for j in range(iy[0], iy[1] + 1):
                lo[1], hi[1] = py[j], py[j + 1]
                for k in range(iz[0], iz[1] + 1):
                    lo[2], hi[2] = pz[k], pz[k + 1]
                    vol = tet_box_volume(tet, lo, hi, buf_a, buf_b)
                    if vol <= 0.0:
                        continue
                    if n == cap:
                        cap *= 2
                        cells = np.concatenate((cells, np.empty(cap - n, np.int64)))
                        vols = np.concatenate((vols, np.empty(cap - n)))
                    cells[n] = (i * ny + j) * nz + k
                    vols[n] = vol
                    n += 1
        start[t + 1] = n
    return start, cells[:n].copy(), vols[:n].copy()
