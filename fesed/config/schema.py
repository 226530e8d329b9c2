"""The case: one scene as frozen dataclasses.

A case file is TOML with the sections below; every key has a default here except those
marked required. Lengths m, times s, densities kg/m^3, viscosities Pa s. See
``cases/*.toml`` for complete examples.
"""

import dataclasses
import math

from fesed import materials
from fesed.config.convert import build_dataclass
from fesed.config.errors import MISSING, CaseError
from fesed.config.spec import AT_LEAST_ONE, NON_NEGATIVE, POSITIVE, Interval, OneOf, param

WALLS = ("no-slip", "free-slip")
METHODS = ("dem-cfd", "sph-dem")
#: Densest simple-cubic lattice (spheres touching): eps = 1 - pi/6.
LATTICE_MIN_POROSITY = 1.0 - math.pi / 6.0
#: Largest SPH kernel support over a block's height, 2h / H, by default (the kernel smooths the
#: block's top and bottom over 2h; at 0.1 SPH-DEM blocks came within 3 % of eq 20, at 0.19
#: +10.7 % at eps = 0.6, measured: README "SPH-DEM", fesed/advisor.py _sph_block_edges).
SPH_BLOCK_EDGE_RATIO = 0.1


def fixed_param():
    """The ``fixed`` key every arrangement has."""
    return param(False, doc="hold the particles still where they are placed (a packed bed): they feel every "
                            "force and never move")


def _schedule(raw, key, file):
    """[[t, U], ...] -> ((t, U), ...), times non-decreasing from 0, velocities >= 0."""
    def number(v):
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

    if not (isinstance(raw, list) and raw and all(isinstance(p, list) and len(p) == 2 and all(map(number, p))
                                                 for p in raw)):
        raise CaseError(file, key, raw, "must be a non-empty list of [time (s), superficial velocity (m/s)] pairs",
                        reason="wrong type")
    points = tuple((float(t), float(u)) for t, u in raw)
    for i, (t, u) in enumerate(points):
        if t < 0.0 or (i and t < points[i - 1][0]):
            raise CaseError(file, f"{key}[{i}][0]", t, "times must be >= 0 and in order (non-decreasing)",
                            reason="schedule out of order")
        if u < 0.0:
            raise CaseError(file, f"{key}[{i}][1]", u, "must be >= 0 m/s (the flow is upward)")
    return points


@dataclasses.dataclass(frozen=True, kw_only=True)
class Domain:
    """The box [0, Lx] x [0, Ly] x [0, Lz]; walls bound every non-periodic axis."""

    size: tuple[float, float, float] = param(materials.COLUMN_SIZE, unit="m", rule=POSITIVE,
                                             doc="box size (Lx, Ly, Lz)")
    periodic: tuple[bool, bool, bool] = param((True, True, False), doc="periodic axes (x, y, z)")
    bottom: str = param("no-slip", rule=OneOf(WALLS + ("inlet",)),
                        doc="z = 0: a wall, or 'inlet' (DEM-CFD: fluid enters at flow_velocity; a distributor "
                            "plate for particles)")
    top: str = param("no-slip", rule=OneOf(WALLS + ("outlet",)),
                     doc="z = Lz: a wall, or 'outlet' (with an inlet: zero traction, p = 0 there; a screen "
                         "for particles)")
    flow_velocity: float | None = param(None, unit="m/s", rule=NON_NEGATIVE,
                                        doc="superficial velocity along +z: fed by the inlet, or, in a column "
                                            "periodic in z, held by the mean pressure gradient (a driven column)")
    flow_ramp: float | None = param(None, unit="s", rule=POSITIVE,
                                    doc="reach flow_velocity linearly from 0 over this time")
    flow_schedule: tuple | None = param(None, unit="s, m/s", convert=_schedule,
                                        doc="[[t0, U0], [t1, U1], ...] instead of flow_velocity: U linear "
                                            "between the points (equal times make a step), held after the last")

    @property
    def has_flow(self):
        """The case names a superficial velocity (flow_velocity or flow_schedule)."""
        return self.flow_velocity is not None or self.flow_schedule is not None

    @property
    def driven(self):
        """A column periodic in z whose flow the mean pressure gradient holds (a flow key set)."""
        return bool(self.periodic[2]) and self.has_flow

    @property
    def closed(self):
        """Walls at z = 0 and Lz: not periodic in z, no inlet."""
        return not self.periodic[2] and self.bottom != "inlet"

    @property
    def particle_periodic(self):
        """The particles' periodic axes: a driven column has walls for them at z = 0 and Lz
        (a distributor and a screen), the fluid passes."""
        return (self.periodic[0], self.periodic[1], self.periodic[2] and not self.driven)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Fluid:
    """A named fluid of seed Table 3, or ``custom`` with its density and viscosity."""

    name: str = param("water", rule=OneOf(tuple(materials.FLUIDS) + ("custom",)), doc="fluid name")
    density: float | None = param(None, unit="kg/m^3", rule=POSITIVE, doc="fluid density")
    viscosity: float | None = param(None, unit="Pa s", rule=POSITIVE, doc="dynamic viscosity")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Single:
    """One particle at ``position`` with initial ``velocity``."""

    type: str = param("single", rule=OneOf(("single",)))
    position: tuple[float, float, float] = param(unit="m", doc="particle centre")
    velocity: tuple[float, float, float] = param((0.0, 0.0, 0.0), unit="m/s", doc="initial velocity")
    fixed: bool = fixed_param()


@dataclasses.dataclass(frozen=True, kw_only=True)
class Block:
    """A regular lattice of porosity ``porosity`` filling a box (seed section 3).

    Spacing :math:`\\Delta r = (V/(1-\\varepsilon))^{1/3}`; the block box is centred at
    ``center`` with size ``extent``; an extent equal to a periodic period spans it.
    """

    type: str = param("block", rule=OneOf(("block",)))
    porosity: float = param(unit="-", rule=Interval(LATTICE_MIN_POROSITY, 1.0),
                            doc="block porosity; a simple cubic lattice cannot be denser than 1 - pi/6")
    center: tuple[float, float, float] = param(unit="m", doc="centre of the block box")
    extent: tuple[float, float, float] = param(unit="m", rule=POSITIVE, doc="size of the block box")
    rigid: bool = param(True, doc="move as one rigid body under the block-average force")
    velocity: tuple[float, float, float] = param((0.0, 0.0, 0.0), unit="m/s", doc="initial velocity of the block")
    fixed: bool = fixed_param()


def block_spans_z(block, domain):
    """The block fills a column periodic in z: a uniform bed, with no top or bottom edge."""
    return bool(domain.periodic[2]) and abs(block.extent[2] - domain.size[2]) <= 1e-9 * domain.size[2]


def block_edge_spacing(block, smoothing_factor):
    """The SPH spacing [m] at which the kernel support 2h is SPH_BLOCK_EDGE_RATIO of the block's
    height (h = smoothing_factor x spacing)."""
    return SPH_BLOCK_EDGE_RATIO * block.extent[2] / (2.0 * smoothing_factor)


@dataclasses.dataclass(frozen=True, kw_only=True)
class RandomPacking:
    """``count`` particles placed at random in a region, then poured under gravity."""

    type: str = param("random", rule=OneOf(("random",)))
    count: int = param(unit="-", rule=AT_LEAST_ONE, doc="number of particles")
    region_min: tuple[float, float, float] = param(unit="m", doc="lower corner of the fill region")
    region_max: tuple[float, float, float] = param(unit="m", doc="upper corner of the fill region")
    seed: int = param(0, rule=Interval(0, math.inf, lo_closed=True), doc="random seed")
    velocity: tuple[float, float, float] = param((0.0, 0.0, 0.0), unit="m/s", doc="initial mean velocity")
    velocity_spread: float = param(0.0, unit="m/s", rule=NON_NEGATIVE,
                                   doc="standard deviation of each initial velocity component about the mean "
                                       "(Gaussian, from the same seed)")
    fixed: bool = fixed_param()


@dataclasses.dataclass(frozen=True, kw_only=True)
class FromFile:
    """The particles of a file, e.g. the ``particles_final.csv`` of an earlier run: a poured bed
    taken up where it came to rest (with ``fixed``, frozen there)."""

    type: str = param("file", rule=OneOf(("file",)))
    path: str = param(doc="CSV with a header naming x, y, z [m] (and vx, vy, vz, diameter); relative to the "
                          "working directory")
    fixed: bool = fixed_param()


ARRANGEMENTS = {"single": Single, "block": Block, "random": RandomPacking, "file": FromFile}


def _arrangement(raw, key, file):
    if not isinstance(raw, dict):
        raise CaseError(file, key, raw, "must be a table with type = " + " | ".join(ARRANGEMENTS),
                        reason="wrong type")
    kind = raw.get("type", MISSING)
    if not isinstance(kind, str) or kind not in ARRANGEMENTS:
        raise CaseError(file, f"{key}.type", kind, "must be one of " + ", ".join(map(repr, ARRANGEMENTS)))
    return build_dataclass(ARRANGEMENTS[kind], raw, key, file)


#: [m] the particle diameters and SPH spacings a case may name: below about 1e-103 m a mass
#: rho pi d^3 / 6 underflows to zero, and every time scale of the advisor with it
PARTICLE_LENGTHS = Interval(1e-9, 1.0, lo_closed=True, hi_closed=True)
#: [kg/m^3] particle densities from below any gas to above osmium (22.6e3): a sphere's mass and
#: terminal velocity stay normal floats
PARTICLE_DENSITIES = Interval(1e-3, 1e5, lo_closed=True, hi_closed=True)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Particles:
    """Monodisperse spheres (seed Table 2 by default) in one arrangement."""

    diameter: float = param(materials.PARTICLE_DIAMETER, unit="m", rule=PARTICLE_LENGTHS, doc="diameter")
    density: float = param(materials.PARTICLE_DENSITY, unit="kg/m^3", rule=PARTICLE_DENSITIES, doc="density")
    arrangement: Single | Block | RandomPacking | FromFile = param(convert=_arrangement,
                                                                   doc="single | block | random | file")


def _effects(raw, key, file):
    from fesed.effects import effect_names, effect_spec

    if not isinstance(raw, dict):
        raise CaseError(file, key, raw, "must be a table of effect = { parameters }", reason="wrong type")
    out = []
    for name, table in raw.items():
        if name not in effect_names():
            raise CaseError(file, f"{key}.{name}", table, "valid effects are " + ", ".join(effect_names()),
                            reason="unknown effect")
        out.append((name, build_dataclass(effect_spec(name).params, table, f"{key}.{name}", file)))
    names = [n for n, _ in out]
    for name in names:
        spec = effect_spec(name)
        for req in spec.requires:
            if req not in names:
                raise CaseError(file, f"{key}.{name}", raw[name], f"effect '{name}' requires effect '{req}'")
        for exc in spec.excludes:
            if exc in names:
                raise CaseError(file, f"{key}.{name}", raw[name], f"effect '{name}' excludes effect '{exc}'")
    return tuple(out)


@dataclasses.dataclass(frozen=True, kw_only=True)
class SPHNumerics:
    """Settings of the SPH fluid (``numerics.method = "sph-dem"``); see fesed/sph/fluid.py."""

    spacing: float | None = param(None, unit="m", rule=PARTICLE_LENGTHS,
                                  doc="initial SPH particle spacing; default numerics.cell_size, and for a block "
                                      "at most the spacing giving a kernel support 2h of 0.1 of its height")
    sound_speed: float | None = param(None, unit="m/s", rule=POSITIVE,
                                      doc="artificial sound speed c; default 10 x the largest expected "
                                          "velocity (settling velocity, sqrt of the supported pressure over rho_f)")
    hydrostatic: str = param("analytic", rule=OneOf(("analytic", "solved")),
                             doc="carry the fluid's hydrostatic pressure analytically (SPH pressure = the "
                                 "disturbance) or solve it by SPH (a walled column only)")
    smoothing_factor: float = param(1.5, unit="-", rule=Interval(1.0, 2.5, lo_closed=True, hi_closed=True),
                                    doc="h = smoothing_factor (m/rho)^(1/3) (seed: 1.5)")
    cfl: float = param(0.25, unit="-", rule=Interval(0.0, 0.5, hi_closed=True),
                       doc="sound-speed Courant number: dt <= cfl h / (c + |u|max)")
    density_diffusion: float = param(0.1, unit="-", rule=Interval(0.0, 1.0, lo_closed=True, hi_closed=True),
                                     doc="delta of delta-SPH density diffusion (Molteni & Colagrossi 2009) "
                                         "on rho/eps; 0 turns it off")
    continuity: str = param("superficial", rule=OneOf(("superficial", "mixture")),
                            doc="'superficial': the superficial density eps rho by seed eq 5, the porosity "
                                "taken from the particles at each step; 'mixture': the intrinsic density by the "
                                "divergence of the mixture's volume flux eps u + (1 - eps) v, which is smooth "
                                "across a porosity jump (fesed/sph/fluid.py)")
    conserve_volume: bool = param(False, doc="mixture continuity: take the column mean of the discrete divergence "
                                             "out of the density rate, so the fluid's volume sum m eps/rho stays "
                                             "constant as it does in a closed or periodic column (the sum alone lets "
                                             "the mean density drift; fesed/sph/fluid.py)")
    background_on_particles: bool = param(False, doc="the particles' pressure force takes the pressure gradient the "
                                                      "fluid feels, the background pressure's discrete force included "
                                                      "(seed scheme), so that it does not lift a block whose faces the "
                                                      "fluid crosses (fesed/sph/coupling.py)")
    diffusion_form: str = param("molteni", rule=OneOf(("molteni", "antuono")),
                                doc="'molteni': the diffusion acts on the intrinsic density's differences "
                                    "(Molteni & Colagrossi 2009); 'antuono': on what is left of them after "
                                    "their linear part, by a renormalised gradient (Antuono et al. 2012), so a "
                                    "pressure gradient (a block's, hydrostatics) drives no mass flux")
    scheme: str = param("seed", rule=OneOf(("seed", "transport")),
                        doc="'seed': the background pressure P_0 acts in the momentum equation (seed eq 7); "
                            "'transport': only in the particles' transport velocity (Adami, Hu & Adams 2013), "
                            "which keeps the particle distribution regular (fesed/sph/fluid.py)")
    background_pressure: float | None = param(None, unit="Pa", rule=NON_NEGATIVE,
                                              doc="P_0 added to the equation of state (seed eq 9), applied in the "
                                                  "volume form (fesed/sph/fluid.py): a restoring force against the "
                                                  "tensile instability where the particles' disturbance is "
                                                  "negative; default 10 x the pressure the fluid carries under the "
                                                  "particles, a third of that under the mixture continuity "
                                                  "(fesed/sph/acoustics.py); 0: none")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Numerics:
    """Method, time stepping and resolution."""

    method: str = param("dem-cfd", rule=OneOf(METHODS), doc="fluid method")
    t_end: float = param(unit="s", rule=POSITIVE, doc="simulated time")
    dt: float | None = param(None, unit="s", rule=POSITIVE,
                             doc="fluid time step; default tau_p/10 as in the seed")
    dem_substeps: int = param(10, rule=AT_LEAST_ONE, doc="DEM steps per fluid step")
    dt_dem: float | None = param(None, unit="s", rule=POSITIVE,
                                 doc="DEM time step; default dt/dem_substeps")
    cell_size: float = param(5.0e-4, unit="m", rule=POSITIVE, doc="fluid mesh cell size")
    mesh: str = param("unstructured", rule=OneOf(("unstructured", "structured")),
                      doc="fluid mesh (DEM-CFD): 'unstructured' (gmsh Delaunay; its nodes differ between "
                          "gmsh versions) or 'structured' (round(L/cell_size) layers along each edge, six "
                          "tetrahedra per box; the same mesh from every gmsh version)")
    kernel_width: float | None = param(None, unit="m", rule=POSITIVE,
                                       doc="support radius of the coupling kernel; default 2 max(d, cell_size)")
    porosity_scheme: str = param("kernel", rule=OneOf(("kernel", "cell")),
                                 doc="particles -> fluid (DEM-CFD): 'kernel' smoothing onto P1 nodes "
                                     "(kernel_width), or 'cell' volume counting in the boxes of a grid, one "
                                     "value per mesh cell (the seed's DEM-CFD; fesed/coupling/cells.py)")
    pic_cell_size: float | None = param(None, unit="m", rule=POSITIVE,
                                        doc="cell scheme: grid cell edge; default the lattice cells of a block "
                                            "arrangement (the mesh then has the block's top and bottom as faces), "
                                            "else cell_size")
    fluid_model: str = param("A", rule=OneOf(("A", "B")),
                             doc="volume-averaged NS: A (-eps grad p, seed eq 2) or B (-grad p, beta/eps)")
    fluid_solver: str = param("iterative", rule=OneOf(("iterative", "mumps")),
                              doc="FGMRES + Schur fieldsplit + BoomerAMG, or MUMPS LU (small meshes)")
    bdf_order: int = param(2, rule=OneOf((1, 2)), doc="BDF order of the fluid time stepping")
    counterflow: str = param("implicit", rule=OneOf(("implicit", "lagged")),
                             doc="DEM-CFD two-way: the fluid's response to a particle's velocity between fluid "
                                 "solves, 'implicit' (the counter-flow and its pressure force linearised about "
                                 "the last solve: dense blocks settle at any fluid step) or 'lagged' (held at the "
                                 "last solve: a block denser than eps 0.7 oscillates at large steps; "
                                 "fesed/dem/sampled_fluid.py)")
    self_disturbance: str = param("none", rule=OneOf(("none", "subtract")),
                                  doc="DEM-CFD kernel coupling: 'subtract' solves each particle's own disturbance of "
                                      "the fluid apart and reads the fluid at the particle without it (the "
                                      "undisturbed velocity its drag law assumes; one more fluid solve per particle "
                                      "and step, fesed/coupling/disturbance.py), 'none' reads the fluid as solved")
    petsc: dict[str, str] = param(factory=dict, doc="extra PETSc options of the fluid solver (no prefix)")
    sph: SPHNumerics = param(factory=SPHNumerics, doc="SPH fluid settings (method sph-dem)")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Output:
    """What a run writes, and how often it reports."""

    directory: str = param("", doc="results folder; default results/<case name>")
    sample_interval: float | None = param(None, unit="s", rule=POSITIVE,
                                          doc="simulated time between time-series rows; default every step")
    xdmf: bool = param(True, doc="write XDMF fields")
    progress_interval: float = param(10.0, unit="s", rule=NON_NEGATIVE,
                                     doc="wall time between progress lines (0: none)")
    checkpoint_interval: float | None = param(None, unit="s", rule=NON_NEGATIVE,
                                              doc="simulated time between checkpoints (fesed run --restart "
                                                  "resumes from the last); default t_end / 10; 0: none")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Case:
    """One scene."""

    name: str = param(doc="case name (results folder)")
    description: str = param("", doc="free text")
    domain: Domain = param(factory=Domain)
    fluid: Fluid = param(factory=Fluid)
    particles: Particles = param(doc="the particles")
    effects: tuple = param(convert=_effects, doc="effect = { parameters } for each effect")
    numerics: Numerics = param(doc="method, time steps and resolution")
    output: Output = param(factory=Output)
    source: str = dataclasses.field(default="<case>", compare=False, metadata={"internal": True})

    def has(self, effect):
        """Whether the scene calls for ``effect``."""
        return any(name == effect for name, _ in self.effects)

    def effect(self, effect):
        """The parameters of ``effect`` (KeyError when it is not named)."""
        for name, params in self.effects:
            if name == effect:
                return params
        raise KeyError(effect)

    @property
    def fluid_convection(self):
        """The fluid's convection term: the fluid_inertia effect's, "none" without it."""
        return self.effect("fluid_inertia").convection if self.has("fluid_inertia") else "none"

    @property
    def kernel_radius(self):
        """The coupling kernel's support radius [m]: numerics.kernel_width or 2 max(d, h)."""
        n = self.numerics
        return n.kernel_width or 2.0 * max(self.particles.diameter, n.cell_size)

    @property
    def sph_spacing(self):
        """Initial SPH particle spacing [m]: numerics.sph.spacing, else numerics.cell_size, and
        for a block no more than SPH_BLOCK_EDGE_RATIO H / (2 smoothing_factor) (1.333e-4 m, h =
        2 d, for the seed's 4 mm blocks)."""
        s = self.numerics.sph
        if s.spacing:
            return s.spacing
        arr = self.particles.arrangement
        if isinstance(arr, Block) and not block_spans_z(arr, self.domain):
            return min(self.numerics.cell_size, block_edge_spacing(arr, s.smoothing_factor))
        return self.numerics.cell_size

    @property
    def effect_names(self):
        return tuple(name for name, _ in self.effects)
