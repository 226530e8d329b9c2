"""Packed beds with fluid flowing through them: the solved pressure drop against the Ergun
equation and against each dense drag law's own prediction for a uniform bed; fixed particles
stay where they are; the inlet's schedule; the bed formulas themselves."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from fesed.config.schema import Domain
from fesed.parallel import load_case_collective
from fesed.physics import beds
from fesed.physics.inflow import superficial_velocity
from fesed.runs.case import run_case

from tests.conftest import CASES

QUIET = ["output.xdmf=false", "output.progress_interval=0"]
#: the first two levels of cases/packed_bed.toml (Re_p 0.1 and 1), two steps each, in a column of
#: half the width (the bed spans the periodic cross-section: the flow is one-dimensional either way)
SHORT = ["numerics.t_end=4e-4", "domain.size=[5e-4, 5e-4, 3e-3]", "particles.arrangement.center=[2.5e-4, 2.5e-4, 1.5e-3]",
         "particles.arrangement.extent=[5e-4, 5e-4, 1.5e-3]"]
RHO, MU, D = 1000.0, 8.9e-4, 1.0e-4


def bed(comm, shared_tmp, sets, name):
    case = load_case_collective(CASES / "packed_bed.toml", [*QUIET, *sets], comm)
    out = run_case(case, comm, out=str(shared_tmp(name)), log=lambda *a, **k: None)
    return out["diagnostics"]


def test_packed_bed_pressure_drop_is_ergun(comm, shared_tmp):
    d = bed(comm, shared_tmp, SHORT, "bed_short")["packed_bed"]
    assert [round(r["reynolds"], 6) for r in d["levels"]] == [0.1, 1.0]
    for r in d["levels"]:
        assert r["error_ergun"] < 0.02, r            # the 2 %; measured 0.2 % and 0.09 %
        assert r["drag_law"] == pytest.approx(r["ergun"], rel=1e-12)
    # dP A + the fluid's own stress on its ends (the inlet's consistent reaction, the outlet's
    # pressure) = the fluid's force on the bed (drag + pressure force; no walls in the periodic
    # column): measured 8e-16; the end friction alone is 1.2e-6 of dP here
    assert d["momentum_balance_max"] < 1e-10
    assert all(abs(r["end_friction"]) < 1e-5 * r["pressure_drop"] for r in d["levels"])


@pytest.mark.slow   # the whole sweep, Re_p 0.1-20, for three dense laws: about 1 min on 2 ranks
@pytest.mark.parametrize("law", ["ergun", "beetstra", "koch_hill"])
def test_packed_bed_follows_its_drag_law_from_re_0_1_to_20(comm, shared_tmp, law):
    d = bed(comm, shared_tmp, [f"effects.drag.law='{law}'"], f"bed_{law}")["packed_bed"]
    assert len(d["levels"]) == 5
    for r in d["levels"]:
        assert r["error"] < 0.02, r
        if law != "ergun":        # Carman-Kozeny, not Ergun, in creeping flow: 20 % above it (docs/physics.md)
            assert 0.9 < r["pressure_drop"] / r["ergun"] < 1.3, r


def test_drag_law_gradient_of_ergun_is_the_ergun_equation():
    for u in (1e-4, 1e-2, 0.3):
        for eps in (0.4, 0.6, 0.79):
            assert beds.drag_law_pressure_gradient("ergun", u, eps, D, RHO, MU) == pytest.approx(
                beds.ergun_pressure_gradient(u, eps, D, RHO, MU), rel=1e-13)
    # Ergun's numbers by hand: eps 0.5, U 1 cm/s: 150 mu 0.25 U/(0.125 d^2) + 1.75 rho 0.5 U^2/(0.125 d)
    assert beds.ergun_pressure_gradient(0.01, 0.5, D, RHO, MU) == pytest.approx(
        150 * MU * 0.25 * 0.01 / (0.125 * D**2) + 1.75 * RHO * 0.5 * 1e-4 / (0.125 * D), rel=1e-14)
    assert beds.buoyant_weight_per_area(0.6, 0.01, 2500, 1000, 9.81) == pytest.approx(1500 * 0.4 * 9.81 * 0.01)


def test_flow_schedule_and_ramp():
    steps = Domain(bottom="inlet", top="outlet", flow_schedule=((0.0, 0.0), (1.0, 0.01), (1.0, 0.02), (2.0, 0.02)))
    assert [superficial_velocity(steps, t) for t in (0.0, 0.5, 0.999999, 1.0, 1.5, 9.0)] == pytest.approx(
        [0.0, 0.005, 0.00999999, 0.02, 0.02, 0.02])
    ramp = Domain(bottom="inlet", top="outlet", flow_velocity=0.04, flow_ramp=2.0)
    assert [superficial_velocity(ramp, t) for t in (0.0, 1.0, 2.0, 3.0)] == pytest.approx([0.0, 0.02, 0.04, 0.04])
    held = Domain(bottom="inlet", top="outlet", flow_velocity=0.04)
    assert superficial_velocity(held, 0.0) == 0.04


def test_fixed_particles_do_not_move_and_feel_their_forces(comm):
    """Under gravity and a drag toward a moving fluid, fixed spheres keep their place and rest;
    a free sphere beside them falls as it would alone."""
    from fesed.dem.simulation import DEMConfig, DEMSimulation
    from fesed.physics.body_forces import Gravity

    box = (1e-3, 1e-3, 4e-3)
    sim = DEMSimulation(comm, DEMConfig(box=box, periodic=(True, True, True), dt=1e-5), body_forces=[Gravity(SimpleNamespace(g=9.81), None)])
    pos = np.array([[2e-4, 2e-4, 1e-3], [7e-4, 7e-4, 2e-3], [5e-4, 5e-4, 3e-3]])
    sim.add_particles(pos, 1e-4, 2500.0, velocities=np.full((3, 3), 1e-3), fixed=[True, False, True])
    sim.setup()
    sim.step(1000)
    out = sim.gather(("pid", "x", "v"))
    np.testing.assert_array_equal(out["x"][[0, 2]], pos[[0, 2]])
    np.testing.assert_array_equal(out["v"][[0, 2]], 0.0)
    t = 1000 * 1e-5
    assert out["x"][1, 2] == pytest.approx(pos[1, 2] + 1e-3 * t - 0.5 * 9.81 * t**2, rel=1e-9)
    assert math.isfinite(sim.kinetic_energy())


def test_fluidised_bed_analysis_reads_umf_off_an_ergun_curve():
    """Samples made from Ergun's packed branch up to the buoyant weight, then the weight held:
    the report finds Ergun's U_mf back (to the fit's round-off) and dP / W = 1 above it."""
    from fesed.config import parse_case
    from fesed.verification.beds import fluidised_bed_report

    case = parse_case((CASES / "fluidised_bed.toml").read_text(), file="fluidised_bed.toml")
    p, f, g = case.particles, case.fluid, 9.81
    eps, height, n = 0.42, 1.0e-3, 1000
    weight = n * math.pi / 6 * p.diameter**3 * (p.density - f.density) * g / 1e-6
    umf = beds.minimum_fluidisation_velocity(eps, p.diameter, p.density, f.density, f.viscosity, g)
    assert beds.ergun_pressure_gradient(umf, eps, p.diameter, f.density, f.viscosity) == pytest.approx(
        (p.density - f.density) * (1 - eps) * g, rel=1e-12)
    t = np.linspace(0.0, 0.6, 151)
    u = np.interp(t, [0.0, 0.1, 0.3, 0.4, 0.6], [0.0, 0.0, 0.025, 0.025, 0.0])
    packed_height = n * math.pi / 6 * p.diameter**3 / (1e-6 * (1 - eps))
    dp = np.minimum(beds.ergun_pressure_gradient(u, eps, p.diameter, f.density, f.viscosity) * packed_height, weight)
    rows = np.stack([t, u, dp, np.full_like(t, packed_height), np.full_like(t, eps), np.zeros_like(t)], 1)
    out = fluidised_bed_report(case, rows, n, rank=1)["fluidised_bed"]
    assert out["minimum_fluidisation_predicted"] == pytest.approx(umf, rel=1e-12)
    assert out["minimum_fluidisation_measured"] == pytest.approx(umf, rel=1e-6)
    assert out["pressure_drop_over_weight"] == pytest.approx(1.0, rel=1e-12)
    assert height > 0


def test_held_plateaus_of_schedules_ramps_and_one_velocity():
    """The held flow levels a bed is judged at: a schedule's pairs at one value (a held level
    that runs on past the last point to the end), a ramp's end to the end, the whole run."""
    from fesed.verification.beds import held_plateaus

    staircase = Domain(size=(1e-3, 1e-3, 4e-3), periodic=(True, True, False), bottom="inlet", top="outlet",
                       flow_schedule=((0.0, 0.0), (0.1, 0.0), (0.1, 1e-3), (0.3, 1e-3), (0.31, 2e-3), (0.5, 2e-3)))
    assert held_plateaus(staircase, 0.6) == [(0.1, 0.3, 1e-3), (0.31, 0.6, 2e-3)]
    assert held_plateaus(staircase, 0.2) == [(0.1, 0.2, 1e-3)]
    ramp = Domain(size=(1e-3, 1e-3, 4e-3), periodic=(True, True, False), bottom="inlet", top="outlet",
                  flow_velocity=2e-3, flow_ramp=0.1)
    assert held_plateaus(ramp, 0.5) == [(0.1, 0.5, 2e-3)]
    held = Domain(size=(1e-3, 1e-3, 4e-3), periodic=(True, True, False), bottom="inlet", top="outlet",
                  flow_velocity=2e-3)
    assert held_plateaus(held, 0.5) == [(0.0, 0.5, 2e-3)]


def test_expansion_report_reads_each_levels_porosity_off_its_last_third():
    """Samples of cases/bed_expansion.toml's three levels whose porosity relaxes to
    Richardson-Zaki's at each, from the level before, with a time constant of a tenth of the
    hold: the report finds each level's (U/v_t)^(1/n) back to the relaxation left in its last
    third (below 1e-3), and dP / W = 1."""
    from fesed.config import parse_case
    from fesed.physics import settling
    from fesed.verification.beds import expansion_report, held_plateaus

    case = parse_case((CASES / "bed_expansion.toml").read_text(), file="bed_expansion.toml")
    p, f, g, n = case.particles, case.fluid, 9.81, 765
    args = (p.diameter, p.density, f.density, f.viscosity, g)
    vt = settling.terminal_velocity("di_felice", *args)
    n_rz = beds.richardson_zaki_exponent(settling.reynolds_number(vt, p.diameter, f.density, f.viscosity))
    t = np.arange(0.0, case.numerics.t_end + 1e-9, 3.12e-3)
    u = np.array([superficial_velocity(case.domain, s) for s in t])
    eps = np.full_like(t, 0.70)
    for t0, t1, level in held_plateaus(case.domain, t[-1]):
        inside = (t >= t0) & (t <= t1)
        start = eps[np.flatnonzero(inside)[0] - 1] if t0 > 0 else 0.70
        eps[inside] = (level / vt) ** (1 / n_rz) + (start - (level / vt) ** (1 / n_rz)) * np.exp(-(t[inside] - t0) / (0.1 * (t1 - t0)))
    weight = n * math.pi / 6 * p.diameter**3 * (p.density - f.density) * g / 1e-6
    rows = np.stack([t, u, np.full_like(t, weight), np.zeros_like(t), eps, np.zeros_like(t)], 1)
    out = expansion_report(case, rows, n, rank=1)["bed_expansion"]
    assert [r["superficial_velocity"] for r in out["levels"]] == [1.781e-3, 2.537e-3, 3.520e-3]
    assert [round(r["porosity_richardson_zaki"], 2) for r in out["levels"]] == [0.72, 0.78, 0.84]
    assert out["error_richardson_zaki_max"] < 1e-3
    assert all(r["pressure_drop_over_weight"] == pytest.approx(1.0, rel=1e-12) for r in out["levels"])


@pytest.mark.slow   # 3.6 s of a water bed at three flow levels: about 22 minutes on 2 ranks
def test_bed_expansion_follows_richardson_zaki(comm, shared_tmp):
    """cases/bed_expansion.toml: at each of three held flow levels the free bed's porosity (the
    last third of the level) is Richardson-Zaki's, with the Di Felice law's own v_t and n = 4.42,
    within 5 %, and its pressure drop the buoyant weight per area within 2 %; no particle lost."""
    d = run_case(load_case_collective(CASES / "bed_expansion.toml", QUIET, comm), comm,
                 out=str(shared_tmp("expansion")), log=lambda *a, **k: None)["diagnostics"]
    assert d["particles"] == 765
    levels = d["bed_expansion"]["levels"]
    assert len(levels) == 3
    for r in levels:
        assert abs(r["error_richardson_zaki"]) < 0.05
        assert abs(r["pressure_drop_over_weight"] - 1) < 0.02
    assert levels[0]["bed_porosity"] < levels[1]["bed_porosity"] < levels[2]["bed_porosity"]


@pytest.mark.slow   # 1000 spheres poured and fluidised in air, 0.6 s: about 15 minutes on 2 ranks
def test_fluidised_bed_holds_its_weight_above_umf(comm, shared_tmp):
    d = run_case(load_case_collective(CASES / "fluidised_bed.toml", QUIET, comm), comm,
                 out=str(shared_tmp("fluidised")), log=lambda *a, **k: None)["diagnostics"]
    bed = d["fluidised_bed"]
    assert d["particles"] == 1000                                   # none lost
    assert abs(bed["pressure_drop_over_weight"] - 1) < 0.02
    assert abs(bed["minimum_fluidisation_measured"] / bed["minimum_fluidisation_predicted"] - 1) < 0.10


def settle(comm, shared_tmp, count, sets=()):
    case = load_case_collective(CASES / "hindered_settling.toml",
                                [*QUIET, f"particles.arrangement.count={count}", *sets], comm)
    return run_case(case, comm, out=str(shared_tmp(f"settle_{count}")), log=lambda *a, **k: None)["diagnostics"]


def test_suspension_settles_at_its_drag_laws_mean_field(comm, shared_tmp):
    """Solid fraction 0.2 over 5 relaxation times (the velocity is within 0.1 % of its plateau
    after 4), on a mesh of 0.5 mm: the suspension's hindered velocity is the Di Felice mean
    field (seed eq 20 at its porosity) within 1 % (measured 0.2 %), and Richardson-Zaki's within
    10 % (4.0 %)."""
    d = settle(comm, shared_tmp, 765, ["numerics.t_end=7.8e-3", "numerics.cell_size=5e-4"])["hindered_settling"]
    assert d["porosity"] == pytest.approx(1 - 765 * math.pi / 6 * 1e-12 / 2e-9, rel=1e-12)
    assert d["error_mean_field"] < 0.01
    assert d["error_richardson_zaki"] < 0.10


@pytest.mark.slow   # three suspensions over 10 relaxation times: about 2 min on 2 ranks
@pytest.mark.parametrize("count", [382, 765, 1146])
def test_hindered_settling_follows_richardson_zaki(comm, shared_tmp, count):
    d = settle(comm, shared_tmp, count)["hindered_settling"]
    assert d["error_richardson_zaki"] < 0.10                      # measured 3.2 / 4.1 / 4.0 %
    assert d["error_mean_field"] < 0.01                           # measured 0.35 / 0.06 / 0.02 %
    assert d["hindered_velocity_spread"] < 0.01 * d["hindered_velocity"]


@pytest.mark.parametrize("count", [382, pytest.param(765, marks=pytest.mark.slow)])
def test_sph_suspension_settles_within_15_percent_of_richardson_zaki(comm, shared_tmp, count):
    """SPH-DEM, the same periodic suspension: within 15 % of Richardson-Zaki at solid fraction
    0.1 and 0.2 (measured 5.2 / 4.7 % over 10 relaxation times), and of the Di Felice mean field
    within 5 % (2.3 / 0.45 %): the kernel porosity of eq 4 at h = 2.1 d is the suspension's to a
    few per cent. The default run stops at 5 relaxation times (within 0.1 % of the plateau)."""
    sets = ["numerics.method='sph-dem'"] + (["numerics.t_end=7.8e-3"] if count == 382 else [])
    d = settle(comm, shared_tmp, count, sets)["hindered_settling"]
    assert d["error_richardson_zaki"] < 0.15
    assert d["error_mean_field"] < 0.05


def settle_closed(comm, shared_tmp, sets, name):
    case = load_case_collective(CASES / "hindered_settling_closed.toml", [*QUIET, *sets], comm)
    return run_case(case, comm, out=str(shared_tmp(name)), log=lambda *a, **k: None)["diagnostics"]["hindered_settling"]


#: half the closed column (1.5 mm, 286 spheres: solid fraction 0.1) over 5 relaxation times
CLOSED_SHORT = ["domain.size=[1e-3, 1e-3, 1.5e-3]", "particles.arrangement.count=286",
                "particles.arrangement.region_max=[1e-3, 1e-3, 1.45e-3]", "numerics.t_end=7.8e-3"]


@pytest.mark.parametrize("method, sets", [pytest.param("dem-cfd", CLOSED_SHORT, id="dem-cfd-1.5mm"),
                                          pytest.param("dem-cfd", [], id="dem-cfd", marks=pytest.mark.slow),
                                          pytest.param("sph-dem", [], id="sph-dem", marks=pytest.mark.slow)])
def test_closed_column_suspension_settles_at_richardson_zaki(comm, shared_tmp, method, sets):
    """The closed column: no volume flux through any height, so U_s is minus the particles' mean
    velocity in the middle of the column. Within 10 % (DEM-CFD) and 15 % (SPH-DEM) of
    Richardson-Zaki at solid fraction 0.1 (measured 1.1 % and 1.4 % in the 3 mm column over
    10 tau_p), and within 5 % of the Di Felice mean field (1.8 % and 4.2 %): the walls slow it."""
    d = settle_closed(comm, shared_tmp, [f"numerics.method='{method}'", *sets], f"closed_{method}_{len(sets)}")
    assert d["porosity"] == pytest.approx(0.9, abs=2e-3)
    assert d["error_richardson_zaki"] < (0.10 if method == "dem-cfd" else 0.15)
    assert d["error_mean_field"] < 0.05


#: half the fluidised column (1 mm, 383 spheres: the same porosity) over 3 relaxation times
FLUIDISED_SHORT = ["domain.size=[1e-3, 1e-3, 1e-3]", "particles.arrangement.count=383",
                   "particles.arrangement.region_max=[1e-3, 1e-3, 9.5e-4]", "numerics.t_end=4.7e-3"]


@pytest.mark.parametrize("sets", [pytest.param(FLUIDISED_SHORT, id="1mm"), pytest.param([], id="2mm", marks=pytest.mark.slow)])
def test_driven_fluidised_bed_carries_its_weight_by_both_methods(comm, shared_tmp, sets):
    """cases/fluidised_bed_driven.toml: the bed fills the driven column at the porosity whose
    mean-field velocity is the held U. The pressure drop is its buoyant weight per area within
    2 % (measured 0.9997 DEM-CFD, 0.9982 SPH-DEM over the last 30 % of 10 tau_p), SPH-DEM's
    within 5 % of DEM-CFD's (0.15 %), and the bed keeps its porosity within 5 %."""
    def run(method):
        case = load_case_collective(CASES / "fluidised_bed_driven.toml", [*QUIET, f"numerics.method='{method}'", *sets],
                                    comm)
        out = run_case(case, comm, out=str(shared_tmp(f"fluidised_{method}_{len(sets)}")), log=lambda *a, **k: None)
        return out["diagnostics"]["fluidised_bed"]

    fem, sph = run("dem-cfd"), run("sph-dem")
    for d in (fem, sph):
        assert abs(d["pressure_drop_over_weight"] - 1) < 0.02
        assert abs(d["bed_porosity"] / d["porosity_mean_field"] - 1) < 0.05
    assert abs(sph["pressure_drop_over_weight"] / fem["pressure_drop_over_weight"] - 1) < 0.05


def driven(comm, shared_tmp, sets, name):
    case = load_case_collective(CASES / "packed_bed_driven.toml", [*QUIET, *sets], comm)
    return run_case(case, comm, out=str(shared_tmp(name)), log=lambda *a, **k: None)["diagnostics"]["packed_bed"]


@pytest.mark.parametrize("levels", [pytest.param(1, id="Re_0.1"), pytest.param(3, id="Re_0.1-5", marks=pytest.mark.slow)])
def test_driven_column_packed_bed_by_both_methods(comm, shared_tmp, levels):
    """The column periodic in z, held at the flow of cases/packed_bed_driven.toml by its mean
    pressure gradient, the bed uniform: DEM-CFD's pressure drop is the Ergun equation to the
    solver's tolerance (its cell porosity is the lattice's, its velocity U/eps everywhere) with
    dP A = the force on the bed; SPH-DEM's within 5 % of DEM-CFD's (measured 6e-8 at h = 2.2 d;
    23 % low at h = 0.7 d, where the kernel porosity is grainy)."""
    sets = [] if levels == 3 else ["numerics.t_end=1.2e-3"]
    fem = driven(comm, shared_tmp, sets, f"driven_fem_{levels}")
    sph = driven(comm, shared_tmp, [*sets, "numerics.method='sph-dem'"], f"driven_sph_{levels}")
    assert len(fem["levels"]) == len(sph["levels"]) == levels
    for a, b in zip(fem["levels"], sph["levels"]):
        assert a["error_ergun"] < 1e-6 and a["momentum_balance"] < 1e-6
        assert abs(b["pressure_drop"] / a["pressure_drop"] - 1) < 0.05
        assert b["momentum_balance"] < 1e-3


def test_one_way_particle_in_upflow_follows_its_exact_motion(comm):
    """cases/upflow_particle.toml one-way: the sphere in the undisturbed upflow U (Stokes drag,
    buoyancy) obeys m dv/dt = -(m - m_f) g + 3 pi mu d (U - v), whose exact solution is
    v = (U - v_t)(1 - e^(-t/tau)), z = z0 + (U - v_t)(t - tau (1 - e^(-t/tau))). The DEM's drag
    update is exact for a frozen fluid velocity: the velocity matches to round-off (measured
    1e-14), the position to the first-order drift x += v dt of a step dt = tau/100 (measured
    2.5e-5; required 0.6 % and 0.2 %)."""
    from fesed.effects import build_effects
    from fesed.runs.one_way import OneWay

    case = load_case_collective(CASES / "upflow_particle.toml", QUIET, comm, one_way=True)
    stepper = OneWay(case, comm, build_effects(case))
    rho_p, rho_f, mu, g, d = 2500.0, case.fluid.density, case.fluid.viscosity, 9.81, 1e-4
    tau = rho_p * d**2 / (18 * mu)
    v_inf = case.domain.flow_velocity - (rho_p - rho_f) * g * d**2 / (18 * mu)
    z0 = 3.0e-3
    for _ in range(4):                                   # 0 .. 4 x 32 steps of tau/100 = 1.3 tau
        stepper.advance(32, sample=True)
        t = stepper.sim.time
        got = stepper.sim.gather(("x", "v"))
        v = v_inf * (1 - np.exp(-t / tau))
        z = z0 + v_inf * (t - tau * (1 - np.exp(-t / tau)))
        assert got["v"][0, 2] == pytest.approx(v, rel=1e-9)
        assert got["x"][0, 2] - z0 == pytest.approx(z - z0, rel=1e-3)


def test_a_run_ends_in_a_particles_file_a_case_can_start_from(comm, shared_tmp):
    """particles_final.csv round-trips: a case whose arrangement is that file starts with those
    positions bit for bit (repr floats), fixed particles at rest."""
    from fesed.dem.arrangements import initial_particles
    from fesed.output.results import FINAL_PARTICLES, read_particles

    out = shared_tmp("pour_short")
    case = load_case_collective(CASES / "pour_column.toml", [*QUIET, "particles.arrangement.count=50"], comm)
    run_case(case, comm, out=str(out), max_steps=2000, log=lambda *a, **k: None)
    path = out / FINAL_PARTICLES
    pos, vel, diam = read_particles(path)
    assert len(pos) == 50 and np.all(diam == 1e-4) and np.any(vel != 0)
    frozen = load_case_collective(CASES / "packed_bed_poured.toml",
                                  [*QUIET, f"particles.arrangement.path='{path}'"], comm)
    x, v, _ = initial_particles(frozen)
    assert np.array_equal(x, pos) and not np.any(v)


def test_bad_particle_files_are_refused_by_name(tmp_path):
    from fesed.config import CaseError, load_case, parse_overrides

    good = "id,x [m],y [m],z [m]\n0,5e-4,5e-4,1e-3\n"
    files = {"missing": None, "no_z": "id,x,y\n0,1e-4,1e-4\n", "outside": "x,y,z\n5e-4,5e-4,-1e-3\n",
             "diameter": "x,y,z,diameter\n5e-4,5e-4,1e-3,2e-4\n", "good": good, "empty": "",
             "no_rows": "x,y,z\n", "ragged": good + "1,5e-4,5e-4\n", "short": "x,y,z\n5e-4,5e-4\n",
             "text": good + "1,5e-4,five,1e-3\n"}
    for name, text in files.items():
        path = tmp_path / f"{name}.csv"
        if text is not None:
            path.write_text(text)
        sets = parse_overrides([f"particles.arrangement.path='{path}'"])
        if name == "good":
            assert load_case(CASES / "packed_bed_poured.toml", sets).particles.arrangement.fixed
            continue
        with pytest.raises(CaseError) as err:
            load_case(CASES / "packed_bed_poured.toml", sets)
        assert "particles.arrangement.path" in str(err.value), (name, err.value)


def test_particle_files_read_back_every_bit_and_each_read_is_the_callers_own(tmp_path):
    """The reader returns what write_particles' repr floats hold, bit for bit, with CRLF rows
    and blank lines; a second read of the same file (cached) gives fresh arrays, and a
    rewritten file is read again."""
    from fesed.output.results import PARTICLE_COLUMNS, read_particles

    rng = np.random.default_rng(5)
    table = np.column_stack((np.arange(200), rng.random((200, 6)) * 1e-3, np.full(200, 1e-4)))
    rows = [",".join(map(repr, r)) for r in table.tolist()]
    path = tmp_path / "p.csv"
    path.write_text(",".join(PARTICLE_COLUMNS) + "\r\n" + "\r\n".join(rows[:100]) + "\r\n\r\n"
                    + "\r\n".join(rows[100:]) + "\r\n", newline="")
    pos, vel, diam = read_particles(path)
    assert np.array_equal(pos, table[:, 1:4]) and np.array_equal(vel, table[:, 4:7]) and np.array_equal(diam, table[:, 7])
    pos[:] = 0.0
    again = read_particles(path)[0]
    assert np.array_equal(again, table[:, 1:4]) and again.flags.writeable
    path.write_text("x,y,z\n1e-4,2e-4,3e-4\n")
    assert read_particles(path)[0].tolist() == [[1e-4, 2e-4, 3e-4]]


@pytest.mark.slow   # the pour (40 s on 2 ranks), then the frozen bed's three levels
def test_poured_bed_frozen_follows_ergun_at_its_porosity(comm, shared_tmp):
    """cases/pour_column.toml, then cases/packed_bed_poured.toml on its end state: the random
    bed's pressure drop within 10 % of Ergun at its mean porosity (measured 4.0-4.2 % below, at
    eps = 0.452: an error of 0.005 in the porosity of its ragged top moves Ergun by 4 %), the
    particles held where the pour left them."""
    from fesed.output.results import FINAL_PARTICLES, read_particles

    out = shared_tmp("pour_full")
    run_case(load_case_collective(CASES / "pour_column.toml", QUIET, comm), comm, out=str(out),
             log=lambda *a, **k: None)
    path = out / FINAL_PARTICLES
    case = load_case_collective(CASES / "packed_bed_poured.toml", [*QUIET, f"particles.arrangement.path='{path}'"], comm)
    bed_out = shared_tmp("poured_bed")
    d = run_case(case, comm, out=str(bed_out), log=lambda *a, **k: None)["diagnostics"]["packed_bed"]
    assert len(d["levels"]) == 3 and 0.36 < d["porosity"] < 0.48
    for r in d["levels"]:
        assert r["error_ergun"] < 0.10
        # resting on the inlet, the bed makes the inlet's viscous reaction 9e-4 of dP (measured);
        # with it the momentum balance closes (measured 1.7e-15)
        assert r["momentum_balance"] < 1e-10 and 1e-5 < r["end_friction"] / r["pressure_drop"] < 1e-2
    assert np.array_equal(read_particles(bed_out / FINAL_PARTICLES)[0], read_particles(path)[0])


def test_richardson_zaki_exponents():
    assert beds.richardson_zaki_exponent(0.1) == 4.65
    assert beds.richardson_zaki_exponent(0.5) == pytest.approx(4.4 * 0.5**-0.03)
    assert beds.richardson_zaki_exponent(1e3) == 2.4
    assert beds.richardson_zaki_exponent(1e-9, "garside") == pytest.approx(5.1, rel=1e-6)
    assert beds.richardson_zaki_exponent(1e9, "garside") == pytest.approx(2.8, rel=1e-6)
