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


def test_particles_migrate_and_ghosts_follow(comm):
    """Slabs with ghost halos (fesed/sph/slabs.py), a fluid moving along x at 1 spacing per 20
    steps across the slab boundaries: each particle is owned by exactly one rank, every rank
    owns the particles in its slab after each rebuild, a rank holds its slab and halo, not the
    whole fluid, and the result equals one rank's bitwise over 60 steps."""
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
    for name in ("x", "u", "rho", "p"):
        assert np.array_equal(world.gather(name), alone.gather(name)), name
    assert np.array_equal(world.gather("p", walls=True), alone.gather("p", walls=True))
    if comm.Get_size() > 1:
        assert world.n_own < alone.n_own and world.nf < alone.nf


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


# -- the transport-velocity scheme (Adami, Hu & Adams 2013): P_0 moves the particles, not the fluid --


def water_column(comm, scheme, p0, height=2e-3, c=20.2):
    """Water in a 1 mm column periodic in x and y, walls in z, spacing 4 mm / 30 (a block's)."""
    cfg = SPHConfig(box=(1e-3, 1e-3, height), periodic=(True, True, False), spacing=4e-3 / 30, density=RHO,
                    viscosity=1e-3, sound_speed=c, density_diffusion=0.1, background_pressure=p0, scheme=scheme)
    return SPHFluid(comm, cfg)


def test_transport_shift_is_the_restoring_volume_sum(comm):
    """A fluid particle moved off its lattice site by xi: the scheme's shift acceleration is
    -(P_0 / m_a) sum_b (V_a^2 + V_b^2) grad_a W_ab (brute force over every particle, numpy),
    points back to the site, and P_0 adds nothing to the momentum rate; on the lattice itself
    the shift is zero (every particle has the volume dx^3)."""
    from fesed.sph import kernel

    target = 4 * 8 * 15 + 4 * 15 + 7                # the middle of the 8 x 8 x 15 lattice
    xi = np.array([0.1, -0.05, 0.2]) * 4e-3 / 30

    def rates(p0, displaced):
        fl = water_column(comm, "transport", p0)
        if displaced:
            rows = np.flatnonzero(fl.gid == target)      # owned here, or a ghost
            fl.x[rows] += xi
            fl.x_layout[rows] += xi
        fl.update_lists()
        fl.pressures()
        fl.rates()
        return fl

    lattice = rates(3e4, False)
    assert np.abs(lattice.shift[: lattice.n_own]).max() <= 1e-12 * 3e4 / (RHO * lattice.dx[0])
    fl, plain = rates(3e4, True), rates(0.0, True)
    scale = 3e4 / (RHO * fl.dx[0])                 # P_0 / (rho_f dx) [m/s^2]
    assert np.abs(fl.acc[: fl.n_own] - plain.acc[: fl.n_own]).max() <= 1e-12 * scale
    x, m, rho, h = (fl.gather(k) for k in ("x", "m", "rho", "h"))
    xw, mw, rhow = (fl.gather(k, walls=True) for k in ("x", "m", "rho"))
    X, V, H = np.concatenate([x, xw]), np.concatenate([m / rho, mw / rhow]), np.concatenate([h, np.full(len(xw), fl.h_wall)])
    d = X[target] - X
    d[:, :2] -= np.rint(d[:, :2] / 1e-3) * 1e-3
    r = np.linalg.norm(d, axis=1)
    grad = np.zeros(3)
    for b in np.flatnonzero((r > 0) & (r < 2 * max(h[target], H.max()))):
        f = 0.5 * (kernel.grad_factor(r[b], 1 / h[target]) + kernel.grad_factor(r[b], 1 / H[b]))
        grad += (V[target] ** 2 + V[b] ** 2) * f * d[b]
    expect = -3e4 / m[target] * grad
    shift = fl.gather("shift")[target]
    assert np.allclose(shift, expect, rtol=1e-9, atol=1e-12 * np.abs(expect).max())
    assert shift @ xi < -0.9 * np.linalg.norm(shift) * np.linalg.norm(xi)    # back toward the site


def plain_fluid_rms(comm, scheme, p0, steps, height, samples=10):
    """rms velocity of a fluid started with random velocities (1e-4 m/s), at ``samples`` + 1 times."""
    fl = water_column(comm, scheme, p0, height)
    u = np.random.default_rng(1).normal(0.0, 1e-4, (fl.n_fluid, 3))
    fl.u[: fl.nf] = u[fl.gid[: fl.nf]]
    dt = min(fl.time_step_limits().values())
    rms = []
    for k in range(steps + 1):
        if k % (steps // samples) == 0:
            rms.append(math.sqrt(comm.allreduce(float((fl.u[: fl.n_own] ** 2).sum())) / fl.n_fluid))
        fl.step(dt)
    return np.array(rms)


def test_a_plain_fluid_with_random_velocities_decays_under_the_transport_scheme(comm):
    """1 x 1 x 2 mm, c = 20.2 m/s, P_0 = 3e4 Pa in the transport velocity, 500 steps: the rms
    velocity falls at every sample (viscosity; the seed's scheme with 235 Pa in the momentum
    grew after 3000 steps, docs/sph_dem.md)."""
    rms = plain_fluid_rms(comm, "transport", 3e4, 500, 2e-3)
    assert np.all(np.diff(rms) < 0.0) and rms[-1] < 0.9 * rms[0], rms     # measured 0.81


@pytest.mark.slow
def test_a_plain_fluid_with_random_velocities_stays_small_for_20000_steps(comm):
    """The full-size twin: the block's 1 x 1 x 6 mm column, 20 000 steps (47 ms) at the transport
    scheme's default P_0 (0.075 rho_f c^2 = 3.06e4 Pa). The rms velocity falls 12-fold by step
    13 000, then grows by about 3 % per 1000 steps (measured: 0.088 of its start at the end); the
    seed's scheme at 235 Pa passed 10 times its start by step 6000. Bound: below 0.2 of the
    start over the second half."""
    from fesed.sph.acoustics import TRANSPORT_FACTOR

    rms = plain_fluid_rms(comm, "transport", TRANSPORT_FACTOR * RHO * 20.2**2, 20000, 6e-3, samples=20)
    assert np.all(np.diff(rms[:11]) < 0.0) and rms[10:].max() < 0.2 * rms[0], rms


def test_a_plain_fluid_with_random_velocities_decays_under_the_seed_scheme_without_p0(comm):
    """The seed's scheme at the fluid's default P_0 = 0 (1 x 1 x 2 mm, c = 20.2 m/s, 1000 steps): the
    rms velocity falls at every sample (viscosity; measured 0.59 of its start at the end)."""
    rms = plain_fluid_rms(comm, "seed", 0.0, 1000, 2e-3, samples=5)
    assert np.all(np.diff(rms) < 0.0) and rms[-1] < 0.8 * rms[0], rms


@pytest.mark.slow
def test_a_plain_fluid_with_random_velocities_decays_for_20000_steps_without_p0(comm):
    """The full-length twin: 20 000 steps (47 ms). The rms velocity falls at every sample, to 0.024
    of its start (measured; at P_0 = 19 Pa it fell to 0.16 by step 10 000, then grew to 0.38,
    docs/sph_dem.md). Bound: falling throughout and below 0.1 of the start at the end."""
    rms = plain_fluid_rms(comm, "seed", 0.0, 20000, 2e-3, samples=20)
    assert np.all(np.diff(rms) < 0.0) and rms[-1] < 0.1 * rms[0], rms


# -- density diffusion: Antuono et al. (2012) leave a smooth density field alone ---------------


def _diffusion_rates(comm, form, delta, field):
    """D rho/Dt of a water column at rest whose intrinsic density is ``field(z)`` (fluid and walls)."""
    cfg = SPHConfig(box=(1e-3, 1e-3, 2e-3), periodic=(True, True, False), spacing=4e-3 / 30, density=RHO,
                    viscosity=1e-3, sound_speed=20.0, density_diffusion=delta, diffusion_form=form)
    fl = SPHFluid(comm, cfg)
    fl.update_lists()
    fl.rho[:] = field(fl.x[:, 2])
    fl.pressures()
    return fl


@pytest.mark.parametrize("form", ["molteni", "antuono"])
def test_density_diffusion_of_a_smooth_field(comm, form):
    """At rest, D rho/Dt is the diffusion alone. For a quadratic intrinsic density
    rho_f (1 + a (z - z_0)^2) it is zero under Antuono's form at every particle beyond the
    kernel support 2h of the walls (its renormalised gradient is exact there, and the
    difference less its linear part vanishes for a quadratic), while Molteni & Colagrossi's
    form diffuses it like delta h c Lap(rho), 2 a rho_f delta h c, in the same direction
    everywhere (the mass flux a pressure gradient drives at a block's faces). Antuono's is zero
    up to the field's own variation, 1e-4 over the column (the volumes m/rho it weights by vary
    with it: measured 1.2e-5 of the Laplacian rate, and 1.2e-3 at a hundred times the field)."""
    a, z0 = 4e2, 1e-3                                 # 1 / m^2: rho varies by 1e-4 over the column
    fl = _diffusion_rates(comm, form, 0.1, lambda z: RHO * (1 + a * (z - z0) ** 2))
    own = fl.n_own
    z = fl.x[:own, 2]
    inner = (z > 2 * fl.h[:own].max()) & (z < 2e-3 - 2 * fl.h[:own].max())
    laplacian = 2 * a * RHO * 0.1 * fl.h[:own] * 20.0  # delta h c Lap(rho) [kg/m^3/s]
    rate = fl.drho[:own][inner] / laplacian[inner]
    if form == "antuono":
        assert np.abs(rate).max() <= 1e-4, np.abs(rate).max()
    else:
        assert rate.min() > 0.2, rate.min()             # diffuses: the curvature's sign, of order 1
    assert inner.sum() > 0 or own == 0


def test_renormalised_gradient_is_exact_for_a_linear_field(comm):
    """The renormalised gradient of the intrinsic density (fesed/sph/fluid.py) is exact for a
    linear field at every fluid particle, those next to the walls included."""
    from fesed.sph.fluid import _intrinsic_gradient

    g = 3e2                                            # kg/m^4
    fl = _diffusion_rates(comm, "antuono", 0.1, lambda z: RHO + g * z)
    fl.rho[:] = RHO + g * fl.x[:, 2]                  # the walls' too (pressures() set theirs from the fluid's)
    (fs, fi), _ = fl._lists
    grad = np.zeros((fl.n, 3))
    _intrinsic_gradient(0, fs, fi, fl.x, 1.0 / fl.h, fl.rho / fl.eps, fl.m / fl.rho, fl.box, fl.per, grad)
    own = fl.n_own
    assert np.abs(grad[:own] - [0.0, 0.0, g]).max() <= 1e-9 * g


def test_mixture_continuity_follows_the_mixture_flux(comm):
    """The mixture form (``continuity = "mixture"``) changes the intrinsic density by the
    divergence of the mixture's volume flux eps u + sum_j V_j v_j W alone: across a porosity
    ramp (eps 1 -> 0.7 over 0.4 mm, solids settling at v) whose fluid counter-flows particle by
    particle so that the flux is zero (eps u = -(1 - eps) v), the rate is zero to round-off,
    while seed eq 5 (the superficial density) has a rate of the order of the flow's
    divergence there, which it must then reconcile with the porosity's own change."""
    v = -1.6e-3

    def rates(form):
        cfg = SPHConfig(box=(1e-3, 1e-3, 2e-3), periodic=(True, True, False), spacing=4e-3 / 30, density=RHO,
                        viscosity=1e-3, sound_speed=12.8, density_diffusion=0.1, continuity=form)
        fl = SPHFluid(comm, cfg)
        fl.update_lists()
        z = fl.x[:, 2]
        eps = 1.0 - 0.3 * np.clip((z - 0.8e-3) / 0.4e-3, 0.0, 1.0)
        fl.eps[:] = eps
        fl.rho[:] = fl.rhoi[:] = RHO * eps
        fl.solid_flux[:] = 0.0
        fl.solid_flux[:, 2] = (1.0 - eps) * v
        fl.u[:] = 0.0
        fl.u[:, 2] = -(1.0 - eps) * v / eps
        fl.pressures()
        return fl

    mixture, superficial = rates("mixture"), rates("superficial")
    own = mixture.n_own
    scale = RHO * 0.3 * abs(v) / 0.4e-3              # rho_f |d(eps u)/dz| across the ramp [kg/m^3/s]
    assert np.abs(mixture.drho[:own]).max() <= 1e-9 * scale
    assert own == 0 or np.abs(superficial.drho[:own]).max() >= 0.1 * scale
