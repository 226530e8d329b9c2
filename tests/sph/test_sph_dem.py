"""Two-way SPH-DEM on the seed's single-particle cases: the same case files as DEM-CFD with
``numerics.method = "sph-dem"``; terminal velocity against seed eq 18, exchange balance, ranks."""

import numpy as np
import pytest
from mpi4py import MPI

from fesed.effects import build_effects
from fesed.parallel import load_case_collective
from fesed.run import run_case
from fesed.sph_run import SPHDEM

from tests.conftest import CASES

QUIET = ["output.xdmf=false", "output.progress_interval=0"]


def run(comm, tmp_path_factory, name, extra=()):
    out = comm.bcast(str(tmp_path_factory.mktemp(name)) if comm.Get_rank() == 0 else None)
    case = load_case_collective(CASES / f"{name}.toml", ["numerics.method=sph-dem", *QUIET, *extra], comm)
    return run_case(case, comm, out=out, log=lambda *a, **k: None)


@pytest.mark.parametrize("name", ["sps_water", "sps_water_glycerol"])
def test_single_particle_two_way_within_1_percent(comm, tmp_path_factory, name):
    """h = 0.75 mm = 7.5 d: coarser than 2 d (the SPH-DEM paper's claim); measured 0.37 % (water),
    0.41 % (water-glycerol)."""
    s = run(comm, tmp_path_factory, name)
    d = s["diagnostics"]
    assert d["method"].startswith("sph-dem") and s["counters"]["fluid_solves"] == d["fluid_steps"] > 0
    assert d["smoothing_length"] > 2 * 1e-4
    assert d["on_plateau"]
    assert d["terminal_velocity_error"] <= 0.01
    assert d["momentum_exchange_imbalance"] <= 1e-10
    assert d["porosity_floored_particles"] == 0


@pytest.mark.slow
def test_air_two_way_within_1_percent(comm, tmp_path_factory):
    """Periodic column, hydrostatic gradient balancing fluid + particle weight; measured 0.80 %
    in 177 s on 1 rank."""
    d = run(comm, tmp_path_factory, "sps_air_two_way")["diagnostics"]
    assert d["terminal_velocity_error"] <= 0.01 and d["momentum_exchange_imbalance"] <= 1e-10


def test_two_ranks_equal_one(comm):
    case = load_case_collective(CASES / "sps_water.toml", ["numerics.method=sph-dem", *QUIET], comm)
    effects = build_effects(case)
    runs = [SPHDEM(case, c, effects) for c in (comm, MPI.COMM_SELF)]
    for _ in range(15):
        for r in runs:
            r.step(check=True)
    a, b = runs
    assert np.array_equal(a.fluid.u, b.fluid.u) and np.array_equal(a.fluid.rho, b.fluid.rho)
    va, vb = a.sim.gather(("pid", "v"))["v"], b.sim.gather(("pid", "v"))["v"]
    assert np.abs(va - vb).max() <= 1e-12 * np.abs(vb).max()
    assert a.imbalance <= 1e-10


def test_block_exchange_is_equal_and_opposite(comm):
    """A block of 384 particles in a coarse column: sum of eq 8 on the fluid = - sum on particles."""
    case = load_case_collective(CASES / "cpb_080.toml", [
        "numerics.method=sph-dem", *QUIET, "domain.size=[2e-3, 2e-3, 3e-3]",
        "particles.arrangement.center=[1e-3, 1e-3, 1.5e-3]", "particles.arrangement.extent=[2e-3, 2e-3, 1e-3]",
        "numerics.sph.spacing=2.5e-4", "numerics.sph.sound_speed=5"], comm)
    r = SPHDEM(case, comm, build_effects(case))
    for _ in range(20):
        r.step(check=True)
    resid, scale = r.ex.balance()
    assert scale > 0 and np.abs(resid).max() <= 1e-10 * scale
    assert r.imbalance <= 1e-10
    assert np.all(np.isfinite(r.fluid.u))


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
    nf = shifted.fluid.nf
    assert shifted.fluid.pbg == 500.0
    assert np.abs(shifted.fluid.p[:nf] - plain.fluid.p[:nf] - 500.0).max() <= 1e-9 * 500.0
    assert np.abs(shifted.fluid.rho[:nf] - plain.fluid.rho[:nf]).max() <= 1e-12 * plain.fluid.rho0


def test_a_block_s_default_sound_speed_crosses_its_closed_column_within_half_tau_p(comm):
    """Default c for a block in a closed column: 2 L_z / tau_p (7.69 m/s for cpb_080; the general
    rule gives 1.08 m/s, at which the block's velocity swung between 0.55 and 2.35 times eq 20)."""
    from fesed.analytic import relaxation_time
    from fesed.sph_run import sound_speed

    case = load_case_collective(CASES / "cpb_080.toml", ["numerics.method=sph-dem", *QUIET], comm)
    tau = relaxation_time(case.particles.diameter, case.particles.density, case.fluid.viscosity)
    assert sound_speed(case, 24389, 9.81) == pytest.approx(2 * case.domain.size[2] / tau, rel=1e-12)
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
