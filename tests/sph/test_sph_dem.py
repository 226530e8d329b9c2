"""Two-way SPH-DEM on the seed's single-particle cases: the same case files as DEM-CFD with
``numerics.method = "sph-dem"``; terminal velocity against seed eq 18, exchange balance, ranks."""

import numpy as np
import pytest
from mpi4py import MPI

from fesed.effects import build_effects
from fesed.parallel import load_case_collective
from fesed.runs.case import run_case
from fesed.runs.sph_dem import SPHDEM

from tests.conftest import CASES

QUIET = ["output.xdmf=false", "output.progress_interval=0"]
#: cpb_060 as a 2 x 2 x 1 mm block in a 2 x 2 x 3 mm column, coarse (spacing 0.25 mm, c = 5 m/s)
SMALL_BLOCK = ["numerics.method=sph-dem", *QUIET, "domain.size=[2e-3, 2e-3, 3e-3]",
               "particles.arrangement.center=[1e-3, 1e-3, 1.5e-3]", "particles.arrangement.extent=[2e-3, 2e-3, 1e-3]",
               "numerics.sph.spacing=2.5e-4", "numerics.sph.sound_speed=5"]


def run(comm, shared_tmp, name, extra=()):
    out = str(shared_tmp(name))
    case = load_case_collective(CASES / f"{name}.toml", ["numerics.method=sph-dem", *QUIET, *extra], comm)
    return run_case(case, comm, out=out, log=lambda *a, **k: None)


@pytest.mark.parametrize("name", ["sps_water", "sps_water_glycerol"])
def test_single_particle_two_way_within_1_percent(comm, shared_tmp, name):
    """h = 0.75 mm = 7.5 d: coarser than 2 d (the SPH-DEM paper's claim); measured 0.37 % (water),
    0.41 % (water-glycerol)."""
    s = run(comm, shared_tmp, name)
    d = s["diagnostics"]
    assert d["method"].startswith("sph-dem") and s["counters"]["fluid_solves"] == d["fluid_steps"] > 0
    assert d["smoothing_length"] > 2 * 1e-4
    assert d["on_plateau"]
    assert d["terminal_velocity_error"] <= 0.01
    assert d["momentum_exchange_imbalance"] <= 1e-10
    assert d["porosity_floored_particles"] == 0


@pytest.mark.slow
def test_air_two_way_within_1_percent(comm, shared_tmp):
    """Periodic column, hydrostatic gradient balancing fluid + particle weight; measured 0.80 %
    in 177 s on 1 rank."""
    d = run(comm, shared_tmp, "sps_air_two_way")["diagnostics"]
    assert d["terminal_velocity_error"] <= 0.01 and d["momentum_exchange_imbalance"] <= 1e-10


def test_two_ranks_equal_one(comm):
    case = load_case_collective(CASES / "sps_water.toml", ["numerics.method=sph-dem", *QUIET], comm)
    effects = build_effects(case)
    runs = [SPHDEM(case, c, effects) for c in (comm, MPI.COMM_SELF)]
    for _ in range(15):
        for r in runs:
            r.step(check=True)
    a, b = runs
    for name in ("x", "u", "rho", "eps"):
        assert np.array_equal(a.fluid.gather(name), b.fluid.gather(name)), name
    va, vb = a.sim.gather(("pid", "v"))["v"], b.sim.gather(("pid", "v"))["v"]
    assert np.abs(va - vb).max() <= 1e-12 * np.abs(vb).max()
    assert a.imbalance <= 1e-10


def coarse_block_runs(comm, size, extent):
    """The eps = 0.8 block (extent [m]) centred in a coarse column of ``size`` [m] (SPH spacing
    0.25 mm, c = 5 m/s), by SPH-DEM on ``comm`` and on this rank alone."""
    centre = [0.5 * v for v in size]
    case = load_case_collective(CASES / "cpb_080.toml", [
        "numerics.method=sph-dem", *QUIET, f"domain.size={list(size)}", f"particles.arrangement.center={centre}",
        f"particles.arrangement.extent={list(extent)}", "numerics.sph.spacing=2.5e-4", "numerics.sph.sound_speed=5"], comm)
    return tuple(SPHDEM(case, c, build_effects(case)) for c in (comm, MPI.COMM_SELF))


def test_block_exchange_is_equal_and_opposite(comm):
    """A block of 384 particles in a coarse column: sum of eq 8 on the fluid = - sum on particles,
    and 2 ranks = 1 rank."""
    r, alone = coarse_block_runs(comm, size=(2e-3, 2e-3, 3e-3), extent=(2e-3, 2e-3, 1e-3))
    for _ in range(20):
        r.step(check=True)
        alone.step()
    resid, scale = r.ex.balance()
    assert scale > 0 and np.abs(resid).max() <= 1e-10 * scale
    assert r.imbalance <= 1e-10
    assert np.all(np.isfinite(r.fluid.u))
    # the block spans both slabs: one rank's result to round-off (the fluid alone is bitwise the
    # same on any ranks, tests/sph/test_fluid.py; the DEM's contact sums are not: its particle
    # velocities differ from one rank's by 3e-18 m/s after one step and 2e-17 after seven, measured)
    for a, b in ((r.ex.gathered("S"), alone.ex.gathered("S")), (r.ex.gathered("U"), alone.ex.gathered("U")),
                 (r.fluid.gather("eps"), alone.fluid.gather("eps")), (r.fluid.gather("u"), alone.fluid.gather("u"))):
        assert np.abs(a - b).max() <= 1e-10 * np.abs(b).max()
    assert comm.allreduce(len(r.ex.mine)) == r.n_particles     # each particle sampled by one rank


def test_each_rank_holds_only_the_particles_its_slab_reaches(comm):
    """The routed exchange (fesed/sph/coupling.py): a rank's roster is exactly the particles whose
    position at the last rebuild lies within the lists' cut-off of its slab (brute force over
    every particle), in a column wide enough that it is not all of them on 2 ranks; the sampled
    fluid equals one rank's."""
    r, alone = coarse_block_runs(comm, size=(6e-3, 2e-3, 3e-3), extent=(6e-3, 2e-3, 0.5e-3))
    for _ in range(5):
        r.step()
        alone.step()
    ex, fl = r.ex, r.fluid
    parts = comm.allgather((ex.pid, ex._X_ref))
    ref = np.zeros((r.n_particles, 3))
    for pid, x in parts:
        ref[pid] = x
    cut = fl._list_cut * (1.0 + 1e-9)
    expected = np.flatnonzero(fl.slabs.distance(ref[:, 0], fl.rank) <= cut)
    assert np.array_equal(ex.pid, expected)
    if comm.Get_size() > 1:
        assert len(ex.pid) < 0.8 * r.n_particles
    for name in ("S", "U", "E", "G"):
        a, b = ex.gathered(name), alone.ex.gathered(name)
        assert np.abs(a - b).max() <= 1e-10 * max(np.abs(b).max(), 1e-300), name


def test_background_pressure_reaches_the_equation_of_state(comm):
    """numerics.sph.background_pressure = P0: the fluid starts at P = P0 plus the same disturbance
    as without it (eq 9 + P0, densities from its inverse). (P0 is not force-free where h varies:
    next to the particle it adds 0.016 m/s^2 at 500 Pa, 2.5e-5 of P0 / (rho h), measured.)"""
    runs = []
    for p0 in (0.0, 500.0):
        case = load_case_collective(CASES / "sps_water.toml", ["numerics.method=sph-dem", *QUIET,
                                                               f"numerics.sph.background_pressure={p0}"], comm)
        runs.append(SPHDEM(case, comm, build_effects(case)))
    plain, shifted = runs
    assert shifted.fluid.pbg == 500.0
    p, q = shifted.fluid.gather("p"), plain.fluid.gather("p")
    assert np.abs(p - q - 500.0).max() <= 1e-9 * 500.0
    assert np.abs(shifted.fluid.gather("rho") - plain.fluid.gather("rho")).max() <= 1e-12 * plain.fluid.rho0


def test_background_pressure_exerts_no_force_on_a_block_s_initial_state(comm):
    """P0 acts in the volume form (fesed/sph/fluid.py): at the start every particle has the volume
    dx^3, so P0 adds no acceleration, also across the block's edges where the superficial density
    jumps (eps 0.61-1 here). The density form m_b P0 (1/rho_a^2 + 1/rho_b^2) grad W, which P0 in
    the equation of state alone would give, pushes the edges at 4.9e-2 of P0 / (rho_f dx) (measured)."""
    from fesed.sph import fluid as sph_fluid

    acc = []
    for p0 in (0.0, 1000.0):
        case = load_case_collective(CASES / "cpb_060.toml", [*SMALL_BLOCK, f"numerics.sph.background_pressure={p0}"],
                                    comm)
        fl = SPHDEM(case, comm, build_effects(case)).fluid
        fl.rates()
        acc.append(fl.acc.copy())
    lo, hi = 0, fl.n_own
    scale = 1000.0 / (fl.rho0 * 2.5e-4)
    assert fl.eps[: fl.nf].min() < 0.65
    assert np.abs(acc[1][lo:hi] - acc[0][lo:hi]).max() <= 1e-12 * scale
    (fs, fi), _ = fl._lists
    density_form = np.zeros_like(fl.acc)
    sph_fluid._rates(0, fs, fi, fl.nf, fl.x, fl.u, fl.uw, fl.m, 1.0 / fl.rho, fl.h, 1.0 / fl.h,
                     fl.p / (fl.omega * fl.rho * fl.rho), fl.m / fl.rho, 0.0, fl.box, fl.per, fl.nu, fl.body,
                     fl.extra, density_form, False, np.zeros_like(fl.acc))
    assert np.abs(density_form[lo:hi] - acc[0][lo:hi]).max() >= 1e-2 * scale      # what the volume form avoids


def test_density_deviation_about_the_mean_ignores_a_uniform_offset(comm):
    """The run's density columns: the largest |rho/(eps rho_0) - 1|, the fluid's mean deviation
    (its mass over its intrinsic volume) and the largest deviation about that mean. Compressing
    all the fluid uniformly by 1e-5 (a uniform pressure, no force in a closed column) moves the
    first two by it and leaves the third as it was; each against the gathered fluid."""
    case = load_case_collective(CASES / "cpb_060.toml", SMALL_BLOCK, comm)
    sim = SPHDEM(case, comm, build_effects(case))
    fl = sim.fluid
    fl.rho[: fl.nf] *= 1.0 + np.linspace(1e-5, 4e-5, fl.nf)      # a non-uniform, compressed state
    rows = []
    for offset in (0.0, 1e-5):
        fl.rho[: fl.nf] *= 1.0 + offset
        rows.append(sim.row())
        rel = fl.gather("rho") / (fl.gather("eps") * fl.rho0) - 1.0
        m = fl.gather("m")
        mean = m.sum() / (fl.rho0 * (m / ((rel + 1.0) * fl.rho0)).sum()) - 1.0
        assert rows[-1] == pytest.approx((np.abs(rel).max(), mean, np.abs(rel - mean).max()), rel=1e-9, abs=1e-15)
    (dev0, mean0, about0), (dev1, mean1, about1) = rows
    assert abs(mean0) > 1e-6 and dev0 > 1e-5
    assert mean1 - mean0 == pytest.approx(1e-5, rel=1e-3)
    assert dev1 - dev0 == pytest.approx(1e-5, rel=0.1)
    assert about1 == pytest.approx(about0, rel=1e-4)


def test_conserved_volume_holds_the_fluid_s_volume(comm):
    """The mixture continuity's SPH sum lets the fluid's intrinsic volume sum m/rho_hat drift
    in a closed column (measured 7.7e-9 after 40 steps of the small cpb_060 block, its start-up);
    ``conserve_volume`` holds it to the second order of one step (measured 3e-11), it is in the
    checkpoint, and 2 ranks give the densities of 1 to round-off (the coupling's sums differ in
    their last bit already without it)."""
    drift, rhoi = {}, {}
    for conserve, comms in ((False, (comm,)), (True, (comm, MPI.COMM_SELF))):
        for c in comms:
            case = load_case_collective(CASES / "cpb_060.toml", [*SMALL_BLOCK, "numerics.sph.continuity=mixture",
                                                                 f"numerics.sph.conserve_volume={str(conserve).lower()}"], c)
            sim = SPHDEM(case, c, build_effects(case))
            fl = sim.fluid
            assert "seed scheme, continuity: mixture" + (", volume held" if conserve else ";") in sim.describe(40)

            def volume():
                return c.allreduce(float((fl.m[: fl.n_own] / fl.rhoi[: fl.n_own]).sum()))

            volume0, worst = volume(), 0.0
            for _ in range(40):
                sim.step(check=True)
                worst = max(worst, abs(volume() / volume0 - 1.0))
            drift[conserve] = worst
            rhoi[conserve, c is comm] = fl.gather("rhoi")
        if conserve:
            again = SPHDEM(case, c, build_effects(case)).fluid
            again.restore_state(fl.checkpoint_state())
            assert again._volume_target == fl._volume_target == pytest.approx(volume0, rel=1e-14)
    assert drift[False] > 3e-9
    assert drift[True] <= 1e-10
    assert np.allclose(rhoi[True, True], rhoi[True, False], rtol=1e-13, atol=0.0)


def test_a_block_s_default_sound_speed_damps_its_rebound(comm):
    """eps = 0.6: the rebound rule (fesed/sph/acoustics.py block_rebound) sets c; its damping ratio and
    period are those of the roots of s^2 + (k/R) s + k/M (numpy), and at the default c the ratio
    is BLOCK_DAMPING (20.2 m/s; at 7.69 m/s, zeta = 0.48, the block bounced, measured)."""
    from fesed.verification.references import settling_reference
    from fesed.sph.acoustics import BLOCK_DAMPING, block_rebound, sound_speed

    case = load_case_collective(CASES / "cpb_060.toml", ["numerics.method=sph-dem", *QUIET], comm)
    c = sound_speed(case, 1, 9.81)
    zeta, period = block_rebound(case, c)
    assert zeta == pytest.approx(BLOCK_DAMPING, rel=1e-12) and 19.0 < c < 21.5
    # the same oscillator from its parts, by its characteristic roots
    a, rf, rp = case.particles.arrangement, case.fluid.density, case.particles.density
    height = a.extent[2]
    gaps = (a.center[2] - height / 2, case.domain.size[2] - a.center[2] - height / 2)
    k = rf * 7.69**2 * sum(1 / g for g in gaps)
    mass = ((1 - a.porosity) * rp + a.porosity * rf) * height
    damper = (1 - a.porosity) * (rp - rf) * 9.81 * height / settling_reference(case)["terminal_velocity"]
    root = np.roots([1.0, k / damper, k / mass])[0]
    zeta_low, period_low = block_rebound(case, 7.69)
    assert zeta_low == pytest.approx(-root.real / abs(root), rel=1e-9) and zeta_low < 0.5
    assert period_low == pytest.approx(2 * np.pi / abs(root), rel=1e-9)


def test_default_background_pressure_is_ten_times_the_carried_pressure(comm):
    """cpb_060: the block's net weight over the cross-section, (1 - eps)(rho_p - rho_f) g H =
    23.5 Pa, so P0 = 235 Pa (a third of it under the mixture continuity); one particle in water:
    its net weight over 4 pi h^2 (h = 0.75 mm), so 1.1e-2 Pa."""
    from fesed.sph.acoustics import background_pressure

    block = load_case_collective(CASES / "cpb_060.toml", ["numerics.method=sph-dem", *QUIET], comm)
    a = block.particles.arrangement
    n = (a.extent[0] * a.extent[1] * a.extent[2]) * (1 - a.porosity) / (np.pi / 6 * block.particles.diameter**3)
    expect = 10 * (1 - a.porosity) * (2500.0 - 1000.0) * 9.81 * a.extent[2]
    assert background_pressure(block, n, 9.81) == pytest.approx(expect, rel=1e-9) and 230 < expect < 240
    mixture = load_case_collective(CASES / "cpb_060.toml", ["numerics.method=sph-dem", *QUIET,
                                                            "numerics.sph.continuity=mixture"], comm)
    assert background_pressure(mixture, n, 9.81) == pytest.approx(expect / 3, rel=1e-9)     # 78.5 Pa
    single = load_case_collective(CASES / "sps_water.toml", ["numerics.method=sph-dem", *QUIET], comm)
    h = 1.5 * single.sph_spacing
    net = np.pi / 6 * 1e-4**3 * (2500.0 - 1000.0) * 9.81
    assert background_pressure(single, 1, 9.81) == pytest.approx(10 * net / (4 * np.pi * h * h), rel=1e-9)
    fixed = load_case_collective(CASES / "sps_water.toml", ["numerics.method=sph-dem", *QUIET,
                                                            "numerics.sph.background_pressure=0"], comm)
    assert background_pressure(fixed, 1, 9.81) == 0.0


def test_a_block_s_default_sound_speed_crosses_its_closed_column_within_0_3_tau_p(comm):
    """Default c for a block in a closed column: L_z / (0.3 tau_p) (12.8 m/s for cpb_080; the
    general rule gives 1.08 m/s, at which the block's velocity swung between 0.55 and 2.35 times
    eq 20, and 7.69 m/s, 0.5 tau_p, left a swing of +-4 % at eps 0.8 and +-12 % at 0.7)."""
    from fesed.physics.settling import relaxation_time
    from fesed.sph.acoustics import sound_speed

    case = load_case_collective(CASES / "cpb_080.toml", ["numerics.method=sph-dem", *QUIET], comm)
    tau = relaxation_time(case.particles.diameter, case.particles.density, case.fluid.viscosity)
    assert sound_speed(case, 24389, 9.81) == pytest.approx(case.domain.size[2] / (0.3 * tau), rel=1e-12)
    single = load_case_collective(CASES / "sps_water.toml", ["numerics.method=sph-dem", *QUIET], comm)
    assert sound_speed(single, 1, 9.81) < 1.0                      # not a block: the general rule


def test_a_periodic_z_column_needs_fluid_inertia_in_dem_cfd_and_sph(comm):
    from fesed.config import CaseError

    case = load_case_collective(CASES / "sps_air_two_way.toml", ["numerics.method=dem-cfd"], comm)
    assert case.domain.periodic[2] and case.has("fluid_inertia")          # runs: tests/test_two_way.py
    with pytest.raises(CaseError, match="periodic in z needs the fluid_inertia"):
        load_case_collective(CASES / "sps_air_two_way.toml", ["numerics.method=dem-cfd", "effects.fluid_inertia=false"],
                             comm)
    with pytest.raises(CaseError, match="fluid_inertia"):
        load_case_collective(CASES / "sps_water.toml", ["numerics.method=sph-dem", "effects.fluid_inertia=false"], comm)


def test_a_block_s_terminal_velocity_averages_its_acoustic_swing_out(comm):
    """A block's velocity swings about its plateau with about the column's acoustic period
    2 L_z / c (fesed/sph/acoustics.py block_acoustic_period); the plateau mean over that period
    removes a swing of +-10 %, the last 10 % of a 4 ms run does not (measured: +9.2 % there
    at eps = 0.7, c = 7.93 m/s, where the mean after 3 ms was +2.0 %)."""
    from fesed.runs.recorder import plateau_mean
    from fesed.sph.acoustics import block_acoustic_period, sound_speed

    case = load_case_collective(CASES / "cpb_070.toml", ["numerics.method=sph-dem", *QUIET], comm)
    c = sound_speed(case, 1, 9.81)
    period = block_acoustic_period(case, c)
    assert period == pytest.approx(2 * 6e-3 / c, rel=1e-12) and 0.9e-3 < period < 1.0e-3
    single = load_case_collective(CASES / "sps_water.toml", ["numerics.method=sph-dem", *QUIET], comm)
    assert block_acoustic_period(single, 0.1) is None
    t = np.linspace(0.0, 4e-3, 801)
    v = 1.0 + 0.1 * np.sin(2 * np.pi * t / period + 0.7)
    mean, spread, span = plateau_mean(t, v, period)
    assert span == pytest.approx(period) and abs(mean - 1.0) < 2e-3 and spread == pytest.approx(0.2, rel=1e-3)
    tenth, _, span = plateau_mean(t, v)
    assert span == pytest.approx(4e-4) and abs(tenth - 1.0) > 0.02
    assert plateau_mean(t, v, 1e-4)[2] == pytest.approx(4e-4)            # never shorter than the tenth
    assert plateau_mean(t, v, 1.0)[2] == pytest.approx(4e-3)             # never longer than the run


def test_the_transport_scheme_takes_its_own_background_pressure(comm):
    """numerics.sph.scheme = "transport": P_0 defaults to TRANSPORT_FACTOR rho_f c^2 (3.06e4 Pa for
    the eps 0.6 block at c = 20.2 m/s), the fluid moves its particles with it, and the advisor says
    where it acts."""
    from fesed.advisor import advise
    from fesed.sph.acoustics import TRANSPORT_FACTOR, background_pressure, sound_speed

    case = load_case_collective(CASES / "cpb_060.toml", ["numerics.method=sph-dem", *QUIET,
                                                         "numerics.sph.scheme=transport"], comm)
    c = sound_speed(case, 1, 9.81)
    assert background_pressure(case, 1, 9.81) == pytest.approx(TRANSPORT_FACTOR * 1000.0 * c * c, rel=1e-12)
    assert c == pytest.approx(20.2, rel=0.01)
    finding = next(f for f in advise(case) if f.quantity == "background_pressure")
    assert "transport velocity only" in finding.message


def test_background_on_particles_gives_the_particles_the_fluid_s_background_force(comm):
    """``background_on_particles``: the fluid's P0 volume-form acceleration is kept in ``shift``
    under the seed's scheme (acc with P0 less acc without it, to round-off), and the particles'
    pressure gradient becomes the least-squares fit less the Shepard average of rho a_0 (brute
    force over the gathered fluid, on any ranks: the ghosts' a_0 are refreshed). The fluid's
    volumes are made unequal (masses x 1 +- 5 %), where P0 pushes; eq 8 stays equal and opposite."""
    from fesed.sph import fluid as sph_fluid
    from fesed.sph import kernel

    case = load_case_collective(CASES / "cpb_060.toml", [*SMALL_BLOCK, "numerics.sph.continuity=mixture",
                                                         "numerics.sph.background_pressure=1000",
                                                         "numerics.sph.background_on_particles=true"], comm)
    sim = SPHDEM(case, comm, build_effects(case))
    fl, ex = sim.fluid, sim.ex
    fl.m[: fl.nf] *= 1.0 + 0.05 * np.sin(1.7 * fl.gid[: fl.nf])
    fl.rates()
    (fs, fi), _ = fl._lists
    without = np.zeros_like(fl.acc)
    sph_fluid._rates(0, fs, fi, fl.nf, fl.x, fl.u, fl.uw, fl.m, 1.0 / fl.rho, fl.h, 1.0 / fl.h,
                     (fl.p - fl.pbg) / (fl.omega * fl.rho * fl.rho), fl.m / fl.rho, 0.0, fl.box, fl.per, fl.nu,
                     fl.body, fl.extra, without, False, np.zeros_like(fl.acc))
    own = fl.n_own
    scale = 1000.0 / (fl.rho0 * 2.5e-4)
    assert np.abs(fl.shift[:own]).max() >= 1e-3 * scale                   # unequal volumes: P0 pushes
    assert np.abs(fl.acc[:own] - without[:own] - fl.shift[:own]).max() <= 1e-10 * np.abs(fl.acc[:own]).max()

    ex.sample()
    g_on = ex.gathered("G")
    ex.background = False
    ex.sample()
    g_off = ex.gathered("G")
    ex.background = True
    x, m, rho, h, a0 = (fl.gather(k) for k in ("x", "m", "rho", "h", "shift"))
    X = fl.slabs.gather(ex.pid[ex.mine], ex.X[ex.mine], sim.n_particles)
    box = np.asarray(fl.box)
    expected = np.zeros_like(X)
    for j, xj in enumerate(X):
        d = x - xj
        d[:, :2] -= box[:2] * np.round(d[:, :2] / box[:2])
        r = np.linalg.norm(d, axis=1)
        w = m / rho * np.array([kernel.w(ri, hi) if ri < 2 * hi else 0.0 for ri, hi in zip(r, h)])
        expected[j] = (w[:, None] * rho[:, None] * a0).sum(axis=0) / w.sum()
    assert np.abs(expected).max() >= 1e-3 * 1000.0 / 2.5e-4
    assert np.abs((g_off - g_on) - expected).max() <= 1e-9 * np.abs(expected).max()
    for _ in range(5):
        sim.step(check=True)
    assert sim.imbalance <= 1e-10


def test_background_lift_script_sums_the_fluid_s_background_force(comm):
    """scripts/background_lift.py recomputes P0's volume-form acceleration from a checkpoint's
    rows (all particles on one process, by the fluid's own kernel); on unequal volumes (masses
    x 1 +- 5 %) it equals the fluid's ``shift`` on any ranks to round-off."""
    import importlib.util

    from tests.conftest import REPO

    spec = importlib.util.spec_from_file_location("background_lift", REPO / "scripts" / "background_lift.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    case = load_case_collective(CASES / "cpb_060.toml", [*SMALL_BLOCK, "numerics.sph.background_pressure=1000"], comm)
    fl = SPHDEM(case, comm, build_effects(case)).fluid
    fl.m[: fl.nf] *= 1.0 + 0.05 * np.sin(1.7 * fl.gid[: fl.nf])
    fl.refresh(("m",))
    fl.rates()
    rows = {k: np.concatenate([fl.gather(k), fl.gather(k, walls=True)]) for k in ("x", "m", "rho", "h")}
    acc = script.background_acceleration(rows["x"], rows["m"], rows["rho"], rows["h"], fl.box, fl.per, 1000.0,
                                         fl.n_fluid)
    shift = fl.gather("shift")
    assert np.abs(shift).max() >= 1e-3 * 1000.0 / (fl.rho0 * 2.5e-4)
    assert np.abs(acc - shift).max() <= 1e-9 * np.abs(shift).max()
