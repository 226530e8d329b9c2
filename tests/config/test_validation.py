"""Every validation rule of the case loader, one test each.

Each refusal must be a CaseError whose message names the file, the key, the value and what
is allowed; each rule is also checked to let the nearest valid value through, so that no
rule refuses more than it should.
"""

import math

import pytest

from fesed.config import CaseError, load_case, parse_case, parse_overrides
from fesed.config.schema import LATTICE_MIN_POROSITY

BASE = """
name = "base"
[domain]
size = [4.0e-3, 4.0e-3, 6.0e-3]
periodic = [true, true, false]
[fluid]
name = "water"
[particles]
diameter = 1.0e-4
density = 2500.0
arrangement = { type = "single", position = [2.0e-3, 2.0e-3, 5.0e-3] }
[effects]
gravity = {}
buoyancy = {}
drag = { law = "stokes" }
[numerics]
t_end = 0.01
dt = 1.0e-4
"""

BLOCK = BASE.replace(
    'arrangement = { type = "single", position = [2.0e-3, 2.0e-3, 5.0e-3] }',
    'arrangement = { type = "block", porosity = 0.8, center = [2.0e-3, 2.0e-3, 4.0e-3], '
    "extent = [4.0e-3, 4.0e-3, 1.0e-3] }")

RANDOM = BASE.replace(
    'arrangement = { type = "single", position = [2.0e-3, 2.0e-3, 5.0e-3] }',
    'arrangement = { type = "random", count = 100, region_min = [0.0, 0.0, 1.0e-3], '
    "region_max = [4.0e-3, 4.0e-3, 5.0e-3] }")


#: a two-way DEM-CFD scene, and an inlet at the bottom with an outlet at the top
TWO_WAY = ("effects.buoyancy=false", "effects.two_way={}")
OPEN = ("domain.bottom='inlet'", "domain.top='outlet'", "domain.flow_velocity=0.01")
OWN = ("numerics.self_disturbance='subtract'",)


def refuse(text, sets=(), file="case.toml"):
    with pytest.raises(CaseError) as info:
        parse_case(text, file=file, overrides=parse_overrides(sets))
    return str(info.value)


def accept(text, sets=()):
    return parse_case(text, file="case.toml", overrides=parse_overrides(sets))


# (rule id, base text, overrides, key that must be named, value text that must be named,
#  fragment of the allowed range that must be named)
RULES = [
    ("unknown top-level key", BASE, ["colour=1"], "colour", "1", "top level has the keys"),
    ("unknown section key", BASE, ["fluid.colour='red'"], "fluid.colour", "'red'", "[fluid] has the keys"),
    ("unknown arrangement key", BASE, ["particles.arrangement.spin=1.0"], "particles.arrangement.spin", "1.0", "has the keys"),
    ("unknown effect", BASE, ["effects.magnetism={}"], "effects.magnetism", "{}", "gravity, buoyancy, drag"),
    ("unknown effect parameter", BASE, ["effects.gravity.direction=1"], "effects.gravity.direction", "1", "keys g"),
    ("unknown drag law", BASE, ["effects.drag.law='magic'"], "effects.drag.law", "'magic'", "'di_felice'"),
    ("buoyancy requires gravity", BASE.replace("gravity = {}\n", ""), [], "effects.buoyancy", "{}", "requires effect 'gravity'"),
    ("string for number", BASE, ["fluid.density='heavy'"], "fluid.density", "'heavy'", "must be a number"),
    ("bool for number", BASE, ["particles.diameter=true"], "particles.diameter", "True", "must be a number"),
    ("number for string", BASE, ["fluid.name=3"], "fluid.name", "3", "must be a string"),
    ("vector of wrong length", BASE, ["domain.size=[1e-3, 1e-3]"], "domain.size", "[0.001, 0.001]", "a list of 3 numbers"),
    ("table expected", BASE, ["numerics=3"], "numerics", "3", "must be a table"),
    ("non-finite number", BASE, ["fluid.viscosity=nan"], "fluid.viscosity", "nan", "finite"),
    ("fluid density zero", BASE, ["fluid.density=0.0"], "fluid.density", "0.0", "must be > 0 kg/m^3"),
    ("fluid density negative", BASE, ["fluid.density=-1000.0"], "fluid.density", "-1000.0", "must be > 0 kg/m^3"),
    ("fluid viscosity zero", BASE, ["fluid.viscosity=0"], "fluid.viscosity", "0", "must be > 0 Pa s"),
    ("particle density non-positive", BASE, ["particles.density=-2500"], "particles.density", "-2500", "must lie in [0.001, 100000] kg/m^3"),
    ("particle diameter non-positive", BASE, ["particles.diameter=0.0"], "particles.diameter", "0.0",
     "must lie in [1e-09, 1] m"),
    ("particle diameter whose mass underflows", BASE, ["particles.diameter=3.5e-105"], "particles.diameter", "3.5e-105",
     "must lie in [1e-09, 1] m"),                   # the advisor divided by a zero mass (found by test_fuzz)
    ("diameter larger than the box", BASE, ["particles.diameter=5e-3"], "particles.diameter", "0.005", "smaller than the box"),
    ("unknown fluid", BASE, ["fluid.name='honey'"], "fluid.name", "'honey'", "'water-glycerol'"),
    ("custom fluid needs viscosity", BASE.replace('name = "water"', "density = 900.0"), [], "fluid.viscosity", "<missing>",
     "needs both density and viscosity"),
    ("box size non-positive", BASE, ["domain.size=[4e-3, 0.0, 6e-3]"], "domain.size", "[0.004, 0.0, 0.006]", "must be > 0 m"),
    ("unknown wall", BASE, ["domain.top='sticky'"], "domain.top", "'sticky'", "'free-slip'"),
    ("unknown arrangement type", BASE, ["particles.arrangement.type='cloud'"], "particles.arrangement.type", "'cloud'", "'random'"),
    ("missing required key", BASE.replace("t_end = 0.01\n", ""), [], "numerics.t_end", "<missing>", "needs 't_end'"),
    ("single particle above the top", BASE, ["particles.arrangement.position=[2e-3, 2e-3, 6.0e-3]"],
     "particles.arrangement.position[2]", "0.006", "[5e-05, 0.00595]"),
    ("single particle in the bottom wall", BASE, ["particles.arrangement.position=[2e-3, 2e-3, 4e-5]"],
     "particles.arrangement.position[2]", "4e-05", "[5e-05, 0.00595]"),
    ("single particle outside the period", BASE, ["particles.arrangement.position=[-1e-4, 2e-3, 3e-3]"],
     "particles.arrangement.position[0]", "-0.0001", "[0, 0.004) (periodic)"),
    ("porosity above one", BLOCK, ["particles.arrangement.porosity=1.2"], "particles.arrangement.porosity", "1.2", "(0.476401, 1)"),
    ("porosity one", BLOCK, ["particles.arrangement.porosity=1.0"], "particles.arrangement.porosity", "1.0", "(0.476401, 1)"),
    ("porosity zero", BLOCK, ["particles.arrangement.porosity=0.0"], "particles.arrangement.porosity", "0.0", "(0.476401, 1)"),
    ("porosity denser than a lattice", BLOCK, ["particles.arrangement.porosity=0.4"], "particles.arrangement.porosity", "0.4", "1 - pi/6"),
    ("block through the bottom", BLOCK, ["particles.arrangement.center=[2e-3, 2e-3, 4e-4]"],
     "particles.arrangement.extent[2]", "0.001", "must lie inside [0, 0.006] m"),
    ("block wider than the period", BLOCK, ["particles.arrangement.extent=[5e-3, 4e-3, 1e-3]"],
     "particles.arrangement.extent[0]", "0.005", "at most the period 0.004 m"),
    ("block thinner than a particle", BLOCK, ["particles.arrangement.extent=[4e-3, 4e-3, 5e-5]"],
     "particles.arrangement.extent[2]", "5e-05", "at least one diameter"),
    ("random region outside the domain", RANDOM, ["particles.arrangement.region_max=[4e-3, 4e-3, 7e-3]"],
     "particles.arrangement.region_max[2]", "0.007", "region_max <= 0.00595 m"),
    ("random count zero", RANDOM, ["particles.arrangement.count=0"], "particles.arrangement.count", "0", "must be >= 1"),
    ("random fill too dense", RANDOM, ["particles.arrangement.count=200000"], "particles.arrangement.count", "200000", "solid fraction 0.35"),
    ("time step zero", BASE, ["numerics.dt=0.0"], "numerics.dt", "0.0", "must be > 0 s"),
    ("time step negative", BASE, ["numerics.dt=-1e-4"], "numerics.dt", "-0.0001", "must be > 0 s"),
    ("DEM time step non-positive", BASE, ["numerics.dt_dem=0.0"], "numerics.dt_dem", "0.0", "must be > 0 s"),
    ("end time non-positive", BASE, ["numerics.t_end=0.0"], "numerics.t_end", "0.0", "must be > 0 s"),
    ("time step beyond the end", BASE, ["numerics.dt=0.1"], "numerics.dt", "0.1", "must not exceed numerics.t_end"),
    ("DEM step beyond the fluid step", BASE, ["numerics.dt_dem=1e-3"], "numerics.dt_dem", "0.001", "must not exceed the fluid step"),
    ("substeps zero", BASE, ["numerics.dem_substeps=0"], "numerics.dem_substeps", "0", "must be >= 1"),
    ("float substeps", BASE, ["numerics.dem_substeps=2.5"], "numerics.dem_substeps", "2.5", "must be an integer"),
    ("unknown method", BASE, ["numerics.method='lbm'"], "numerics.method", "'lbm'", "'sph-dem'"),
    ("sph-dem two-way without fluid inertia", BASE, ["numerics.method='sph-dem'", "effects.buoyancy=false",
                                                   "effects.two_way={}"],
     "effects", "['gravity', 'drag', 'two_way']", "must name fluid_inertia"),
    ("sph-dem spacing too coarse for the period", BASE, ["numerics.method='sph-dem'", "effects.buoyancy=false",
                                                        "effects.two_way={}", "effects.fluid_inertia={}",
                                                        "numerics.cell_size=1e-3"],
     "numerics.cell_size", "0.001", "below half the periodic length"),
    ("sph-dem solved hydrostatics in a periodic column", BASE, [
        "numerics.method='sph-dem'", "effects.buoyancy=false", "effects.two_way={}", "effects.fluid_inertia={}",
        "domain.periodic=[true,true,true]", "numerics.sph.hydrostatic='solved'"],
     "numerics.sph.hydrostatic", "'solved'", "must be 'analytic'"),
    ("sph conserved volume under seed eq 5", BASE, ["numerics.method='sph-dem'", "numerics.sph.conserve_volume=true"],
     "numerics.sph.conserve_volume", "True", "needs numerics.sph.continuity = 'mixture'"),
    ("sph background on particles under the transport scheme", BASE, [
        "numerics.method='sph-dem'", "numerics.sph.scheme='transport'", "numerics.sph.background_on_particles=true"],
     "numerics.sph.background_on_particles", "True", "needs numerics.sph.scheme = 'seed'"),
    ("sph background on particles without a pressure force", BASE, [
        "numerics.method='sph-dem'", "numerics.sph.background_on_particles=true"],
     "numerics.sph.background_on_particles", "True", "needs the pressure_gradient effect"),
    ("sph Courant number out of range", BASE, ["numerics.sph.cfl=0.9"], "numerics.sph.cfl", "0.9", "(0, 0.5]"),
    ("sph negative background pressure", BASE, ["numerics.sph.background_pressure=-1.0"],
     "numerics.sph.background_pressure", "-1.0", ">= 0"),
    ("two-way kernel narrower than a cell", BASE, ["effects.buoyancy=false", "effects.two_way={}",
                                                   "numerics.kernel_width=1e-4"],
     "numerics.kernel_width", "0.0001", "at least numerics.cell_size"),
    ("two-way with periodic z and no fluid inertia", BASE, ["effects.buoyancy=false", "effects.two_way={}",
                                                            "domain.periodic=[true,true,true]"],
     "domain.periodic", "[True, True, True]", "needs the fluid_inertia effect"),
    ("cell size beyond half the box", BASE, ["numerics.cell_size=3e-3"], "numerics.cell_size", "0.003", "at most half the box"),
    ("kernel width non-positive", BASE, ["numerics.kernel_width=-2e-4"], "numerics.kernel_width", "-0.0002", "must be > 0 m"),
    ("kernel width beyond half the box", BASE, ["numerics.kernel_width=2.5e-3"], "numerics.kernel_width", "0.0025", "half the smallest box side"),
    ("negative progress interval", BASE, ["output.progress_interval=-1.0"], "output.progress_interval", "-1.0", "must be >= 0 s"),
    ("PETSc option not a string", BASE, ["numerics.petsc={ksp_type = 3}"], "numerics.petsc.ksp_type", "3", "must be a string"),
    ("inlet on a periodic axis", BASE, [*TWO_WAY, *OPEN, "domain.periodic=[true,true,true]", "effects.fluid_inertia={}"],
     "domain.bottom", "'inlet'", "z not periodic"),
    ("outlet without an inlet", BASE, [*TWO_WAY, "domain.top='outlet'"], "domain.top", "'outlet'",
     "needs domain.bottom = 'inlet'"),
    ("inlet without an outlet", BASE, [*TWO_WAY, "domain.bottom='inlet'", "domain.flow_velocity=0.01"],
     "domain.top", "'no-slip'", "must be 'outlet'"),
    ("negative inlet velocity", BASE, [*TWO_WAY, *OPEN[:2], "domain.flow_velocity=-0.01"],
     "domain.flow_velocity", "-0.01", ">= 0"),
    ("missing inlet velocity", BASE, [*TWO_WAY, *OPEN[:2]], "domain.flow_velocity", "None",
     "exactly one of domain.flow_velocity and domain.flow_schedule"),
    ("inlet schedule out of order", BASE, [*TWO_WAY, *OPEN[:2], "domain.flow_schedule=[[1.0, 0.0], [0.5, 0.01]]"],
     "domain.flow_schedule[1][0]", "0.5", "non-decreasing"),
    ("inlet schedule negative velocity", BASE, [*TWO_WAY, *OPEN[:2], "domain.flow_schedule=[[0.0, -1.0]]"],
     "domain.flow_schedule[0][1]", "-1.0", ">= 0 m/s"),
    ("inlet schedule not pairs", BASE, [*TWO_WAY, *OPEN[:2], "domain.flow_schedule=[0.0, 1.0]"],
     "domain.flow_schedule", "[0.0, 1.0]", "[time (s), superficial velocity (m/s)] pairs"),
    ("flow velocity without an inlet", BASE, ["domain.flow_velocity=0.01"], "domain.flow_velocity", "0.01",
     "needs domain.bottom = 'inlet' or a column periodic in z"),
    ("inlet by SPH-DEM", BASE, [*TWO_WAY, *OPEN, "numerics.method='sph-dem'", "effects.fluid_inertia={}"],
     "domain.bottom", "'inlet'", "needs the FEM fluid"),
    ("driven column with two velocities", BASE, [*TWO_WAY, "effects.fluid_inertia={}", "domain.periodic=[true,true,true]",
                                                 "domain.flow_velocity=0.01", "domain.flow_schedule=[[0.0, 0.01]]"],
     "domain.flow_velocity", "0.01", "a driven column needs exactly one of"),
    ("inlet at the top", BASE, ["domain.top='inlet'"], "domain.top", "'inlet'", "'outlet'"),
    ("own disturbance with cell porosity", BASE, [*TWO_WAY, *OWN, "numerics.porosity_scheme='cell'"],
     "numerics.self_disturbance", "'subtract'", "needs numerics.porosity_scheme = 'kernel'"),
    ("own disturbance with Oseen convection", BASE, [*TWO_WAY, *OWN, "effects.fluid_inertia={convection='oseen'}"],
     "numerics.self_disturbance", "'subtract'", "fluid_inertia.convection 'explicit' or 'none'"),
    ("own disturbance in a column periodic in z", BASE, [*TWO_WAY, *OWN, "effects.fluid_inertia={convection='none'}",
                                                         "domain.periodic=[true,true,true]"],
     "numerics.self_disturbance", "'subtract'", "closed by walls at z = 0 and z = Lz"),
    ("own disturbance with an inlet", BASE, [*TWO_WAY, *OWN, *OPEN],
     "numerics.self_disturbance", "'subtract'", "no inlet"),
    ("unknown own disturbance", BASE, ["numerics.self_disturbance='model'"],
     "numerics.self_disturbance", "'model'", "'subtract'"),
]


@pytest.mark.parametrize("rule,text,sets,key,value,allowed", RULES, ids=[r[0] for r in RULES])
def test_rule_refuses_with_clear_message(rule, text, sets, key, value, allowed):
    msg = refuse(text, sets, file="my/case.toml")
    assert msg.startswith("my/case.toml: "), msg
    assert f" {key} " in msg or f" {key}" in msg.split(" is not allowed")[0], msg
    if value != "<missing>":
        assert f"= {value} " in msg, msg
    assert allowed in msg, msg
    assert "\n" not in msg


def test_rule_ids_are_unique():
    assert len({r[0] for r in RULES}) == len(RULES)


def test_malformed_toml():
    msg = refuse("name = \n[fluid", file="bad.toml")
    assert msg.startswith("bad.toml: (file) is not allowed (malformed TOML:"), msg
    assert "must be valid TOML" in msg


def test_missing_file(tmp_path):
    with pytest.raises(CaseError) as info:
        load_case(tmp_path / "nope.toml")
    msg = str(info.value)
    assert "nope.toml" in msg and "no such file" in msg and "must exist" in msg


def test_not_a_text_file(rank_tmp):
    p = rank_tmp / "binary.toml"
    p.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(CaseError, match="readable UTF-8 text file"):
        load_case(p)


def test_malformed_override():
    with pytest.raises(CaseError, match="KEY=VALUE"):
        parse_overrides(["fluid.name"])
    with pytest.raises(CaseError, match="dotted path"):
        parse_overrides(["fluid..name=air"])


def test_override_into_a_value_is_refused():
    msg = refuse(BASE, ["fluid.name.first='air'"])
    assert "fluid.name" in msg and "not a table" in msg


# --- the boundaries let valid values through -------------------------------------------


@pytest.mark.parametrize("sets", [
    ["particles.arrangement.position=[0.0, 3.999e-3, 5.95e-3]"],    # on the limits
    ["particles.arrangement.position=[2e-3, 2e-3, 5e-5]"],          # resting on the bottom
    ["numerics.dt=0.01"],                                           # dt = t_end
    ["numerics.dt_dem=1e-4"],                                       # dt_dem = dt
    ["fluid.name='custom'", "fluid.density=900", "fluid.viscosity=1e-3"],
    ["output.progress_interval=0"],
    ["effects.drag.law='beetstra'"],
    [*TWO_WAY, *OPEN[:2], "domain.flow_velocity=0.0"],
    [*TWO_WAY, *OPEN[:2], "domain.flow_schedule=[[0.0, 0.0], [0.1, 0.01], [0.1, 0.02]]"],   # a step
    [*TWO_WAY, *OPEN, "domain.flow_ramp=0.01", "particles.arrangement.fixed=true"],
    [*TWO_WAY, *OWN, "effects.fluid_inertia={convection='explicit'}"],
    [*OWN],                                                         # one-way: nothing to take out
])
def test_boundary_values_are_accepted(sets):
    accept(BASE, sets)


def test_porosity_limits_are_open():
    accept(BLOCK, [f"particles.arrangement.porosity={LATTICE_MIN_POROSITY + 1e-9!r}"])
    accept(BLOCK, ["particles.arrangement.porosity=0.999"])


def test_named_fluid_and_defaults_come_from_the_seed_tables():
    case = accept(BASE.replace('name = "water"', 'name = "air"'))
    assert (case.fluid.density, case.fluid.viscosity) == (1.1839, 1.86e-5)   # Table 3
    case = accept(BASE.replace("diameter = 1.0e-4\ndensity = 2500.0\n", ""))
    assert (case.particles.diameter, case.particles.density) == (1e-4, 2500.0)  # Table 2
    assert case.domain.size == (4e-3, 4e-3, 6e-3)


def test_named_fluid_with_an_explicit_override():
    case = accept(BASE, ["fluid.viscosity=1e-3"])
    assert case.fluid.name == "water" and case.fluid.viscosity == 1e-3 and case.fluid.density == 1000.0


def test_case_is_frozen():
    case = accept(BASE)
    with pytest.raises(AttributeError):
        case.fluid.density = 1.0


def test_overrides_are_typed():
    o = parse_overrides(["a.b=1", "c=1.5", "d=true", "e=air", "f=[1, 2]", "g={x = 1}"])
    assert o == {("a", "b"): 1, ("c",): 1.5, ("d",): True, ("e",): "air", ("f",): [1, 2], ("g",): {"x": 1}}
    assert math.isclose(accept(BASE, ["numerics.dt=2e-4"]).numerics.dt, 2e-4)


def test_sph_spacing_defaults_to_the_cell_size_and_resolves_a_block_s_edges():
    """A block's default SPH spacing keeps the kernel support 2h to SPH_BLOCK_EDGE_RATIO of its
    height (schema.sph_spacing); a case's spacing, or a finer cell size, wins."""
    from fesed.config.schema import SPH_BLOCK_EDGE_RATIO
    single = accept(BASE, ["numerics.cell_size=2.5e-4"])
    assert single.sph_spacing == 2.5e-4
    block = accept(BLOCK, ["numerics.cell_size=2.5e-4"])                  # H = 1 mm
    h = block.numerics.sph.smoothing_factor * block.sph_spacing
    assert math.isclose(2.0 * h / 1e-3, SPH_BLOCK_EDGE_RATIO, rel_tol=1e-12)
    assert accept(BLOCK, ["numerics.cell_size=2e-5"]).sph_spacing == 2e-5
    assert accept(BLOCK, ["numerics.sph.spacing=2.5e-4"]).sph_spacing == 2.5e-4
