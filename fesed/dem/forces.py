"""The one pair loop and the wall loop: contact forces and torques with history.

``make_contact_forces(normal_law, tangential_law)`` compiles the loops around two small
law functions (:mod:`fesed.dem.contact_laws`); a new law is a new pair of functions, not a
new loop. Contact history (tangential springs) is kept in list order while the list lives, and in
per-particle slots keyed by the partner's global id across rebuilds, so that it travels with
a particle between ranks (:func:`store_history`, :func:`load_history`).
"""

import numba
import numpy as np

from fesed.dem.contact_laws import cundall_strack, linear_spring_dashpot

#: History slots per particle (contacts it can hold at once; 12 is the kissing number).
HISTORY_SLOTS = 16


@numba.njit(cache=True)
def _slot(hist_id, i, partner):
    for s in range(hist_id.shape[1]):
        if hist_id[i, s] == partner:
            return s
    return -1


@numba.njit(cache=True)
def store_history(pid, n_real, nbr_start, nbr_list, pair_xi, pair_active, hist_id, hist_xi):
    """Pair-ordered springs -> per-particle slots (before particles move between ranks).

    Every contact of a real particle is in the list (as its own row, or as the row of the
    real partner with the lower index), so clearing all slots and writing the active pairs
    leaves exactly the current contacts. Returns -1 if a particle has no free slot.
    """
    for i in range(n_real):
        for s in range(hist_id.shape[1]):
            hist_id[i, s] = -1
    for i in range(n_real):
        for m in range(nbr_start[i], nbr_start[i + 1]):
            if not pair_active[m]:
                continue
            j = nbr_list[m]
            for a, b, sign in ((i, j, 1.0), (j, i, -1.0)):
                if a >= n_real:
                    continue
                s = _slot(hist_id, a, -1)
                if s < 0:
                    return -1
                hist_id[a, s] = pid[b]
                for k in range(3):
                    hist_xi[a, s, k] = sign * pair_xi[m, k]
    return 0


@numba.njit(cache=True)
def load_history(pid, n_real, nbr_start, nbr_list, hist_id, hist_xi, pair_xi, pair_active):
    """Per-particle slots -> pair-ordered springs (after a new list is built)."""
    for i in range(n_real):
        for m in range(nbr_start[i], nbr_start[i + 1]):
            s = _slot(hist_id, i, pid[nbr_list[m]])
            if s >= 0:
                pair_active[m] = 1
                for k in range(3):
                    pair_xi[m, k] = hist_xi[i, s, k]
            else:
                pair_active[m] = 0
                for k in range(3):
                    pair_xi[m, k] = 0.0


_COMPILED = {}


def make_contact_forces(normal_law=linear_spring_dashpot, tangential_law=cundall_strack):
    """``pair_forces(...)`` and ``wall_forces(...)`` compiled for the given laws (once per process)."""
    key = (normal_law, tangential_law)
    if key not in _COMPILED:
        _COMPILED[key] = _compile(normal_law, tangential_law)
    return _COMPILED[key]


def _compile(normal_law, tangential_law):

    @numba.njit(cache=False)
    def pair_forces(x, v, w, radius, mass, n_real, nbr_start, nbr_list, pair_xi, pair_active,
                    params, dt, f, t):
        """Add contact forces/torques of all listed pairs to f, t (real particles only).

        ``pair_xi[m]`` is the tangential spring of pair m (first body's view), kept in list
        order between rebuilds. Returns the number of contacts.
        """
        kn, cn, kt_ratio, ct_ratio, mu = params[0], params[1], params[2], params[3], params[4]
        kt = kt_ratio * kn
        ct = ct_ratio * cn
        n = np.empty(3)
        vt = np.empty(3)
        ft = np.empty(3)
        xi = np.empty(3)
        contacts = 0
        for i in range(n_real):
            for m in range(nbr_start[i], nbr_start[i + 1]):
                j = nbr_list[m]
                d0 = x[j, 0] - x[i, 0]
                d1 = x[j, 1] - x[i, 1]
                d2 = x[j, 2] - x[i, 2]
                dist2 = d0 * d0 + d1 * d1 + d2 * d2
                rsum = radius[i] + radius[j]
                if dist2 >= rsum * rsum:
                    if pair_active[m]:
                        pair_active[m] = 0
                        pair_xi[m, 0] = 0.0
                        pair_xi[m, 1] = 0.0
                        pair_xi[m, 2] = 0.0
                    continue
                contacts += 1
                dist = np.sqrt(dist2)
                n[0] = d0 / dist
                n[1] = d1 / dist
                n[2] = d2 / dist
                delta = rsum - dist
                # relative velocity of i's contact point w.r.t. j's: v_i - v_j + (R_i w_i + R_j w_j) x n
                a0 = radius[i] * w[i, 0] + radius[j] * w[j, 0]
                a1 = radius[i] * w[i, 1] + radius[j] * w[j, 1]
                a2 = radius[i] * w[i, 2] + radius[j] * w[j, 2]
                vr0 = v[i, 0] - v[j, 0] + (a1 * n[2] - a2 * n[1])
                vr1 = v[i, 1] - v[j, 1] + (a2 * n[0] - a0 * n[2])
                vr2 = v[i, 2] - v[j, 2] + (a0 * n[1] - a1 * n[0])
                vn = vr0 * n[0] + vr1 * n[1] + vr2 * n[2]
                vt[0] = vr0 - vn * n[0]
                vt[1] = vr1 - vn * n[1]
                vt[2] = vr2 - vn * n[2]
                meff = mass[i] * mass[j] / (mass[i] + mass[j])
                fn = normal_law(delta, vn, meff, kn, cn)
                pair_active[m] = 1
                for k in range(3):
                    xi[k] = pair_xi[m, k]
                tangential_law(xi, vt, n, fn, meff, kt, ct, mu, dt, ft)
                for k in range(3):
                    pair_xi[m, k] = xi[k]
                # force on i: -fn n + ft; torque on i: (R_i n) x ft
                fx = -fn * n[0] + ft[0]
                fy = -fn * n[1] + ft[1]
                fz = -fn * n[2] + ft[2]
                tx = n[1] * ft[2] - n[2] * ft[1]
                ty = n[2] * ft[0] - n[0] * ft[2]
                tz = n[0] * ft[1] - n[1] * ft[0]
                f[i, 0] += fx
                f[i, 1] += fy
                f[i, 2] += fz
                t[i, 0] += radius[i] * tx
                t[i, 1] += radius[i] * ty
                t[i, 2] += radius[i] * tz
                if j < n_real:
                    f[j, 0] -= fx
                    f[j, 1] -= fy
                    f[j, 2] -= fz
                    t[j, 0] += radius[j] * tx
                    t[j, 1] += radius[j] * ty
                    t[j, 2] += radius[j] * tz
        return contacts

    @numba.njit(cache=False)
    def wall_forces(x, v, w, radius, mass, n_real, walls, wall_xi, params, dt, f, t):
        """Add forces of the static planar walls; ``walls[k] = (axis, position, inward sign)``.

        Contact with wall k exists where the sphere crosses the plane; history in
        ``wall_xi[i, k]``. Returns the number of wall contacts.
        """
        kn, cn, kt_ratio, ct_ratio, mu = params[0], params[1], params[2], params[3], params[5]
        kt = kt_ratio * kn
        ct = ct_ratio * cn
        n = np.empty(3)
        vt = np.empty(3)
        ft = np.empty(3)
        xi = np.empty(3)
        contacts = 0
        for k in range(walls.shape[0]):
            axis = int(walls[k, 0])
            pos = walls[k, 1]
            sign = walls[k, 2]
            for i in range(n_real):
                gap = sign * (x[i, axis] - pos)        # centre's distance into the domain
                delta = radius[i] - gap
                if delta <= 0.0:
                    wall_xi[i, k, 0] = 0.0
                    wall_xi[i, k, 1] = 0.0
                    wall_xi[i, k, 2] = 0.0
                    continue
                contacts += 1
                # n points from the particle to the wall
                n[0] = 0.0
                n[1] = 0.0
                n[2] = 0.0
                n[axis] = -sign
                a0 = radius[i] * w[i, 0]
                a1 = radius[i] * w[i, 1]
                a2 = radius[i] * w[i, 2]
                vr0 = v[i, 0] + (a1 * n[2] - a2 * n[1])
                vr1 = v[i, 1] + (a2 * n[0] - a0 * n[2])
                vr2 = v[i, 2] + (a0 * n[1] - a1 * n[0])
                vn = vr0 * n[0] + vr1 * n[1] + vr2 * n[2]
                vt[0] = vr0 - vn * n[0]
                vt[1] = vr1 - vn * n[1]
                vt[2] = vr2 - vn * n[2]
                fn = normal_law(delta, vn, mass[i], kn, cn)
                for q in range(3):
                    xi[q] = wall_xi[i, k, q]
                tangential_law(xi, vt, n, fn, mass[i], kt, ct, mu, dt, ft)
                for q in range(3):
                    wall_xi[i, k, q] = xi[q]
                f[i, 0] += -fn * n[0] + ft[0]
                f[i, 1] += -fn * n[1] + ft[1]
                f[i, 2] += -fn * n[2] + ft[2]
                t[i, 0] += radius[i] * (n[1] * ft[2] - n[2] * ft[1])
                t[i, 1] += radius[i] * (n[2] * ft[0] - n[0] * ft[2])
                t[i, 2] += radius[i] * (n[0] * ft[1] - n[1] * ft[0])
        return contacts

    return pair_forces, wall_forces
