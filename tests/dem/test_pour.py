"""Random loose packing poured under gravity settles into a bed at rest."""

import math

import numpy as np
import pytest

from fesed.config.schema import RandomPacking
from fesed.dem.arrangements import random_positions
from fesed.dem.contact_laws import ContactParameters
from fesed.effects import GravityParams
from fesed.physics.body_forces import Gravity

from tests.dem.helpers import D, RHO, make_sim


def slab_volume(z, r, z1, z2):
    """Volume [m^3] of spheres (centres z, radius r) between the planes z1 < z2 (exact)."""
    def below(h):                                        # volume of a sphere below height h
        h = np.clip(h, -r, r)
        return math.pi * (r + h) ** 2 * (2 * r - h) / 3.0   # cap of height r + h
    return np.sum(below(z2 - z) - below(z1 - z))


def pour(comm, n, width, contact, seed=1, max_time=0.5, report=False):
    box = (width, width, 3.0e-3)
    area = width * width
    fill_top = D + n * math.pi / 6 * D**3 / (0.3 * area)           # loose start, solid fraction 0.3
    packing = RandomPacking(count=n, region_min=(0.0, 0.0, D), region_max=(width, width, fill_top), seed=seed)
    sim = make_sim(comm, box, (True, True, False), contact=contact, body_forces=[Gravity(GravityParams(), None)])
    sim.add_particles(random_positions(packing, D, box, (True, True, False)), D, RHO)
    peak, ke = 0.0, 1.0
    while sim.time < max_time:
        sim.step(1000)
        ke = sim.kinetic_energy()
        peak = max(peak, ke)
        if report and comm.Get_rank() == 0 and sim.counters["steps"] % 20000 == 0:
            print(f"  pour: t = {sim.time:.4f} s, KE/peak = {ke / peak:.2e}", flush=True)
        if ke < 1e-6 * peak:
            break
    return sim, ke, peak, area


def check_bed(sim, ke, peak, area, n):
    assert ke < 1e-6 * peak, f"kinetic energy only fell to {ke / peak:.2e} of its peak by t = {sim.time:.3f} s"
    g = sim.gather()
    assert sim.count() == n and np.array_equal(g["pid"], np.arange(n))       # none lost
    x = g["x"]
    # deepest overlap, particle-particle (brute force, periodic in x, y) and with the bottom wall
    L = np.asarray(sim.config.box[:2])
    worst = 0.5 * D - x[:, 2].min()
    for i in range(0, n, 512):
        d = x[i:i + 512, None, :] - x[None, :, :]
        d[..., :2] -= L * np.round(d[..., :2] / L)
        r = np.sqrt((d**2).sum(-1))
        r[r == 0] = np.inf
        worst = max(worst, D - r.min())
    assert worst < 0.01 * D
    # solid fraction in the bulk: exact sphere-slab volumes between 2 d and 1.5 d below the top
    top = np.sort(x[:, 2])[-max(1, n // 20):].mean() + 0.5 * D
    z1, z2 = 2.0 * D, top - 1.5 * D
    phi = slab_volume(x[:, 2], 0.5 * D, z1, z2) / (area * (z2 - z1))
    assert 0.55 <= phi <= 0.64, phi
    return phi


@pytest.mark.slow   # 18-25 s; the default run keeps settling_bed_1000 (a bed settling onto a wall) and the cases' first steps
def test_small_pour_settles(comm):
    """400 spheres with e = 0.5 (quicker to rest than the default 0.9)."""
    contact = ContactParameters(100.0, 0.5, 0.5)
    sim, ke, peak, area = pour(comm, 400, 0.8e-3, contact)
    check_bed(sim, ke, peak, area, 400)


@pytest.mark.slow
def test_ten_thousand_particles_poured_into_the_column_settle(comm):
    """10^4 spheres in the seed's 4 x 4 mm column (e = 0.5, mu = 0.5, mu_r = 0.1).

    Without rolling resistance the thin bed's surface keeps creeping (KE/peak hovered at
    8e-6 to 1e-5 from t = 0.056 s on), so the pour uses a rolling friction of 0.1.
    """
    contact = ContactParameters(100.0, 0.5, 0.5, rolling_friction=0.1)
    sim, ke, peak, area = pour(comm, 10_000, 4.0e-3, contact, max_time=0.3, report=True)
    phi = check_bed(sim, ke, peak, area, 10_000)
    if comm.Get_rank() == 0:
        print(f"\n10^4 pour: at rest after t = {sim.time:.4f} s, KE/peak = {ke / peak:.2e}, "
              f"bulk solid fraction {phi:.3f}, {sim.counters['steps']} steps")
