r"""Exact overlap volumes of tetrahedra with the cells of an axis-aligned tensor grid (Numba).

The cell-volume ("particle in cell") porosity of fesed/coupling/cells.py lives on a grid of
boxes; the fluid's porosity is a field on the tetrahedra of the mesh. The two are joined by
the overlap volumes :math:`O_{tc} = |T_t \cap C_c|`, which are exact (to round-off) because a
convex polyhedron clipped by a plane stays a union of tetrahedra: a tetrahedron cut by a
plane leaves, on the kept side, a tetrahedron (one vertex kept) or a triangular prism (two or
three vertices kept), and a prism is three tetrahedra. :func:`grid_overlaps` clips a
tetrahedron into the grid's x- and y-slabs that way and cuts each column's pieces by the
z-planes in closed form (the volume of a tetrahedron below a plane is a piecewise cubic of
the plane's height); then :math:`\sum_c O_{tc} = |T_t|` and :math:`\sum_t O_{tc} = |C_c|`
hold to round-off, which is what makes the cell scheme conserve solid volume exactly.
:func:`tet_box_volume` clips by all six faces of one box (the brute-force reference).
"""

import numba
import numpy as np

#: Room for the pieces of one tetrahedron clipped by six planes (each clip at most triples a
#: piece count; in practice a few dozen; four planes in grid_overlaps).
MAX_PIECES = 2048


@numba.njit(cache=True)
def _tet_volume(t):
    """|det(b - a, c - a, d - a)| / 6 of a (4, 3) vertex array."""
    ax, ay, az = t[1, 0] - t[0, 0], t[1, 1] - t[0, 1], t[1, 2] - t[0, 2]
    bx, by, bz = t[2, 0] - t[0, 0], t[2, 1] - t[0, 1], t[2, 2] - t[0, 2]
    cx, cy, cz = t[3, 0] - t[0, 0], t[3, 1] - t[0, 1], t[3, 2] - t[0, 2]
    det = ax * (by * cz - bz * cy) - ay * (bx * cz - bz * cx) + az * (bx * cy - by * cx)
    return abs(det) / 6.0


@numba.njit(cache=True)
def _cut(p, q, sp, sq, out):
    """Write the point where the segment p-q crosses the plane (signed distances sp, sq of
    opposite sign) into the point out (3,)."""
    s = sp / (sp - sq)
    for a in range(3):
        out[a] = p[a] + s * (q[a] - p[a])


@numba.njit(cache=True)
def _tet(dst, n, p0, p1, p2, p3):
    """dst[n] = the tetrahedron (p0, p1, p2, p3) of points (3,)."""
    for a in range(3):
        dst[n, 0, a], dst[n, 1, a], dst[n, 2, a], dst[n, 3, a] = p0[a], p1[a], p2[a], p3[a]


@numba.njit(cache=True)
def _prism(a, b, c, a2, b2, c2, dst, n):
    """Append the three tetrahedra of the prism (a, b, c) -> (a2, b2, c2) to dst[n:]:
    (a, b, c, a2), (b, c, a2, b2), (c, a2, b2, c2)."""
    _tet(dst, n, a, b, c, a2)
    _tet(dst, n + 1, b, c, a2, b2)
    _tet(dst, n + 2, c, a2, b2, c2)
    return n + 3


@numba.njit(cache=True)
def _clip(src, n_src, axis, value, sign, dst, s, pts, kept, gone):
    """Clip the pieces src[:n_src] by the plane x[axis] = value, keeping x[axis] <= value
    (``sign`` = 1.0) or >= value (-1.0). Returns the number of pieces written to dst. ``s`` (4,),
    ``pts`` (6, 3), ``kept`` and ``gone`` (4,) int: scratch, so that a clip allocates nothing.

    (Numba compiles a function once per value of a literal int or bool argument, so the side
    is a float and the callers pass no literal ints. Pieces are copied point by point
    (:func:`_tet`): an array assignment such as ``dst[n] = tet`` made :func:`grid_overlaps`
    twice as slow to compile, 9.5 s against 4.3 s.)"""
    n = np.int64(0)
    for t in range(n_src):
        tet = src[t]
        inside = 0
        outside = 0
        for v in range(4):
            s[v] = sign * (tet[v, axis] - value)
            if s[v] <= 0.0:
                kept[inside] = v
                inside += 1
            else:
                gone[outside] = v
                outside += 1
        if inside == 4:
            _tet(dst, n, tet[0], tet[1], tet[2], tet[3])
            n += 1
            continue
        if inside == 0:
            continue
        if inside == 1:
            a = kept[0]
            for m in range(3):
                _cut(tet[a], tet[gone[m]], s[a], s[gone[m]], pts[m])
            _tet(dst, n, tet[a], pts[0], pts[1], pts[2])
            n += 1
        elif inside == 3:              # prism: the kept face and its cuts towards the lost vertex
            d = gone[0]
            for m in range(3):
                _cut(tet[kept[m]], tet[d], s[kept[m]], s[d], pts[m])
            n = _prism(tet[kept[0]], tet[kept[1]], tet[kept[2]], pts[0], pts[1], pts[2], dst, n)
        else:                          # two kept (a, b): the prism (a, a-c, a-d) -> (b, b-c, b-d)
            a, b = kept[0], kept[1]
            c, d = gone[0], gone[1]
            _cut(tet[a], tet[c], s[a], s[c], pts[0])
            _cut(tet[a], tet[d], s[a], s[d], pts[1])
            _cut(tet[b], tet[c], s[b], s[c], pts[2])
            _cut(tet[b], tet[d], s[b], s[d], pts[3])
            n = _prism(tet[a], pts[0], pts[1], tet[b], pts[2], pts[3], dst, n)
    return n


@numba.njit(cache=True)
def tet_box_volume(tet, lo, hi, buf_a, buf_b):
    """|T cap [lo, hi]| for a (4, 3) tetrahedron, by clipping T with the box's six faces in
    turn; buf_a, buf_b: (MAX_PIECES, 4, 3) scratch."""
    s, pts = np.empty(4), np.empty((6, 3))
    kept, gone = np.empty(4, np.int64), np.empty(4, np.int64)
    _tet(buf_a, 0, tet[0], tet[1], tet[2], tet[3])
    n = np.int64(1)
    src, dst = buf_a, buf_b
    for axis in range(3):
        tmin, tmax = _extent(tet, axis)
        if tmin < lo[axis]:
            n = _clip(src, n, axis, lo[axis], -1.0, dst, s, pts, kept, gone)
            src, dst = dst, src
        if n > 0 and tmax > hi[axis]:
            n = _clip(src, n, axis, hi[axis], 1.0, dst, s, pts, kept, gone)
            src, dst = dst, src
        if n == 0:
            return 0.0
    total = 0.0
    for t in range(n):
        total += _tet_volume(src[t])
    return total


@numba.njit(cache=True)
def _volume_below(t, c):
    """|T cap {z <= c}| of a (4, 3) tetrahedron, in closed form.

    With the vertex heights sorted, z0 <= z1 <= z2 <= z3, the cross-section area A(z) is the
    quadratic B-spline on those knots times the volume (the projection of a uniform simplex
    onto a line): below z1 the volume is V (c - z0)^3 / ((z1 - z0)(z2 - z0)(z3 - z0)), above z2
    the mirror image, and between them A is the quadratic with the end areas A(z1), A(z2) and
    the middle volume as its integral. Each branch divides only by differences that are
    positive in it, so coincident heights (faces in grid planes) need no special case.
    """
    z0, z1, z2, z3 = t[0, 2], t[1, 2], t[2, 2], t[3, 2]
    if z0 > z1:
        z0, z1 = z1, z0
    if z2 > z3:
        z2, z3 = z3, z2
    if z0 > z2:
        z0, z2 = z2, z0
    if z1 > z3:
        z1, z3 = z3, z1
    if z1 > z2:
        z1, z2 = z2, z1
    if c <= z0:
        return 0.0
    v = _tet_volume(t)
    if c >= z3:
        return v
    if c <= z1:
        return v * (c - z0) ** 3 / ((z1 - z0) * (z2 - z0) * (z3 - z0))
    if c >= z2:
        return v - v * (z3 - c) ** 3 / ((z3 - z0) * (z3 - z1) * (z3 - z2))
    below = v * (z1 - z0) ** 2 / ((z2 - z0) * (z3 - z0))          # |T cap {z <= z1}|
    above = v * (z3 - z2) ** 2 / ((z3 - z0) * (z3 - z1))          # |T cap {z >= z2}|
    length = z2 - z1
    a0 = 3.0 * v * (z1 - z0) / ((z2 - z0) * (z3 - z0))            # A(z1)
    a2 = 3.0 * v * (z3 - z2) / ((z3 - z0) * (z3 - z1))            # A(z2)
    a1 = 3.0 * (v - below - above) / length - a0 - a2             # the middle Bernstein coefficient
    x = (c - z1) / length
    return below + length * (a0 * (1.0 - (1.0 - x) ** 3) / 3.0 + a1 * (x * x - 2.0 * x ** 3 / 3.0) + a2 * x ** 3 / 3.0)


@numba.njit(cache=True)
def _extent(tet, axis):
    """(min, max) of a (4, 3) tetrahedron's coordinate ``axis``."""
    return (min(tet[0, axis], tet[1, axis], tet[2, axis], tet[3, axis]),
            max(tet[0, axis], tet[1, axis], tet[2, axis], tet[3, axis]))


@numba.njit(cache=True)
def _span(planes, tet, axis):
    """Indices [i0, i1] of the grid intervals planes[i]..planes[i+1] that the tetrahedron's
    extent along ``axis`` touches."""
    a, b = _extent(tet, axis)
    i0 = np.searchsorted(planes, a, side="right") - 1
    i1 = np.searchsorted(planes, b, side="left") - 1
    return max(i0, 0), min(i1, planes.shape[0] - 2)


@numba.njit(cache=True)
def _slab(src, n_src, axis, lo, hi, tmp, dst, s, pts, kept, gone):
    """Clip the pieces src[:n_src] to the slab lo <= x[axis] <= hi into dst (tmp: scratch);
    returns the number of pieces."""
    n = _clip(src, n_src, axis, lo, -1.0, tmp, s, pts, kept, gone)
    if n == 0:
        return 0
    return _clip(tmp, n, axis, hi, 1.0, dst, s, pts, kept, gone)


@numba.njit(cache=True)
def grid_overlaps(tets, px, py, pz):
    """Overlaps of tetrahedra (n, 4, 3) with the tensor grid of plane coordinates px, py, pz.

    Cell (i, j, k) = [px[i], px[i+1]] x [py[j], py[j+1]] x [pz[k], pz[k+1]] has the flat index
    (i * ny + j) * nz + k. Returns CSR by tetrahedron: (start (n+1,), cell, volume); overlaps
    of zero volume (a tetrahedron touching a cell face only) are left out.

    A tetrahedron is clipped into x-slabs and each x-slab's pieces into y-slabs, once for all
    the cells behind them; the pieces of a column are then cut by the z-planes in closed form
    (:func:`_volume_below`), a cell taking the difference of the volumes below its two faces.
    """
    ntet = tets.shape[0]
    ny, nz = py.shape[0] - 1, pz.shape[0] - 1
    one, x_axis, y_axis = np.int64(1), np.int64(0), np.int64(1)     # not literals (see _clip)
    tmp = np.empty((MAX_PIECES, 4, 3))
    in_x = np.empty((MAX_PIECES, 4, 3))
    in_xy = np.empty((MAX_PIECES, 4, 3))
    s = np.empty(4)
    pts = np.empty((6, 3))
    kept = np.empty(4, np.int64)
    gone = np.empty(4, np.int64)
    cap = 8 * ntet + 64
    cells = np.empty(cap, np.int64)
    vols = np.empty(cap)
    start = np.zeros(ntet + 1, np.int64)
    n = 0
    for t in range(ntet):
        tet = tets[t]
        ix = _span(px, tet, x_axis)
        iy = _span(py, tet, y_axis)
        iz = _span(pz, tet, np.int64(2))
        for i in range(ix[0], ix[1] + 1):
            n_x = _slab(tets[t:t + 1], one, x_axis, px[i], px[i + 1], tmp, in_x, s, pts, kept, gone)
            if n_x == 0:
                continue
            for j in range(iy[0], iy[1] + 1):
                n_xy = _slab(in_x, n_x, y_axis, py[j], py[j + 1], tmp, in_xy, s, pts, kept, gone)
                if n_xy == 0:
                    continue
                below = 0.0                       # |column cap {z <= pz[k]}|, swept upwards
                for m in range(n_xy):
                    below += _volume_below(in_xy[m], pz[iz[0]])
                for k in range(iz[0], iz[1] + 1):
                    upper = 0.0
                    for m in range(n_xy):
                        upper += _volume_below(in_xy[m], pz[k + 1])
                    vol = upper - below
                    below = upper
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
