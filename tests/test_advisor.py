"""The stability advisor (fesed/advisor.py): its scales against their formulas, and its
verdicts on safe, marginal and unsafe cases; a refused case stops before any output."""

import numpy as np
import pytest
from scipy import integrate

from fesed.physics import settling
from fesed.advisor import advise, check, particle_count
from fesed.config import CaseError, load_case

from tests.conftest import CASES
from tests.test_cli import fesed_side_by_side


def case(name, *sets):
    from fesed.config import parse_overrides

    return load_case(CASES / f"{name}.toml", parse_overrides(list(sets)))


def by(findings):
    out = {}
    for f in findings:
        out.setdefault(f.quantity, []).append(f)
    return out


def levels(findings):
    return {f.quantity: f.level for f in findings if f.level != "info"}


def test_wendland_peak_used_for_the_deposited_solid_fraction_is_the_normalised_kernel():
    """V W(0) with W normalised over its support: 21/(2 pi R^3) (radius R), 21/(16 pi h^3) (2h)."""
    shape = lambda q: (1 - q) ** 4 * (1 + 4 * q)                     # noqa: E731
    norm = integrate.quad(lambda q: 4 * np.pi * q * q * shape(q), 0, 1)[0]
    assert 1 / norm == pytest.approx(21 / (2 * np.pi), rel=1e-12)
    c = case("sps_water", "numerics.kernel_width=3e-4", "numerics.cell_size=2.5e-4")
    phi = by(advise(c))["kernel_solid_fraction"][0].value
    assert phi == pytest.approx(settling.particle_volume(1e-4) / (norm * 3e-4**3), rel=1e-12)
    s = case("sps_water", "numerics.method='sph-dem'", "numerics.sph.spacing=5e-4")
    h = 1.5 * 5e-4
    phi = by(advise(s))["kernel_solid_fraction"][0].value
    assert phi == pytest.approx(settling.particle_volume(1e-4) / (norm * (2 * h) ** 3), rel=1e-12)


def test_safe_case_has_no_warnings_and_its_scales_match_their_formulas():
    c = case("sps_water_glycerol")
    f = by(advise(c))
    assert levels(advise(c)) == {}
    tau = 2500 * 1e-4**2 / (18 * 8.9e-3)
    assert f["relaxation_time"][0].value == pytest.approx(tau, rel=1e-12)
    assert f["fluid_step_over_tau_p"][0].value == pytest.approx(1.56e-5 / tau, rel=1e-12)
    vt = settling.stokes_terminal_velocity(1e-4, 2500, 1150, 8.9e-3)
    assert f["reynolds_number"][0].value == pytest.approx(1150 * vt * 1e-4 / 8.9e-3, rel=1e-12)
    assert f["courant_number"][0].value == pytest.approx(vt * 1.56e-5 / 5e-4, rel=1e-12)
    assert f["stokes_number"][0].value == pytest.approx(tau * vt / 1e-4, rel=1e-12)
    assert f["density_ratio"][0].value == pytest.approx(1150 / 2500)
    air = by(advise(case("sps_air")))
    assert "added mass negligible: rho_f/rho_p = 0.00047" in air["density_ratio"][0].message
    assert "density_ratio" not in by(advise(case("pour_bed")))          # dry: the fluid plays no part


@pytest.mark.parametrize("name, sets, quantity", [
    ("sps_water_glycerol", ["numerics.dt=4e-4"], "fluid_step_over_tau_p"),              # 2.6 tau_p
    ("sps_water_glycerol", ["numerics.kernel_width=1.5e-4", "numerics.cell_size=1.5e-4"], "kernel_solid_fraction"),
    ("sps_water", ["numerics.dt=0.015", "numerics.cell_size=1e-4", "numerics.kernel_width=5e-4"], "courant_number"),
    ("sps_water", [], "reynolds_number"),                                            # Stokes at Re = 1.03
    ("sps_water_glycerol", ["numerics.t_end=5.0"], "settling_distance"),             # 4 mm/s x 5 s > 3 mm
    ("sps_water_glycerol", ["numerics.method='sph-dem'", "numerics.sph.sound_speed=2.5e-3"], "mach_number"),
    ("sps_water_glycerol", ["numerics.method='sph-dem'", "numerics.sph.spacing=1e-4"], "smoothing_over_diameter"),
    ("pour_bed", ["numerics.dt_dem=8e-7", "effects.contacts.steps_per_collision=20"], "steps_per_collision"),
    ("cpb_060", ["particles.arrangement.porosity=0.5", "numerics.dt=1.2e-4", "numerics.counterflow='lagged'"],
     "block_coupling_multiplier"),
    ("cpb_080", ["numerics.method='sph-dem'", "numerics.sph.sound_speed=1.08"], "block_acoustic_crossing"),  # 3.5 tau_p
    ("cpb_060", ["numerics.method='sph-dem'", "numerics.sph.sound_speed=7.69"], "block_rebound_damping"),  # 0.48
    ("cpb_080", ["numerics.method='sph-dem'", "numerics.sph.spacing=2.5e-4"], "block_edge_smoothing"),  # 2h/H = 0.19
    ("cpb_060", ["numerics.method='sph-dem'", "numerics.t_end=12e-3"], "sph_block_steps"),   # 4850 steps
    ("cpb_090", ["numerics.method='sph-dem'", "numerics.t_end=0.1", "numerics.sph.continuity='mixture'"],
     "sph_block_steps"),                                                                  # 26 800 steps
    ("cpb_060", ["numerics.method='sph-dem'", "numerics.sph.continuity='mixture'", "numerics.sph.scheme='transport'"],
     "sph_mixture_transport"),
])
def test_marginal_settings_warn_and_name_the_remedy(name, sets, quantity):
    findings = advise(case(name, *sets))
    assert levels(findings).get(quantity) == "warning", levels(findings)
    warning = next(f for f in findings if f.quantity == quantity and f.level == "warning")
    assert warning.remedy and warning.limit is not None
    assert not [f for f in findings if f.level == "refuse"]


def test_block_coupling_verdicts_are_where_the_hard_case_suite_measured_them():
    """tests/stability, the lagged coupling: eps = 0.6 at tau_p/10 and eps = 0.5 at tau_p/50
    settle (info; lambda > 0 is a monotone relaxation); eps = 0.5 at tau_p/10 oscillated
    without settling (refused, below). The implicit counter-flow (the default) settles all of
    them, and eps = 0.5 at tau_p, monotonely: info with 0 < lambda < 1."""
    lagged = "numerics.counterflow='lagged'"
    for sets in (("particles.arrangement.porosity=0.5", "numerics.dt=3.12e-5"), ()):
        f = by(advise(case("cpb_060", lagged, *sets)))["block_coupling_multiplier"][0]
        assert f.level == "info" and 0.0 < f.value < 1.0, f
    f = next(f for f in advise(case("cpb_060", lagged, "particles.arrangement.porosity=0.5", "numerics.dt=1.2e-4"))
             if f.quantity == "block_coupling_multiplier")
    assert "numerics.counterflow = 'implicit'" in f.remedy
    dt_ok = float(f.remedy.split("<=")[1].split()[0])           # the remedy's step gives lambda = -0.5
    g = by(advise(case("cpb_060", lagged, "particles.arrangement.porosity=0.5", f"numerics.dt={dt_ok * 0.999}")))
    assert g["block_coupling_multiplier"][0].level == "info" and g["block_coupling_multiplier"][0].value > -0.5
    for dt in (1.56e-4, 1.56e-3, 4e-3):
        f = by(advise(case("cpb_060", "particles.arrangement.porosity=0.5", f"numerics.dt={dt}")))
        f = f["block_coupling_multiplier"][0]
        assert f.level == "info" and 0.0 <= f.value < 1.0 and "implicit" in f.message, f


@pytest.mark.parametrize("name, sets, key", [
    ("sps_water_glycerol", ["numerics.kernel_width=1.1e-4", "numerics.cell_size=1e-4"], "numerics.kernel_width"),
    ("sps_water_glycerol", ["numerics.method='sph-dem'", "numerics.sph.sound_speed=5e-4"], "numerics.sph.sound_speed"),
    ("cpb_080", ["numerics.method='sph-dem'", "numerics.sph.density_diffusion=0.0"], "numerics.sph.density_diffusion"),
    ("cpb_060", ["particles.arrangement.porosity=0.5", "numerics.counterflow='lagged'"], "numerics.dt"),  # lambda -0.92
    ("sps_water", ["numerics.self_disturbance=none", "numerics.porosity_scheme=cell", "numerics.pic_cell_size=8e-5"], "numerics.pic_cell_size"),
])
def test_unsafe_settings_are_refused_naming_the_key(name, sets, key):
    with pytest.raises(CaseError) as err:
        check(case(name, *sets))
    assert key in str(err.value) and "stability advisor" in str(err.value) and "->" in str(err.value)


def test_kernel_refusal_threshold_is_where_the_porosity_reaches_the_floor():
    """1.75 (d/R)^3 = 1 - floor: R just above passes, just below is refused."""
    r_star = 1e-4 * (1.75 / 0.95) ** (1 / 3)
    check(case("sps_water_glycerol", f"numerics.kernel_width={r_star * 1.001}", "numerics.cell_size=1e-4"))
    with pytest.raises(CaseError):
        check(case("sps_water_glycerol", f"numerics.kernel_width={r_star * 0.999}", "numerics.cell_size=1e-4"))


def test_check_command_and_a_refused_run_leave_no_output(rank0_only, tmp_path):
    bad = ("--set", "numerics.kernel_width=1e-4", "--set", "numerics.cell_size=1e-4")
    out = tmp_path / "refused"
    ok, no, run = fesed_side_by_side(("check", CASES / "sps_water.toml"), ("check", CASES / "sps_water.toml", *bad),
                                     ("run", CASES / "sps_water.toml", *bad, "--out", out))
    assert ok.returncode == 0 and "safe to run, 1 warning(s)" in ok.stdout and "WARNING  reynolds_number" in ok.stdout
    assert no.returncode == 2 and "numerics.kernel_width" in no.stderr and "Traceback" not in no.stderr
    assert run.returncode == 2 and "stability advisor" in run.stderr and "Traceback" not in run.stderr
    assert not out.exists()


def test_a_few_particles_in_a_closed_column_are_told_about_their_own_disturbance():
    """Where numerics.self_disturbance applies (a closed column, at most MAX_PARTICLES) the advisor
    names it, with the convection it needs; not in a periodic column or for a block."""
    from fesed.coupling.disturbance import MAX_PARTICLES

    water = by(advise(case("sps_water", "numerics.self_disturbance=none")))["own_disturbance"][0]
    assert water.level == "info" and water.value == 1 and "self_disturbance = 'subtract' takes it out" in water.message
    glycerol = by(advise(case("sps_water_glycerol")))["own_disturbance"][0].message
    assert "with fluid_inertia.convection = 'explicit'" in glycerol
    done = by(advise(case("sps_water")))["own_disturbance"][0]                  # the main job takes it out
    assert done.level == "info" and "read the fluid less their own disturbance" in done.message
    assert "own_disturbance" not in by(advise(case("sps_air_two_way")))             # periodic in z
    assert particle_count(case("cpb_060")) > MAX_PARTICLES and "own_disturbance" not in by(advise(case("cpb_060")))


def test_own_disturbance_is_refused_for_many_particles_and_named_as_dem_cfd_s_under_sph():
    """One solve per particle and step: more than MAX_PARTICLES are refused before the run (with
    the key and the way back); SPH-DEM loads the main job's case and is told the setting is not its own."""
    from fesed.coupling.disturbance import MAX_PARTICLES

    n = MAX_PARTICLES + 1
    many = case("sps_water", f"particles.arrangement={{type='random', count={n}, region_min=[0.0, 0.0, 1e-3], "
                "region_max=[4e-3, 4e-3, 5e-3]}")
    (refused,) = by(advise(many))["own_disturbance"]
    assert refused.level == "refuse" and refused.value == n and refused.limit == MAX_PARTICLES
    assert refused.key == "numerics.self_disturbance" and "'none'" in refused.remedy
    assert "own_disturbance" not in levels(advise(case("sps_water", "numerics.self_disturbance=none", "particles.arrangement="
                                                       f"{{type='random', count={n}, region_min=[0.0, 0.0, 1e-3], "
                                                       "region_max=[4e-3, 4e-3, 5e-3]}")))
    (sph,) = by(advise(case("sps_water", "numerics.method='sph-dem'")))["own_disturbance"]
    assert sph.level == "info" and "DEM-CFD's" in sph.message


def test_the_cell_scheme_is_judged_by_its_cells_not_by_a_kernel():
    """A cell-volume case is not refused for a kernel it does not use; a block on its lattice
    cells has exactly the block's solid fraction; one particle in a 1.1 d cell, 0.39, passes."""
    block = by(advise(case("cpb_060", "numerics.kernel_width=1.1e-4")))
    assert "kernel_solid_fraction" not in block
    assert block["cell_solid_fraction"][0].value == pytest.approx(0.4) and block["cell_solid_fraction"][0].level == "info"
    single = by(advise(case("sps_water", "numerics.self_disturbance=none", "numerics.porosity_scheme=cell", "numerics.pic_cell_size=1.1e-4")))
    assert single["cell_solid_fraction"][0].level == "info"


def test_sph_block_edge_smoothing_is_only_info_where_blocks_came_within_3_percent():
    """2h/H = 0.1 (spacing 4 mm / 30, a block's default): -0.3 to -1.2 % at eps 0.6-0.9; eps = 0.9
    at 2h/H = 0.19: +0.6 % (measured, fesed/advisor.py _sph_block_edges)."""
    fine = advise(case("cpb_060", "numerics.method='sph-dem'"))
    loose = advise(case("cpb_090", "numerics.method='sph-dem'", "numerics.sph.spacing=2.5e-4"))
    for findings in (fine, loose):
        assert [f.level for f in by(findings)["block_edge_smoothing"]] == ["info"]
        assert not levels(findings), levels(findings)             # no warning at all (h = 2 d here)
    # the smoothing's own steady bias, by the model of fesed/sph/block_faces.py
    assert "a rigid block at +6.0 % of eq 20" in by(fine)["block_edge_smoothing"][0].message


def test_explicit_convection_is_checked_against_its_courant_limit():
    """convection = 'explicit': info at the main job's step (Courant 0.0029), a warning naming
    'oseen' once u dt / h passes EXPLICIT_COURANT (here dt 100 times larger: 0.29 -> 0.5 at 173x)."""
    from fesed.advisor import EXPLICIT_COURANT

    ok = by(advise(case("sps_water", "effects.fluid_inertia.convection='explicit'")))["explicit_convection_courant"][0]
    assert ok.level == "info" and ok.value == pytest.approx(9.185e-3 * 1.56e-4 / 5e-4, rel=1e-3)
    bad = by(advise(case("sps_water", "effects.fluid_inertia.convection='explicit'", "numerics.dt=3e-2",
                            "numerics.t_end=0.3")))
    f = bad["explicit_convection_courant"][0]
    assert f.level == "warning" and f.value > EXPLICIT_COURANT and "oseen" in f.remedy


def test_the_mixture_continuity_moves_the_block_step_limit():
    """12 ms of the eps = 0.6 block (4850 steps) is past seed eq 5's measured limit (a warning
    naming the mixture continuity) and within the mixture form's (info)."""
    seed = by(advise(case("cpb_060", "numerics.method='sph-dem'", "numerics.t_end=12e-3")))["sph_block_steps"][0]
    assert seed.level == "warning" and "continuity = 'mixture'" in seed.remedy
    mixed = by(advise(case("cpb_060", "numerics.method='sph-dem'", "numerics.t_end=12e-3",
                           "numerics.sph.continuity='mixture'")))["sph_block_steps"][0]
    assert mixed.level == "info" and 2500 < mixed.value < 21000


def test_a_sediment_by_sph_dem_is_warned_past_its_measured_hindered_phase():
    """The SPH-DEM sediment's density mode grew once its bed formed (docs/beds.md): a run longer
    than the measured 0.18 s is warned with DEM-CFD as the way, a shorter one is told; DEM-CFD,
    measured to rest, is not."""
    from fesed.advisor import SPH_SEDIMENT_HELD

    sph = ("numerics.method='sph-dem'", "numerics.sph.spacing=1.25e-4")
    (long,) = by(advise(case("sediment_bed", *sph)))["sph_sediment"]
    assert long.level == "warning" and long.value == 1.5 and long.limit == SPH_SEDIMENT_HELD == 0.18
    assert "numerics.method = 'dem-cfd'" in long.remedy
    (short,) = by(advise(case("sediment_bed", *sph, "numerics.t_end=0.1")))["sph_sediment"]
    assert short.level == "info"
    assert "sph_sediment" not in by(advise(case("sediment_bed")))
