r"""Neighbour lists for SPH: every point within a cut-off of each query point, in O(N).

Points are bucketed in a uniform cell grid of cells at least the cut-off wide; a query looks
in its own and the adjacent cells. Periodic axes use the minimum image (the cut-off must be
below half the period, so one image at most is in range); walled axes take the grid's
extent from the points themselves, so wall particles outside the box are found too.

The lists are compressed: the neighbours of query ``i`` are ``index[start[i]:start[i + 1]]``,
in the same order on every rank (the order of the cells, then of the points in them), so
sums over them are bitwise the same whichever rank computes them.
"""

import numba
import numpy as np

from fesed.buckets import cell_of, build_grid


@numba.njit(cache=True)
def _candidates(c, n, periodic):
    """The cells next to cell c along one axis (each once, even when the axis has < 3 cells)."""
    if periodic and n < 3:
        return np.arange(n)
    out = np.empty(3, np.int64)
    m = 0
    for o in (-1, 0, 1):
        cc = c + o
        if periodic:
            cc %= n
        elif cc < 0 or cc >= n:
            continue
        out[m] = cc
        m += 1
    return out[:m]


@numba.njit(cache=True)
def _search(query, qlo, qhi, points, counts, start, order, lo, length, periodic, box, cut,
            out_start, out_index, fill):
    cut2 = cut * cut
    total = 0
    for i in range(qlo, qhi):
        if fill:
            out_start[i - qlo] = total
        c = cell_of(query[i], lo, length, counts, periodic)
        ca = _candidates(c[0], counts[0], periodic[0])
        cb = _candidates(c[1], counts[1], periodic[1])
        cc = _candidates(c[2], counts[2], periodic[2])
        for a in ca:
            for b in cb:
                for d in cc:
                    flat = (a * counts[1] + b) * counts[2] + d
                    for s in range(start[flat], start[flat + 1]):
                        j = order[s]
                        r2 = 0.0
                        for k in range(3):
                            dx = points[j, k] - query[i, k]
                            if periodic[k]:
                                dx -= box[k] * np.rint(dx / box[k])
                            r2 += dx * dx
                        if r2 < cut2:
                            if fill:
                                out_index[total] = j
                            total += 1
    if fill:
        out_start[qhi - qlo] = total
    return total


def neighbour_lists(query, points, box, periodic, cut, qlo=0, qhi=None):
    """Compressed lists of the ``points`` within ``cut`` [m] of ``query[qlo:qhi]``.

    ``box``: (3,) box lengths (the periods of the periodic axes). Returns (start, index), with
    ``start`` of length qhi - qlo + 1 (int64) and ``index`` into ``points`` (int32).
    """
    query = np.ascontiguousarray(query, dtype=float).reshape(-1, 3)
    points = np.ascontiguousarray(points, dtype=float).reshape(-1, 3)
    qhi = query.shape[0] if qhi is None else qhi
    box = np.asarray(box, dtype=float)
    per = np.asarray(periodic, dtype=np.bool_)
    for k in range(3):
        if per[k] and cut >= 0.5 * box[k]:
            raise ValueError(f"SPH cut-off {cut:.4g} m is not below half the periodic length {box[k]:.4g} m "
                             f"along axis {'xyz'[k]}: make the resolution finer or the box wider")
    lo = np.zeros(3)
    length = box.copy()
    for k in range(3):
        if not per[k]:
            # from all points and all queries, not just this range: the grid, and so the order of
            # every list, is then the same whichever range a rank asks for
            both = [a[:, k] for a in (points, query) if len(a)]
            if both:
                vals = np.concatenate(both)
                lo[k], hi = vals.min(), vals.max()
                length[k] = max(hi - lo[k], cut) * (1.0 + 1e-12) + 1e-300
    start = np.empty(qhi - qlo + 1, np.int64)
    if len(points) == 0 or qhi <= qlo:
        start[:] = 0
        return start, np.empty(0, np.int32)
    counts, cstart, order = build_grid(points, lo, length, per, cut)
    total = _search(query, qlo, qhi, points, counts, cstart, order, lo, length, per, box, cut,
                    start, np.empty(0, np.int32), False)
    index = np.empty(total, np.int32)
    _search(query, qlo, qhi, points, counts, cstart, order, lo, length, per, box, cut, start, index, True)
    return start, index


@numba.njit(cache=True)
def wrap(d, length, periodic):
    if periodic:
        if d > 0.5 * length:
            return d - length
        if d < -0.5 * length:
            return d + length
    return d


@numba.njit(cache=True)
def separation(xa, xb, box, periodic):
    """x_a - x_b by the minimum image along the periodic axes (positions wrapped into the
    box), and its length."""
    d0 = wrap(xa[0] - xb[0], box[0], periodic[0])
    d1 = wrap(xa[1] - xb[1], box[1], periodic[1])
    d2 = wrap(xa[2] - xb[2], box[2], periodic[2])
    return d0, d1, d2, np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)


@numba.njit(cache=True)
def max_displacement(x, x_ref, box, per):
    """The largest minimum-image distance between x[i] and x_ref[i] [m] (Verlet-list checks)."""
    out = 0.0
    for i in range(x.shape[0]):
        r = separation(x[i], x_ref[i], box, per)[3]
        if r > out:
            out = r
    return out


def sort_lists(lists, key):
    """Each list of compressed ``lists`` (start, index) in the order of ``key[index]`` (global
    particle ids), in place: sums over a list then run in the same order whichever rank holds
    the particles and in whatever order (fesed/sph/slabs.py). Returns ``lists``.

    One stable numpy sort of (list, key) pairs: as fast as a Numba loop of per-list sorts
    (0.18-0.26 s against 0.29 s for 40 000 lists of 113), without its 2 s compile."""
    start, index = lists
    if index.shape[0] > 1:
        k = np.asarray(key, np.int64)[index]
        lo = int(k.min())
        rows = np.repeat(np.arange(start.shape[0] - 1, dtype=np.int64), np.diff(start))
        index[:] = index[np.argsort(rows * (int(k.max()) - lo + 1) + (k - lo), kind="stable")]
    return lists
