"""The one contact loop (pairs and walls): contact forces and torques with history.

``make_contact_forces(normal_law, tangential_law)`` compiles the loop around two small
law functions (:mod:`fesed.dem.contact_laws`); a new law is a new pair of functions, not a
new loop. Contact history (tangential springs) is kept in list order while the list lives, and in
per-particle slots keyed by the partner's global id across rebuilds, so that it travels with
a particle between ranks (:func:`store_history`, :func:`load_history`).
"""

import types

import numba
import numpy as np

from fesed.dem.contact_laws import constant_rolling_torque, cundall_strack, linear_spring_dashpot

#: History slots per particle (contacts it can hold at once; 12 is the kissing number).
HISTORY_SLOTS = 16
#: The id of a free history slot (np.int64: a literal -1 would compile _slot a second time).
FREE = np.int64(-1)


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
            j = np.int64(nbr_list[m])
            for a, b, sign in ((i, j, 1.0), (j, i, -1.0)):
                if a >= n_real:
                    continue
                s = _slot(hist_id, a, FREE)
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


@numba.njit(cache=True)
def near_walls(x, radius, n_real, walls, reach, wall_xi, near):
    """``near[i]`` gets bit k where real particle i is within ``radius + reach`` of wall k.
    The others cannot touch that wall before the next rebuild (nothing moves ``reach`` = the
    skin in between), so their wall springs are cleared here and the force loop skips them.
    """
    for i in range(n_real):
        near[i] = 0
        for k in range(walls.shape[0]):
            if walls[k, 2] * (x[i, int(walls[k, 0])] - walls[k, 1]) < radius[i] + reach:
                near[i] |= np.uint8(1 << k)
            else:
                for q in range(3):
                    wall_xi[i, k, q] = 0.0


# The laws the loop calls, as module globals: the loop compiled with these is cached on disk
# (a closure over the laws could not be, and cost 7 s of compilation in every process that
# had contacts); other laws get a copy of the loop with other globals (compiled per process).
# Numba's cache follows this file only: after editing contact_laws.py, clear the cache
# (NUMBA_CACHE_DIR, or fesed/dem/__pycache__) so that the laws compiled into it are compiled again.
normal_law, tangential_law, rolling_law = linear_spring_dashpot, cundall_strack, constant_rolling_torque
# FMA contraction keeps the pair computation exactly antisymmetric (both sides of a pair run
# the same instructions on negated inputs, and rounding commutes with negation).
_OPTIONS = {"error_model": "numpy", "boundscheck": False, "fastmath": {"contract"}}
_DEFAULT = (normal_law, tangential_law, rolling_law)
_COMPILED = {}


def make_contact_forces(normal_law=linear_spring_dashpot, tangential_law=cundall_strack,
                        rolling_law=constant_rolling_torque):
    """``contact_forces(...)`` (pairs and walls in one pass over the particles) compiled for the
    given laws (the default laws' from Numba's disk cache, others once per process)."""
    key = (normal_law, tangential_law, rolling_law)
    if key == _DEFAULT:
        return _contact_forces_default
    if key not in _COMPILED:
        names = dict(globals(), normal_law=normal_law, tangential_law=tangential_law, rolling_law=rolling_law)
        loop = types.FunctionType(_contact_forces.__code__, names, "contact_forces")
        _COMPILED[key] = numba.njit(cache=False, **_OPTIONS)(loop)
    return _COMPILED[key]


def _contact_forces(x, v, w, radius, mass, inertia, n_real, nbr_start, nbr_list, pair_xi, pair_active,
                    walls, near, wall_xi, params, dt, f, t):
    """Add contact forces/torques of all listed pairs and of the walls to f, t.

    ``pair_xi[m]`` is the tangential spring of pair m (first body's view), kept in list
    order between rebuilds. ``walls[k] = (axis, position, inward sign)`` are static
    planes; particle i is tested against wall k where bit k of ``near[i]`` is set
    (:func:`near_walls`), its spring in ``wall_xi[i, k]``. A particle's wall contacts are
    worked out in the same pass as its pairs, while its data are at hand. Returns the
    number of contacts (pairs and walls).
    """
    kn, cn, kt_ratio, ct_ratio, mu, mu_w, mu_r = (params[0], params[1], params[2], params[3], params[4],
                                                  params[5], params[6])
    kt = kt_ratio * kn
    ct = ct_ratio * cn
    contacts = 0
    widest = 0
    for i in range(n_real):
        widest = max(widest, nbr_start[i + 1] - nbr_start[i])
    touching = np.empty(widest, np.uint32)  # unsigned indices: no negative-index wraparound code
    for i in range(n_real):
        xi0, xi1, xi2 = x[i, 0], x[i, 1], x[i, 2]
        vi0, vi1, vi2 = v[i, 0], v[i, 1], v[i, 2]
        wi0, wi1, wi2 = w[i, 0], w[i, 1], w[i, 2]
        ri = radius[i]
        mi = mass[i]
        sm_equal = np.sqrt(0.5 * mi)  # sqrt(m*) with an equal-mass partner (the common case)
        fi0 = fi1 = fi2 = 0.0         # accumulated here, stored once per particle
        ti0 = ti1 = ti2 = 0.0
        # pass 1, branch-free: which listed pairs touch (in a bed about half of them do, so
        # testing and computing in one loop mispredicted the branch on every other pair)
        nt = 0
        for m in range(nbr_start[i], nbr_start[i + 1]):
            j = nbr_list[m]
            d0 = x[j, 0] - xi0
            d1 = x[j, 1] - xi1
            d2 = x[j, 2] - xi2
            rsum = ri + radius[j]
            inside = np.uint8(d0 * d0 + d1 * d1 + d2 * d2 < rsum * rsum)
            if pair_active[m] > inside:     # contact ended: its spring goes (one rare branch)
                pair_xi[m, 0] = 0.0
                pair_xi[m, 1] = 0.0
                pair_xi[m, 2] = 0.0
            pair_active[m] = inside
            touching[nt] = m
            nt += inside
        # pass 2: the contacts
        for q in range(nt):
            m = touching[q]
            j = nbr_list[m]
            d0 = x[j, 0] - xi0
            d1 = x[j, 1] - xi1
            d2 = x[j, 2] - xi2
            dist2 = d0 * d0 + d1 * d1 + d2 * d2
            rsum = ri + radius[j]
            contacts += 1
            dist = np.sqrt(dist2)
            inv = 1.0 / dist
            n0 = d0 * inv
            n1 = d1 * inv
            n2 = d2 * inv
            delta = rsum - dist
            # relative velocity of i's contact point w.r.t. j's: v_i - v_j + (R_i w_i + R_j w_j) x n
            rj = radius[j]
            a0 = ri * wi0 + rj * w[j, 0]
            a1 = ri * wi1 + rj * w[j, 1]
            a2 = ri * wi2 + rj * w[j, 2]
            vr0 = vi0 - v[j, 0] + (a1 * n2 - a2 * n1)
            vr1 = vi1 - v[j, 1] + (a2 * n0 - a0 * n2)
            vr2 = vi2 - v[j, 2] + (a0 * n1 - a1 * n0)
            vn = vr0 * n0 + vr1 * n1 + vr2 * n2
            mj = mass[j]
            sm = sm_equal if mj == mi else np.sqrt(mi * mj / (mi + mj))
            fn = normal_law(delta, vn, sm, kn, cn)
            ft0, ft1, ft2, s0, s1, s2 = tangential_law(
                pair_xi[m, 0], pair_xi[m, 1], pair_xi[m, 2],
                vr0 - vn * n0, vr1 - vn * n1, vr2 - vn * n2, n0, n1, n2, fn, sm, kt, ct, mu, dt)
            pair_xi[m, 0] = s0
            pair_xi[m, 1] = s1
            pair_xi[m, 2] = s2
            # force on i: -fn n + ft; torque on i: (R_i n) x ft, on j: (R_j n) x ft
            fx = -fn * n0 + ft0
            fy = -fn * n1 + ft1
            fz = -fn * n2 + ft2
            tx = n1 * ft2 - n2 * ft1
            ty = n2 * ft0 - n0 * ft2
            tz = n0 * ft1 - n1 * ft0
            if mu_r > 0.0:
                r_eff = ri * rj / (ri + rj)
                i_eff = inertia[i] * inertia[j] / (inertia[i] + inertia[j])
                m0, m1, m2 = rolling_law(wi0 - w[j, 0], wi1 - w[j, 1], wi2 - w[j, 2], fn, r_eff, mu_r,
                                         i_eff, dt)
                t[i, 0] += m0
                t[i, 1] += m1
                t[i, 2] += m2
                t[j, 0] -= m0
                t[j, 1] -= m1
                t[j, 2] -= m2
            fi0 += fx
            fi1 += fy
            fi2 += fz
            ti0 += tx
            ti1 += ty
            ti2 += tz
            # the reaction, also onto ghost rows (no branch): those rows of f and t are
            # scratch that nothing reads, since the ghost's owner computes its own side
            f[j, 0] -= fx
            f[j, 1] -= fy
            f[j, 2] -= fz
            t[j, 0] += rj * tx
            t[j, 1] += rj * ty
            t[j, 2] += rj * tz
        if near[i]:
            for k in range(walls.shape[0]):
                if not (near[i] >> k) & 1:
                    continue
                axis = int(walls[k, 0])
                sign = walls[k, 2]
                delta = ri - sign * (x[i, axis] - walls[k, 1])   # radius - centre's distance
                if delta <= 0.0:
                    wall_xi[i, k, 0] = 0.0
                    wall_xi[i, k, 1] = 0.0
                    wall_xi[i, k, 2] = 0.0
                    continue
                contacts += 1
                # n points from the particle to the wall
                n0 = -sign if axis == 0 else 0.0
                n1 = -sign if axis == 1 else 0.0
                n2 = -sign if axis == 2 else 0.0
                a0, a1, a2 = ri * wi0, ri * wi1, ri * wi2
                vr0 = vi0 + (a1 * n2 - a2 * n1)
                vr1 = vi1 + (a2 * n0 - a0 * n2)
                vr2 = vi2 + (a0 * n1 - a1 * n0)
                vn = vr0 * n0 + vr1 * n1 + vr2 * n2
                sm = np.sqrt(mi)
                fn = normal_law(delta, vn, sm, kn, cn)
                ft0, ft1, ft2, s0, s1, s2 = tangential_law(
                    wall_xi[i, k, 0], wall_xi[i, k, 1], wall_xi[i, k, 2],
                    vr0 - vn * n0, vr1 - vn * n1, vr2 - vn * n2, n0, n1, n2, fn, sm, kt, ct, mu_w, dt)
                wall_xi[i, k, 0] = s0
                wall_xi[i, k, 1] = s1
                wall_xi[i, k, 2] = s2
                fi0 += -fn * n0 + ft0
                fi1 += -fn * n1 + ft1
                fi2 += -fn * n2 + ft2
                ti0 += n1 * ft2 - n2 * ft1
                ti1 += n2 * ft0 - n0 * ft2
                ti2 += n0 * ft1 - n1 * ft0
                if mu_r > 0.0:
                    m0, m1, m2 = rolling_law(wi0, wi1, wi2, fn, ri, mu_r, inertia[i], dt)
                    t[i, 0] += m0
                    t[i, 1] += m1
                    t[i, 2] += m2
        f[i, 0] += fi0
        f[i, 1] += fi1
        f[i, 2] += fi2
        t[i, 0] += ri * ti0
        t[i, 1] += ri * ti1
        t[i, 2] += ri * ti2
    return contacts


_contact_forces_default = numba.njit(cache=True, **_OPTIONS)(_contact_forces)
