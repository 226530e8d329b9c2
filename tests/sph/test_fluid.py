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


def channel(comm, dx=L / 20):
    cfg = SPHConfig(box=(8 * dx, 8 * dx, L), periodic=(True, True, False), spacing=dx, density=RHO,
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
        z, ux = fl.x[: fl.nf, 2], fl.u[: fl.nf, 0]
        out[t] = (np.abs(ux - poiseuille_series(z, fl.time)).max() / U_MAX,
                  np.abs(fl.u[: fl.nf, 1:]).max() / U_MAX)
    return out


def test_poiseuille_startup_within_2_percent(startup):
    # measured 0.45 %, 0.60 %, 1.39 % of u_max at dx = L/20 (h = 1.5 dx, Morris viscosity)
    for t, (err, cross) in startup.items():
        assert err <= 0.02, (t, err)
        assert cross <= 1e-3, (t, cross)


def test_two_ranks_equal_one(comm):
    """The replicated state, split work: bitwise the same as one rank over 40 steps."""
    world, alone = channel(comm), channel(MPI.COMM_SELF)
    dt = min(world.time_step_limits().values())
    for _ in range(40):
        world.step(dt)
        alone.step(dt)
    assert np.array_equal(world.u, alone.u) and np.array_equal(world.rho, alone.rho)
    assert np.array_equal(world.x, alone.x)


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
        speeds.append(float(np.linalg.norm(fl.u[: fl.nf], axis=1).max()))
    return fl, c, RHO * g * H, np.array(speeds), dx


def test_hydrostatic_column(column):
    """Issue 6: pressure within 3 % of rho g (H - z), speeds below 1e-3 c and not growing, no
    clumping. Measured over 30 ms (1 rank): pressure within 0.5 %, umax <= 2.2e-5 m/s = 9e-6 c.
    With the density stepped at the old velocities (explicit Euler for the acoustic pair) this
    column blew up at 52 ms (umax 1e-4 -> 2e-3 m/s between 15 and 27 ms)."""
    fl, c, p_bottom, speeds, dx = column
    nf = fl.nf
    z = fl.x[:nf, 2]
    exact = p_bottom * (1.0 - z / fl.box[2])
    assert np.abs(fl.p[:nf] - exact).max() <= 0.03 * p_bottom
    assert speeds.max() <= 1e-3 * c
    third = len(speeds) // 3
    assert speeds[-third:].max() <= speeds[:third].max() * 1.5   # no growing oscillation
    s, i = neighbour_lists(fl.x[:nf], fl.x[:nf], fl.box, fl.per, 0.5 * dx)
    assert np.all(np.diff(s) == 1)                                # only itself within 0.5 dx
