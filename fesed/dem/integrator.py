r"""Velocity Verlet with an exact update of the linear drag.

Each half kick of length :math:`h` integrates

.. math:: m\,\dot v = F + \gamma (u_f - v)

with F (contacts, body forces, pressure-gradient force) and the drag coefficient
:math:`\gamma` and fluid velocity :math:`u_f` frozen over the kick, *exactly*:

.. math:: v(h) = v\,e^{-h/\tau} + (u_f + F/\gamma)(1 - e^{-h/\tau}), \qquad \tau = m/\gamma,

so a particle is stable for any :math:`h/\tau_p` and settles onto the exact terminal
velocity; with :math:`\gamma = 0` it is the plain kick :math:`v + hF/m`. Rotation:
:math:`I = m d^2/10` (solid sphere).
"""

import math

import numba


@numba.njit(cache=True)
def _kick_one(v, w, f, t, gamma, u_fluid, h, h_over_m, h_over_i, i):
    """One particle's kick by ``h`` (see the module docstring for the exact drag update);
    ``h_over_m`` = h/m_i and ``h_over_i`` = h/I_i, worked out once per particle by the caller."""
    g = gamma[i]
    if g > 0.0:
        a = g * h_over_m
        decay = math.exp(-a)
        growth = -math.expm1(-a)
        for k in range(3):
            v[i, k] = v[i, k] * decay + (u_fluid[i, k] + f[i, k] / g) * growth
    else:
        for k in range(3):
            v[i, k] += h_over_m * f[i, k]
    for k in range(3):
        w[i, k] += h_over_i * t[i, k]


@numba.njit(cache=True)
def kick(v, w, f, t, mass, inertia, gamma, u_fluid, h, n_real):
    """Half kick of velocities and spins by ``h`` [s]; ``gamma[i]`` [kg/s] may be 0."""
    for i in range(n_real):
        _kick_one(v, w, f, t, gamma, u_fluid, h, h / mass[i], h / inertia[i], i)


@numba.njit(cache=True)
def advance_to_prediction(x, v, w, vh, wh, f, t, f_ext, mass, inertia, gamma, u_fluid, dt, n_real, x_ref,
                          finish_previous):
    """Half kick, drift, then predict end-of-step velocities for the force evaluation.

    Keeps the half-step velocities in ``vh``, ``wh`` (restored by :func:`finish_step`), then
    sets ``f`` to the body forces ``f_ext`` and ``t`` to 0, ready for the contact loops (the
    old forces are used up). With ``finish_previous`` it first applies the previous step's
    :func:`finish_step` to the particle, the same operations in the same order, so a run of
    steps makes one pass over the particles per step instead of three. Returns the largest
    squared displacement since ``x_ref`` (the list-rebuild test).
    """
    half = 0.5 * dt
    worst = 0.0
    for i in range(n_real):
        hm = half / mass[i]
        hi = half / inertia[i]
        if finish_previous:
            for k in range(3):
                v[i, k] = vh[i, k]
                w[i, k] = wh[i, k]
            _kick_one(v, w, f, t, gamma, u_fluid, half, hm, hi, i)
        _kick_one(v, w, f, t, gamma, u_fluid, half, hm, hi, i)
        d2 = 0.0
        for k in range(3):
            x[i, k] += dt * v[i, k]
            d = x[i, k] - x_ref[i, k]
            d2 += d * d
            vh[i, k] = v[i, k]
            wh[i, k] = w[i, k]
        worst = max(worst, d2)
        _kick_one(v, w, f, t, gamma, u_fluid, half, hm, hi, i)
        for k in range(3):
            f[i, k] = f_ext[i, k]
            t[i, k] = 0.0
    return worst


@numba.njit(cache=True)
def finish_step(v, w, vh, wh, f, t, mass, inertia, gamma, u_fluid, dt, n_real):
    """Restore the half-step velocities and apply the second half kick with the new forces."""
    for i in range(n_real):
        for k in range(3):
            v[i, k] = vh[i, k]
            w[i, k] = wh[i, k]
    kick(v, w, f, t, mass, inertia, gamma, u_fluid, 0.5 * dt, n_real)


@numba.njit(cache=True)
def reset_forces(f, t, f_ext, n_real):
    """f = external (body) forces, t = 0, before the contact loops add theirs."""
    for i in range(n_real):
        for k in range(3):
            f[i, k] = f_ext[i, k]
            t[i, k] = 0.0


@numba.njit(cache=True)
def block_average(f, gamma, u_fluid, mass, block, n_real, nblocks, sums):
    """Per-block sums for the rigid-block constraint into ``sums[b]``.

    Columns: force (3), gamma, gamma * u_fluid (3), mass. The block then moves as one
    body: its members get the block's velocity update (seed section 3: the drag summed
    over the block and shared equally).
    """
    for b in range(nblocks):
        for k in range(8):
            sums[b, k] = 0.0
    for i in range(n_real):
        b = block[i]
        if b < 0:
            continue
        for k in range(3):
            sums[b, k] += f[i, k]
            sums[b, 4 + k] += gamma[i] * u_fluid[i, k]
        sums[b, 3] += gamma[i]
        sums[b, 7] += mass[i]


@numba.njit(cache=True)
def spread_block(f, gamma, u_fluid, mass, block, n_real, sums):
    """Give every block member the block-average force, drag and fluid velocity.

    Member i gets F_B m_i/M, gamma_B m_i/M and the gamma-weighted fluid velocity, so each
    member's kick equals the block's own kick (all members start with one velocity).
    """
    for i in range(n_real):
        b = block[i]
        if b < 0:
            continue
        share = mass[i] / sums[b, 7]
        for k in range(3):
            f[i, k] = sums[b, k] * share
        gamma[i] = sums[b, 3] * share
        for k in range(3):
            u_fluid[i, k] = sums[b, 4 + k] / sums[b, 3] if sums[b, 3] > 0.0 else 0.0
