"""The studies' ladders: which settings each study sweeps, for which scene and method.

Scenes are the case files of ``cases/``; a point changes only what its knob names (the rest
is the case's default). Knobs:

- ``cell_size`` (DEM-CFD mesh size h, kernel radius R held fixed) and ``spacing`` (SPH
  lattice spacing dx; the smoothing length is 1.5 dx),
- ``kernel_width`` (DEM-CFD kernel support radius R; SPH smoothing factor h/dx),
- ``time_step_ratio`` (fluid step over DEM step, the DEM step held at tau_p/100: seed Fig 5),
- ``density`` (particle density, to sweep the Reynolds number: seed Fig 2),
- ``porosity`` (block porosity: seed Fig 4).

``quick`` ladders are the two-point versions the default test suite runs.

The bed study's scenes report their own error (fesed/study/sweep.py ``scene_error``): a packed
bed's worst level against its drag law (Ergun), a suspension's hindered velocity against its
drag law's mean field.
"""

from fesed.physics.settling import relaxation_time
from fesed.materials import FLUIDS, PARTICLE_DENSITY, PARTICLE_DIAMETER
from fesed.study.sweep import StudyPoint

SPS = ("sps_water", "sps_water_glycerol")
FLUID_OF = {"sps_water": "water", "sps_water_glycerol": "water-glycerol", "sps_air": "air",
            "sps_air_two_way": "air"}
POROSITIES = (0.6, 0.7, 0.8, 0.9)
#: SPH lattice spacings that tile the 4 mm periodic width (4 mm / n) with the kernel support
#: 2h = 3 dx below half of it (n >= 7).
SPH_SPACINGS = (4e-3 / 7, 5e-4, 4e-4, 4e-3 / 12)


def tau(scene, density=PARTICLE_DENSITY):
    """Particle relaxation time [s] in the scene's fluid."""
    return relaxation_time(PARTICLE_DIAMETER, density, FLUIDS[FLUID_OF[scene]][1])


def dem_cfd_cell(scene, h, radius=2e-3):
    return StudyPoint(scene, "dem-cfd", "cell_size", h, (f"numerics.cell_size={h!r}", f"numerics.kernel_width={radius!r}"))


def dem_cfd_kernel(scene, radius, h=1e-3):
    return StudyPoint(scene, "dem-cfd", "kernel_width", radius,
                      (f"numerics.cell_size={h!r}", f"numerics.kernel_width={radius!r}"))


def dem_cfd_ratio(scene, ratio, h=1e-3, radius=2e-3):
    """Fluid step = ratio x DEM step, the DEM step tau_p/100 (seed Fig 5: the fluid step varies)."""
    dt_dem = tau(scene) / 100
    dt = ratio * dt_dem
    return StudyPoint(scene, "dem-cfd", "time_step_ratio", ratio,
                      (f"numerics.cell_size={h!r}", f"numerics.kernel_width={radius!r}", f"numerics.dt={dt!r}",
                       f"numerics.dem_substeps={ratio}", f"output.sample_interval={max(dt, tau(scene) / 10)!r}"))


def sph_spacing(scene, dx, extra=()):
    return StudyPoint(scene, "sph-dem", "spacing", dx, (f"numerics.sph.spacing={dx!r}",) + tuple(extra))


def sph_kernel(scene, factor, dx=5e-4):
    """SPH smoothing length h = factor x dx (the kernel support is 2h)."""
    return StudyPoint(scene, "sph-dem", "kernel_width", factor,
                      (f"numerics.sph.spacing={dx!r}", f"numerics.sph.smoothing_factor={factor!r}"))


def block(eps, method, h=None, radius=None, knob="porosity", value=None):
    """A block at its case file's settings (DEM-CFD: cell-volume porosity, h = 0.25 mm; SPH-DEM:
    spacing 4 mm / 30 and the block's acoustics), ``h`` the mesh size or SPH spacing instead;
    ``radius`` runs DEM-CFD with the kernel scheme of that radius, for comparison."""
    scene = f"cpb_{round(100 * eps):03d}"
    sets = ()
    if method == "dem-cfd":
        sets += (f"numerics.cell_size={h!r}",) if h else ()
        sets += ("numerics.porosity_scheme=kernel", f"numerics.kernel_width={radius!r}") if radius else ()
    elif h:
        sets += (f"numerics.sph.spacing={h!r}",)
    return StudyPoint(scene, method, knob, eps if value is None else value, sets)


def accuracy_cost(quick=False):
    """Points of the accuracy-against-cost study (``quick``: two points per method)."""
    if quick:
        return [dem_cfd_kernel("sps_water_glycerol", 1e-3), dem_cfd_kernel("sps_water_glycerol", 2e-3),
                sph_kernel("sps_water_glycerol", 1.2, 4e-4), sph_kernel("sps_water_glycerol", 1.9, 4e-4)]
    pts = []
    for scene in SPS:
        pts += [dem_cfd_cell(scene, h) for h in (1e-3, 7.07e-4, 5e-4)]
        pts += [dem_cfd_kernel(scene, r) for r in (1e-3, 1.5e-3)]
        pts += [dem_cfd_ratio(scene, r) for r in (2, 5, 10, 20, 50)]
        pts += [sph_spacing(scene, dx) for dx in SPH_SPACINGS]
        pts += [sph_kernel(scene, f) for f in (1.2, 1.9)]
    pts += [StudyPoint("sps_air", "dem-cfd", "one_way", 0.0, one_way=True)]
    pts += [sph_spacing("sps_air_two_way", dx) for dx in SPH_SPACINGS[:2]]
    pts += [block(0.8, "dem-cfd", h, knob="cell_size", value=h) for h in (5e-4, 2.5e-4)]
    pts += [block(0.8, "dem-cfd", 2.5e-4, 5e-4, knob="kernel_width", value=5e-4)]   # the kernel scheme, R = 2 h
    pts += [block(0.8, "sph-dem", dx, knob="spacing", value=dx) for dx in (4e-3 / 20, 4e-3 / 30)]
    return pts


def mesh_resolution(quick=False):
    """The coupled single-particle mesh study: h refined by sqrt(2) at a fixed kernel radius."""
    cells = (1.414e-3, 1e-3) if quick else (1e-3, 7.07e-4, 5e-4)
    return [dem_cfd_cell("sps_water_glycerol", h) for h in cells]


def figure_points():
    """Points the seed's figures need beyond the accuracy-cost ladders, by figure."""
    fig1 = []
    for scene in ("sps_air", "sps_water", "sps_water_glycerol"):
        fig1.append(StudyPoint(scene, "dem-cfd", "one_way", 0.0, one_way=True))
    for scene in SPS:
        fig1.append(StudyPoint(scene, "dem-cfd", "default", 0.0))
        fig1.append(StudyPoint(scene, "sph-dem", "default", 0.0))
    fig1.append(StudyPoint("sps_air_two_way", "sph-dem", "default", 0.0))
    fig2 = [reynolds_point(method, law, rho) for method in ("dem-cfd", "sph-dem")
            for law in ("stokes", "di_felice", "coulson_richardson") for rho in REYNOLDS_DENSITIES]
    fig4 = [block(eps, m) for eps in POROSITIES for m in ("dem-cfd", "sph-dem")]
    fig5 = [dem_cfd_ratio(scene, r) for scene in SPS for r in (2, 5, 10, 20, 50)]
    return {"fig1": fig1, "fig2": fig2, "fig4": fig4, "fig5": fig5}


#: Particle densities of the Reynolds-number sweep in water (seed Fig 2: Re up to about 10).
REYNOLDS_DENSITIES = (1500.0, 2500.0, 5000.0, 10000.0)


def reynolds_point(method, law, density):
    """A particle of ``density`` settling from near the top of the water column for 10 tau_p."""
    t = tau("sps_water", density)
    sets = [f"particles.density={density!r}", f"effects.drag.law=\"{law}\"",
            "particles.arrangement.position=[2.0e-3, 2.0e-3, 5.5e-3]",
            f"numerics.t_end={10 * t!r}", f"numerics.dt={t / 10!r}", f"output.sample_interval={t / 10!r}"]
    if method == "dem-cfd":
        sets += ["numerics.cell_size=1e-3", "numerics.kernel_width=2e-3"]
    else:
        sets += [f"numerics.sph.spacing={SPH_SPACINGS[0]!r}"]
    return StudyPoint("sps_water", method, f"density:{law}", density, tuple(sets))


#: SPH spacings that tile the bed and suspension columns' 1 mm width (1 mm / n) with 2h below
#: half of it: h/d from 0.7 to 2.1.
BED_SPH_SPACINGS = (1e-3 / 20, 1e-3 / 14, 1e-3 / 10, 1e-3 / 7)


def beds(quick=False):
    """Points of the bed study: a packed bed (inlet column: DEM-CFD mesh size and kernel width;
    driven column: SPH spacing) and the periodic suspension at solid fraction 0.1 (DEM-CFD mesh
    size, kernel width and fluid step; SPH spacing). ``quick``: the driven bed's first level at
    two SPH spacings."""
    if quick:
        return [StudyPoint("packed_bed_driven", "sph-dem", "spacing", dx, (f"numerics.sph.spacing={dx!r}",
                                                                             "numerics.t_end=1.2e-3"))
                for dx in (BED_SPH_SPACINGS[0], BED_SPH_SPACINGS[-1])]
    pts = [StudyPoint("packed_bed", "dem-cfd", "cell_size", h, (f"numerics.cell_size={h!r}",))
           for h in (5e-4, 3.5e-4, 2.5e-4)]
    pts += [StudyPoint("packed_bed", "dem-cfd", "kernel_width", r,
                       ("numerics.porosity_scheme=kernel", f"numerics.kernel_width={r!r}")) for r in (5e-4, 2.5e-4)]
    pts += [sph_spacing("packed_bed_driven", dx) for dx in BED_SPH_SPACINGS]
    pts += [StudyPoint("hindered_settling", "dem-cfd", "cell_size", h,
                       (f"numerics.cell_size={h!r}", f"numerics.kernel_width={max(h, 5e-4)!r}")) for h in (5e-4, 2.5e-4)]
    pts += [StudyPoint("hindered_settling", "dem-cfd", "kernel_width", r, (f"numerics.kernel_width={r!r}",))
            for r in (2.5e-4, 3.5e-4)]
    tau_p = relaxation_time(PARTICLE_DIAMETER, PARTICLE_DENSITY, FLUIDS["water"][1])
    pts += [StudyPoint("hindered_settling", "dem-cfd", "fluid_step", k,
                       (f"numerics.dt={tau_p / k!r}", f"output.sample_interval={tau_p / k!r}")) for k in (2.5, 5.0)]
    pts += [sph_spacing("hindered_settling", dx) for dx in BED_SPH_SPACINGS[2:]]
    return pts
