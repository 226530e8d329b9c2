"""Initial particle positions from a case's arrangement (seed section 3).

All functions are deterministic, so every rank builds the same global set and keeps what it
owns.
"""

import math

import numba
import numpy as np

from fesed.config.schema import Block, FromFile, RandomPacking, Single


def lattice_spacing(diameter, porosity):
    """Seed section 3: :math:`\\Delta r = (V/(1-\\varepsilon))^{1/3}` [m]."""
    return (math.pi / 6.0 * diameter**3 / (1.0 - porosity)) ** (1.0 / 3.0)


def lattice_block(block, diameter, box, periodic):
    """Regular lattice of porosity ``block.porosity`` filling the block box.

    Along a periodic axis the block spans (extent = period) the lattice must tile the
    period, so its spacing there is :math:`L/\\mathrm{round}(L/\\Delta r)` and the spacing
    along z is adjusted so that the cell volume, and hence the porosity, stays exact:
    :math:`s_x s_y s_z = V/(1-\\varepsilon)`. A block spanning a periodic z as well tiles it
    with :math:`L_z/\\mathrm{round}(L_z/s_z)`: its porosity is then that of the tiling
    (:func:`lattice_porosity`), exact where L_z is a whole number of layers. Returns
    (positions (n, 3), spacings (3,)).
    """
    dr = lattice_spacing(diameter, block.porosity)
    cell_volume = math.pi / 6.0 * diameter**3 / (1.0 - block.porosity)
    spacing = [dr, dr, dr]
    counts = [0, 0, 0]
    for k in (0, 1):
        if periodic[k] and abs(block.extent[k] - box[k]) <= 1e-9 * box[k]:
            counts[k] = max(1, round(box[k] / dr))
            spacing[k] = box[k] / counts[k]
        else:
            counts[k] = max(1, int(block.extent[k] / dr + 1e-9))
    spacing[2] = cell_volume / (spacing[0] * spacing[1])
    counts[2] = max(1, int(round(block.extent[2] / spacing[2])))
    if periodic[2] and abs(block.extent[2] - box[2]) <= 1e-9 * box[2]:
        spacing[2] = box[2] / counts[2]
    axes = []
    for k in range(3):
        first = block.center[k] - 0.5 * (counts[k] - 1) * spacing[k]
        axes.append(first + spacing[k] * np.arange(counts[k]))
    gx, gy, gz = np.meshgrid(*axes, indexing="ij")
    pos = np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)
    for k in range(3):
        if periodic[k]:
            pos[:, k] = np.mod(pos[:, k], box[k])
    return pos, np.array(spacing)


def lattice_porosity(diameter, spacing):
    """The porosity of a lattice of spheres with cell ``spacing`` (3,) [m]."""
    return 1.0 - math.pi / 6.0 * diameter**3 / float(np.prod(spacing))


@numba.njit(cache=True)
def _random_sequential(count, lo, hi, diameter, seed, periodic_len, max_tries):
    np.random.seed(seed)
    cell = diameter
    nc = np.empty(3, np.int64)
    for k in range(3):
        nc[k] = max(1, int((hi[k] - lo[k]) / cell))
    grid = -np.ones((nc[0], nc[1], nc[2], 8), np.int64)
    pos = np.empty((count, 3))
    placed = 0
    tries = 0
    d2 = diameter * diameter
    while placed < count and tries < max_tries:
        tries += 1
        p = np.empty(3)
        for k in range(3):
            p[k] = lo[k] + (hi[k] - lo[k]) * np.random.random()
        c = np.empty(3, np.int64)
        for k in range(3):
            c[k] = min(nc[k] - 1, int((p[k] - lo[k]) / (hi[k] - lo[k]) * nc[k]))
        ok = True
        for dx in range(-1, 2):
            for dy in range(-1, 2):
                for dz in range(-1, 2):
                    q = np.array([c[0] + dx, c[1] + dy, c[2] + dz])
                    skip = False
                    for k in range(3):
                        if q[k] < 0 or q[k] >= nc[k]:
                            if periodic_len[k] > 0:
                                q[k] %= nc[k]
                            else:
                                skip = True
                    if skip:
                        continue
                    for s in range(8):
                        j = grid[q[0], q[1], q[2], s]
                        if j < 0:
                            break
                        r2 = 0.0
                        for k in range(3):
                            dd = pos[j, k] - p[k]
                            if periodic_len[k] > 0:
                                dd -= periodic_len[k] * np.rint(dd / periodic_len[k])
                            r2 += dd * dd
                        if r2 < d2:
                            ok = False
        if ok:
            for s in range(8):
                if grid[c[0], c[1], c[2], s] < 0:
                    grid[c[0], c[1], c[2], s] = placed
                    break
            for k in range(3):
                pos[placed, k] = p[k]
            placed += 1
    return pos[:placed]


def random_positions(packing, diameter, box, periodic):
    """Non-overlapping random positions in the fill region (random sequential addition).

    The loose, dilute start of a pour; gravity then packs the bed.
    """
    lo = np.asarray(packing.region_min, float)
    hi = np.asarray(packing.region_max, float)
    plen = np.array([box[k] if (periodic[k] and lo[k] <= 0 and hi[k] >= box[k]) else 0.0 for k in range(3)])
    pos = _random_sequential(packing.count, lo, hi, diameter, packing.seed, plen, 300 * packing.count + 10000)
    if len(pos) < packing.count:
        raise ValueError(f"could place only {len(pos)} of {packing.count} particles without overlap "
                         "in the fill region; enlarge it")
    return pos


def random_velocities(packing, n):
    """(n, 3) initial velocities [m/s]: the packing's mean velocity plus Gaussian components of
    standard deviation ``velocity_spread`` (a generator seeded with seed + 1), with
    the sample mean removed so the mean is exactly ``velocity``."""
    v = np.broadcast_to(np.asarray(packing.velocity, float), (n, 3)).copy()
    if packing.velocity_spread > 0 and n > 1:
        dv = np.random.default_rng(packing.seed + 1).normal(0.0, packing.velocity_spread, size=(n, 3))
        v += dv - dv.mean(axis=0)
    return v


def initial_particles(case):
    """(positions, velocities, block ids or None) for the case's arrangement."""
    arr = case.particles.arrangement
    d = case.particles.diameter
    box, periodic = case.domain.size, case.domain.periodic
    if isinstance(arr, Single):
        return np.array([arr.position]), np.array([arr.velocity]), None
    if isinstance(arr, Block):
        pos, _ = lattice_block(arr, d, box, periodic)
        blocks = np.zeros(len(pos), np.int32) if arr.rigid and not arr.fixed else None
        return pos, np.broadcast_to(np.asarray(arr.velocity, float), pos.shape).copy(), blocks
    if isinstance(arr, RandomPacking):
        pos = random_positions(arr, d, box, periodic)
        return pos, random_velocities(arr, len(pos)), None
    if isinstance(arr, FromFile):
        from fesed.output.results import read_particles

        pos, vel, _ = read_particles(arr.path)
        return pos, (np.zeros_like(vel) if arr.fixed else vel), None
    raise TypeError(arr)
