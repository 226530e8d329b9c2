"""The SPH fluid alone: Morris et al. (1997) body-force-driven flow between no-slip plates
against the transient series solution, a hydrostatic column, and ranks."""

import math

import numpy as np
import pytest
from mpi4py import MPI

from fesed.sph.fluid import SPHConfig, SPHFluid
from fesed.sph.neighbours import neighbour_lists

# Morris et al. 1997, section 5.1: L = 1 mm, nu = 1e-6 m^2/s, F = 1e-4 m/s^2 (u_max = 1.25e-5 m/s)
L, NU, RHO, F = 1e-3, 1e-6, 1000.0, 1e-4
U_MAX = F * L * L / (8 * NU)


def poiseuille_series(z, t, terms=200):
    """Morris et al. 1997 eq 21: start-up of plane Poiseuille flow between plates z = 0, L."""
    u = F / (2 * NU) * z * (L - z)
    for n in range(terms):
        k = 2 * n + 1
        u -= 4 * F * L * L / (NU * math.pi**3 * k**3) * np.sin(math.pi * z * k / L) * np.exp(-k * k * math.pi**2 * NU * t / L**2)
    return u


def channel(comm, dx=L / 20, width=8):
    cfg = SPHConfig(box=(width * dx, 8 * dx, L), periodic=(True, True, False), spacing=dx, density=RHO,
                    viscosity=NU * RHO, sound_speed=1e-3, body=(F, 0.0, 0.0))
    return SPHFluid(comm, cfg)


@pytest.fixture(scope="module")
def startup(comm):
    fl = channel(comm)
    dt = min(fl.time_step_limits().values())
    out = {}
    for t in (0.0225, 0.1125, 0.5):
        while fl.time < t - 1e-12:
            fl.step(min(dt, t - fl.time))
        x, u = fl.gather("x"), fl.gather("u")
        out[t] = (np.abs(u[:, 0] - poiseuille_series(x[:, 2], fl.time)).max() / U_MAX,
                  np.abs(u[:, 1:]).max() / U_MAX)
    return out


def test_poiseuille_startup_within_2_percent(startup):
    # measured 0.45 %, 0.60 %, 1.39 % of u_max at dx = L/20 (h = 1.5 dx, Morris viscosity)
    for t, (err, cross) in startup.items():
        assert err <= 0.02, (t, err)
        assert cross <= 1e-3, (t, cross)


def test_two_ranks_equal_one(comm):
    """Slabs with ghost halos (fesed/sph/slabs.py): bitwise the same as one rank over 40 steps."""
    world, alone = channel(comm, width=24), channel(MPI.COMM_SELF, width=24)
    dt = min(world.time_step_limits().values())
    for _ in range(40):
        world.step(dt)
        alone.step(dt)
    for name in ("x", "u", "rho", "p"):
        assert np.array_equal(world.gather(name), alone.gather(name)), name
    assert np.array_equal(world.gather("p", walls=True), alone.gather("p", walls=True))
    if comm.Get_size() > 1:                       # a slab and its halo, not the whole fluid
        assert world.n_own < alone.n_own and world.nf < alone.nf


def test_particles_migrate_and_ghosts_follow(comm):
    """A fluid moving along x at 1 spacing per 20 steps crosses the slab boundaries: each particle
    is owned by exactly one rank, every rank owns the particles in its slab after each rebuild,
    and the result equals one rank's bitwise."""
    runs = []
    for c in (comm, MPI.COMM_SELF):
        fl = channel(c, width=24)
        dt = min(fl.time_step_limits().values())
        fl.u[: fl.nf, 0] = 0.05 * fl.dx[0] / dt
        runs.append(fl)
    world, alone = runs
    for _ in range(60):
        world.step(dt)
        alone.step(dt)
    assert world.rebuilds >= 3
    total = comm.allreduce(world.n_own)
    assert total == world.n_fluid
    ids = np.concatenate(comm.allgather(world.gid[: world.n_own]))
    assert np.array_equal(np.sort(ids), np.arange(world.n_fluid))
    owner = world.slabs.owner(world.x_layout[: world.n_own, 0])
    assert np.all(owner == comm.Get_rank())
    assert np.array_equal(world.gather("x"), alone.gather("x"))
    assert np.array_equal(world.gather("u"), alone.gather("u"))


@pytest.fixture(scope="module")
def column(comm):
    """A closed 2 x 2 x 6 mm column of water at rest, hydrostatics solved by SPH."""
    g, H, dx = 9.81, 6e-3, 2.5e-4
    c = 10 * math.sqrt(g * H)
    cfg = SPHConfig(box=(2e-3, 2e-3, H), periodic=(True, True, False), spacing=dx, density=RHO,
                    viscosity=8.9e-4, sound_speed=c, body=(0.0, 0.0, -g), density_diffusion=0.1)
    fl = SPHFluid(comm, cfg, hydrostatic=lambda z: RHO * g * (H - z))
    dt = min(fl.time_step_limits().values())
    speeds = []
    while fl.time < 0.03:
        fl.step(dt)
        speeds.append(comm.allreduce(float(np.linalg.norm(fl.u[: fl.n_own], axis=1).max()), op=MPI.MAX))
    return fl, c, RHO * g * H, np.array(speeds), dx


def test_hydrostatic_column(column):
    """Pressure within 3 % of rho g (H - z), speeds below 1e-3 c and not growing, no
    clumping. Measured over 30 ms (1 rank): pressure within 0.5 %, umax <= 2.2e-5 m/s = 9e-6 c.
    With the density stepped at the old velocities (explicit Euler for the acoustic pair) this
    column blew up at 52 ms (umax 1e-4 -> 2e-3 m/s between 15 and 27 ms)."""
    fl, c, p_bottom, speeds, dx = column
    x, p = fl.gather("x"), fl.gather("p")
    exact = p_bottom * (1.0 - x[:, 2] / fl.box[2])
    assert np.abs(p - exact).max() <= 0.03 * p_bottom
    assert speeds.max() <= 1e-3 * c
    third = len(speeds) // 3
    assert speeds[-third:].max() <= speeds[:third].max() * 1.5   # no growing oscillation
    s, i = neighbour_lists(x, x, fl.box, fl.per, 0.5 * dx)
    assert np.all(np.diff(s) == 1)                                # only itself within 0.5 dx
