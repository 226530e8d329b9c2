r"""The hard-case suite: scenes known to break coupled fluid-particle codes, and what a stable
run of each must show (tests/stability/, ``scripts/stability_report.py``).

A :class:`HardCase` is a case file of ``cases/`` plus ``--set`` overrides, so any of them can be
rerun by hand (``fesed run cases/FILE --set ...``). :func:`measure` reads what the run wrote
(``timeseries.csv``, ``particles.h5``, ``summary.json``'s diagnostics) and returns the
quantities the suite bounds:

- ``finite``: every number of the time series and every particle position and velocity
  finite;
- ``max_speed`` against ``speed_bound`` [m/s]: no settling particle outruns
  ``SPEED_MARGIN`` times the terminal velocity of one free sphere in the scene's fluid with
  its drag law (particles in a block, a bed or a cloud are hindered, so slower); without
  gravity nothing can exceed :math:`\sqrt{2 E_0/m}`, the speed of one particle holding all
  the initial kinetic energy. (An accuracy measure, the terminal-velocity error against the
  scene's reference, is reported beside it but not bounded here: issues 5 and 6 test it.)
- ``kinetic_energy_max`` against ``kinetic_energy_bound`` [J]: :math:`N m v_b^2/2` for the
  speed bound :math:`v_b`, or :math:`E_0` when collisions and drag only dissipate;
- ``particles``: the count at the last output equals the count at the start;
- ``solid_volume_error``: DEM-CFD, the largest relative difference over all steps between
  the solid volume on the mesh, :math:`\int(1-\varepsilon)\,dx`, and :math:`\sum V_j`;
- ``continuity_residual``: DEM-CFD, the largest discrete continuity residual of the sampled
  steps, as a fraction of the flux of the largest velocity through one cell face
  (fesed/fem/vans.py :meth:`continuity_residual`);
- ``pressure_growth`` / ``density_growth``: the pressure disturbance from hydrostatic
  (DEM-CFD) or the SPH density deviation, per unit mean particle speed (a disturbance that
  a particle causes scales with its speed, which is still rising in a run shorter than its
  relaxation time; in a scene held by a flow, ``domain.flow_velocity`` or ``flow_schedule``,
  the flow drives it and the particles' mean speed is near zero, so it is taken as it is), its
  largest value over the last third of the run divided by that over the middle third: a
  transient that is still developing (the column's viscous time is seconds) grows slowly, an
  instability grows by orders of magnitude, so the bound is ``GROWTH_LIMIT`` = 2;
  ``density_growth_about_mean`` the same for the SPH density's deviation about the fluid's mean
  density, reported: in a closed column a uniform offset exerts no force, so it cannot be a
  mode, but it drifts where the discrete continuity does not conserve the fluid's volume;
- ``pressure_oscillation`` / ``density_oscillation``: the step-to-step oscillation of the same
  series, the largest second difference :math:`|d_{k+1} - 2 d_k + d_{k-1}|` over the last
  third of the run (after the start-up) relative to the largest :math:`|d|`: a smooth series gives a small number,
  a 2-step (checkerboard-in-time) oscillation one near 4; bounded by ``OSCILLATION_LIMIT``;
- ``plateau_drift``: where a case names the fraction of its run after which it is on its
  plateau (``plateau``), the spread of the mean settling velocity (or the series the case
  names, ``plateau_of``: a held bed's pressure drop) from there to the end,
  (max - min) / |mean over the last 10 %|: a plateau that drifts or swings shows it, bounded by
  ``drift`` where the case gives one;
- ``momentum_decay_error`` (the granular gas): with equal spheres, linear (Stokes) drag
  against still fluid and collisions that conserve momentum, the total momentum decays as
  :math:`P_0 e^{-t/\tau_p}` exactly; the largest relative deviation from it.
"""

import dataclasses
import math
import pathlib

import numpy as np

from fesed.output.results import series_columns

#: A settling particle's speed bound, in terminal velocities of the scene's reference.
SPEED_MARGIN = 1.5
#: The largest allowed growth of a disturbance between the middle and the last third of a run.
GROWTH_LIMIT = 2.0
#: The largest allowed step-to-step oscillation of a disturbance, relative to its size.
OSCILLATION_LIMIT = 0.25
#: The plateau drift an SPH-DEM block may show: a plateau within 3 % of eq 20 on either side.
SPH_BLOCK_DRIFT = 0.06


@dataclasses.dataclass(frozen=True)
class HardCase:
    """One hard scene: ``case`` (a file of cases/) with ``sets``; ``slow`` ones are excluded
    from the default test run; ``compare_ranks``: also run on 1 rank and compare."""

    name: str
    case: str
    sets: tuple
    why: str
    slow: bool = False
    compare_ranks: bool = False
    rank_sets: tuple = ()          # extra overrides of the 1-vs-2-rank comparison (a tight solver)
    refused: str = ""              # a setting known to fail: the advisor must refuse it (the quantity it names)
    terminal_error: float | None = None   # where the scene reaches its plateau: the bound on its error
    slow_ranks: bool = False       # the 1-vs-2-rank comparison is slow-marked
    plateau: float | None = None   # the fraction of the run after which it is on its plateau
    drift: float | None = None     # the bound on the plateau's drift (plateau_drift)
    plateau_of: str = "v_mean_z [m/s]"   # the time-series column whose plateau drift is measured

    @property
    def overrides(self):
        return ("output.progress_interval=0",) + self.sets


_COARSE = ("numerics.cell_size=1e-3",)
_AIR_WALLED = ("domain.periodic=[true, true, false]", "effects.buoyancy=false", "effects.two_way={}",
               "effects.pressure_gradient={}", "effects.fluid_inertia={}", "numerics.kernel_width=2e-3")
#: The 1-vs-2-rank comparison: 5 fluid steps, Krylov solves to round-off.
_TIGHT_SHORT = ("numerics.petsc={ksp_rtol='1e-13'}", "numerics.t_end=7.8e-4")
_SMALL_BLOCK = ("domain.size=[2e-3, 2e-3, 3e-3]", "particles.arrangement.center=[1e-3, 1e-3, 1.5e-3]",
                "particles.arrangement.extent=[2e-3, 2e-3, 2e-3]", "numerics.cell_size=5e-4",
                "numerics.porosity_scheme=kernel", "numerics.kernel_width=5e-4", "numerics.t_end=3.12e-3",
                "output.xdmf=false")
#: a seed block in a 1 x 1 mm cross-section of the column (periodic: the same block), the seed's
#: cell porosity; 30 fluid steps of tau_p/10 (it is on eq 20 within 0.1 % after 20)
_SLAB_BLOCK = ("domain.size=[1e-3, 1e-3, 6e-3]", "particles.arrangement.center=[5e-4, 5e-4, 3e-3]",
               "particles.arrangement.extent=[1e-3, 1e-3, 4e-3]", "numerics.t_end=4.68e-3", "output.xdmf=false")
#: a seed block by SPH-DEM in a 1 x 1 mm section of the seed's column (the same 1-D flow)
_SPH_SLAB_BLOCK = ("numerics.method=sph-dem", "domain.size=[1e-3, 1e-3, 6e-3]",
                   "particles.arrangement.center=[5e-4, 5e-4, 3e-3]", "particles.arrangement.extent=[1e-3, 1e-3, 4e-3]",
                   "output.sample_interval=5e-4", "output.xdmf=false")
_BED = ("domain.size=[1e-3, 1e-3, 3e-3]", "particles.arrangement.region_min=[0.0, 0.0, 5.2e-5]",
        "particles.arrangement.region_max=[1e-3, 1e-3, 2.8e-3]", "fluid.name=water",
        "effects.drag={law='di_felice'}", "effects.two_way={}", "effects.pressure_gradient={}",
        "effects.fluid_inertia={}", "effects.contacts.stiffness=1.0", "numerics.dt_dem=1.56e-6", "numerics.cell_size=2.5e-4",
        "numerics.kernel_width=5e-4", "numerics.dt=1.56e-4", "numerics.t_end=1.872e-3",
        "output.sample_interval=1.56e-4", "output.xdmf=false")
_GAS = ("domain.size=[2e-3, 2e-3, 1e-3]", "domain.periodic=[true, true, true]", "fluid.name=air",
        "particles.arrangement.count=1000", "particles.arrangement.region_min=[0.0, 0.0, 0.0]",
        "particles.arrangement.region_max=[2e-3, 2e-3, 1e-3]", "particles.arrangement.velocity=[0.3, 0.1, 0.0]",
        "particles.arrangement.velocity_spread=0.05", "effects.gravity=false", "effects.drag={law='stokes'}",
        "effects.contacts.stiffness=1.0", "numerics.dt_dem=1.6e-6", "numerics.t_end=0.012",
        "output.sample_interval=4e-4")

HARD_CASES = (
    HardCase("air_two_way_dem_cfd", "sps_air.toml",
             _AIR_WALLED + _COARSE + ("numerics.dt=7.47e-4", "numerics.t_end=2.241e-2"),
             "gas-solid two-way coupling, density ratio 2083, in a walled column (DEM-CFD)",
             compare_ranks=True, rank_sets=("numerics.petsc={ksp_rtol='1e-13'}", "numerics.t_end=7.47e-3")),
    HardCase("air_two_way_sph", "sps_air_two_way.toml", ("numerics.t_end=0.03", "output.sample_interval=2.5e-3"),
             "gas-solid two-way coupling, density ratio 2083, periodic column (SPH-DEM), 30 ms",
             compare_ranks=True, rank_sets=("numerics.t_end=5e-3",)),
    HardCase("block_eps_060", "cpb_060.toml", _SMALL_BLOCK,
             "porous block eps = 0.6 (2 x 2 x 2 mm, 6.2k particles): Di Felice drag at its stiffest",
             compare_ranks=True, rank_sets=_TIGHT_SHORT, slow_ranks=True),
    HardCase("block_eps_050", "cpb_060.toml", _SMALL_BLOCK + ("particles.arrangement.porosity=0.5",
                                                              "numerics.dt=3.12e-5", "numerics.dem_substeps=2",
                                                              "numerics.t_end=9.36e-4"),
             "porous block eps = 0.5 (2 x 2 x 2 mm, 7.6k particles), denser than the seed's range, fluid step tau_p/50",
             slow=True),
    HardCase("block_eps_050_tau_p_10_lagged", "cpb_060.toml",
             _SMALL_BLOCK + ("particles.arrangement.porosity=0.5", "numerics.counterflow='lagged'"),
             "porous block eps = 0.5 at the seed's fluid step tau_p/10, lagged coupling: the pressure-gradient "
             "force has multiplier -0.92, the block oscillated (0.19-0.80 mm/s) without settling",
             refused="block_coupling_multiplier"),
    HardCase("block_eps_050_tau_p_10", "cpb_060.toml", _SLAB_BLOCK + ("particles.arrangement.porosity=0.5",),
             "porous block eps = 0.5 (cell porosity, 1 x 1 x 4 mm, 3.8k particles) at the seed's fluid step "
             "tau_p/10, implicit counter-flow: settles on eq 20 in 21 steps", terminal_error=0.03, slow=True,
             plateau=0.8, drift=1e-3),
    HardCase("block_eps_050_tau_p", "cpb_060.toml",
             _SLAB_BLOCK + ("particles.arrangement.porosity=0.5", "numerics.dt=1.56e-3", "numerics.t_end=1.56e-2",
                            "output.sample_interval=1.56e-3"),
             "porous block eps = 0.5 at a fluid step of tau_p, implicit counter-flow", terminal_error=0.03, slow=True,
             plateau=0.8, drift=1e-3),
    HardCase("block_eps_060_tau_p", "cpb_060.toml",
             _SLAB_BLOCK + ("numerics.dt=1.56e-3", "numerics.t_end=1.56e-2", "output.sample_interval=1.56e-3"),
             "porous block eps = 0.6 at a fluid step of tau_p, implicit counter-flow", terminal_error=0.03, slow=True,
             plateau=0.8, drift=1e-3),
    HardCase("cell_equals_diameter", "sps_water.toml",
             ("domain.size=[1e-3, 1e-3, 1.5e-3]", "particles.arrangement.position=[5e-4, 5e-4, 1e-3]",
              "numerics.cell_size=1e-4", "numerics.kernel_width=2e-4", "numerics.t_end=1.56e-3", "output.xdmf=false"),
             "cells as small as the particle (h = d), kernel radius 2 d", slow=True),
    HardCase("fluid_step_10_tau_p", "sps_water.toml",
             _COARSE + ("numerics.dt=1.56e-2", "numerics.dem_substeps=10", "numerics.t_end=0.156",
                        "output.sample_interval=1.56e-2"),
             "fluid step of 10 tau_p (the DEM sub-step is tau_p): exact drag integration",
             compare_ranks=True, rank_sets=("numerics.petsc={ksp_rtol='1e-13'}",), terminal_error=0.01),
    HardCase("main_job_10x", "sps_water.toml", ("numerics.t_end=0.2", "output.xdmf=false"),
             "the main job for 10 times its run (0.2 s, 130 tau_p; the sphere settles 1.9 mm, to 11 d "
             "from the bottom wall), reading the fluid less its own disturbance (fesed/coupling/disturbance.py)",
             slow=True, plateau=0.1, drift=1e-3),
    HardCase("main_job_10x_as_solved", "sps_water.toml", ("numerics.t_end=0.2", "output.xdmf=false",
                                                          "numerics.self_disturbance=none"),
             "the main job for 10 times its run, reading the kernel-averaged fluid as solved (the seed's "
             "coupling): the sphere's own disturbance, sampled back, drifts it", slow=True, plateau=0.1),
    HardCase("settling_bed_1000", "pour_bed.toml", _BED + ("particles.arrangement.count=1000",),
             "10^3 spheres settling onto the bottom wall, contacts and two-way coupling",
             compare_ranks=True, rank_sets=_TIGHT_SHORT, slow_ranks=True),
    HardCase("settling_bed_10000", "pour_bed.toml",
             tuple(s for s in _BED if not s.startswith("domain.size") and not s.startswith("particles.arrangement.region"))
             + ("particles.arrangement.count=10000", "particles.arrangement.region_min=[0.0, 0.0, 5.2e-5]",
                "particles.arrangement.region_max=[4e-3, 4e-3, 2.6e-3]"),
             "10^4 spheres settling onto the bottom wall in the seed's column, contacts and two-way coupling",
             slow=True),
    HardCase("sediment_bed", "sediment_bed.toml", ("output.xdmf=false",),
             "a suspension of 1528 spheres (solid fraction 0.2) settling into a sediment on the bottom wall, "
             "1.5 s, fluid step tau_p/2.5", slow=True),
    HardCase("fluidised_bed_1s", "fluidised_bed_driven.toml",
             ("numerics.dt=6.24e-4", "numerics.t_end=1.0", "output.sample_interval=3.12e-3", "output.xdmf=false"),
             "765 spheres fluidised by water in a driven column for 1 s (640 tau_p, 1603 fluid steps of "
             "tau_p/2.5), contacts: the pressure drop holds the bed's buoyant weight", slow=True, plateau=0.1,
             drift=1e-2, plateau_of="pressure_drop [Pa]", compare_ranks=True,
             rank_sets=("numerics.petsc={ksp_rtol='1e-13'}", "numerics.t_end=6.24e-3")),
    HardCase("granular_gas_crossing", "pour_bed.toml", _GAS,
             "10^3 colliding spheres in air crossing periodic and rank boundaries continuously",
             compare_ranks=True),
    *(HardCase(f"sph_block_eps_0{e}_50ms", f"cpb_0{e}.toml",
               _SPH_SLAB_BLOCK + ("numerics.t_end=0.05", "numerics.sph.continuity='mixture'",
                                  "numerics.sph.conserve_volume=true", "numerics.sph.background_on_particles=true"),
               f"SPH-DEM block eps = 0.{e // 10} (1 x 1 x 6 mm column) for 50 ms, {steps} fluid steps, with the "
               "mixture continuity, the fluid's volume held and the background pressure's force on the particles: "
               "seed eq 5 went wrong after 2500-3600 steps",
               slow=True, plateau=0.1, drift=SPH_BLOCK_DRIFT)
      for e, steps in ((60, 21126), (70, 13380), (80, 13380), (90, 13380))),
    HardCase("long_sph_water", "sps_water.toml", ("numerics.method=sph-dem", "numerics.self_disturbance=none",
                                                  "numerics.t_end=0.1", "output.xdmf=false"),
             "SPH-DEM for 5 times the seed's run (0.1 s, 64 tau_p)"),
)


def hard_case(name):
    for c in HARD_CASES:
        if c.name == name:
            return c
    raise KeyError(f"no hard case {name!r}; there are: {', '.join(c.name for c in HARD_CASES)}")


def _series(path):
    return series_columns(pathlib.Path(path).read_text())


def _growth(t, values, speed=None):
    """max over the last third of the run / max over the middle third (of values / speed)."""
    if speed is not None:
        moving = np.abs(speed) > 0
        t, values = t[moving], np.abs(values[moving]) / np.abs(speed[moving])
    if not len(t):
        return None
    t_end = t[-1]
    mid = values[(t > t_end / 3) & (t <= 2 * t_end / 3)]
    last = values[t > 2 * t_end / 3]
    if not len(mid) or not len(last):
        return None
    top = float(np.max(np.abs(mid)))
    return float(np.max(np.abs(last))) / top if top > 0 else (0.0 if np.max(np.abs(last)) == 0 else math.inf)


def _oscillation(values):
    """max |second difference| over the last third / max |values| (None if too short)."""
    d = np.asarray(values, float)
    if len(d) < 5 or not np.abs(d).max() > 0:
        return None
    second = np.abs(d[2:] - 2.0 * d[1:-1] + d[:-2])
    return float(second[(2 * len(second)) // 3:].max() / np.abs(d).max())


def _particle_outputs(folder):
    import h5py

    path = pathlib.Path(folder) / "particles.h5"
    if not path.exists():
        return None
    out = []
    with h5py.File(path) as f:
        k = 0
        while f"step_{k}" in f:
            g = f[f"step_{k}"]
            out.append((float(g.attrs["time"]), g["x"][...], g["velocity"][...]))
            k += 1
    return out


def settling_speed(case):
    """[m/s] the terminal velocity of one free sphere in the scene's fluid, with its drag law."""
    from fesed.physics import settling

    p, f = case.particles, case.fluid
    rho = f.density if (case.has("buoyancy") or case.has("pressure_gradient")) else 0.0
    return settling.terminal_velocity(case.effect("drag").law, p.diameter, p.density, rho, f.viscosity,
                                      case.effect("gravity").g)


def measure(summary, folder, case, plateau=None, plateau_of="v_mean_z [m/s]"):
    """The quantities of the module docstring for a finished run of ``case`` in ``folder``
    (``plateau``, ``plateau_of``: the hard case's)."""
    d = summary["diagnostics"]
    s = _series(pathlib.Path(folder) / "timeseries.csv")
    t = s["t [s]"]
    out = {"wall_time": summary["wall_time"], "ranks": summary["ranks"], "samples": len(t)}
    finite = all(np.all(np.isfinite(v)) for v in s.values())
    p = case.particles
    m = p.density * math.pi / 6 * p.diameter**3
    n = d["particles"]
    ke = s["kinetic_energy [J]"]
    if case.has("gravity") and case.has("drag"):
        bound = SPEED_MARGIN * settling_speed(case)
        ke_bound = 0.5 * n * m * bound**2
    else:
        ke_bound = float(ke[0])
        bound = math.sqrt(2.0 * ke_bound / m)
    outputs = _particle_outputs(folder)
    if outputs:
        finite = finite and all(np.all(np.isfinite(x)) and np.all(np.isfinite(v)) for _, x, v in outputs)
        speeds = [float(np.linalg.norm(v, axis=1).max()) for _, _, v in outputs]
        out["max_speed"] = max(speeds)
        out["particles"] = (len(outputs[0][1]), len(outputs[-1][1]))
    else:                                       # no XDMF: the mean settling speed of the series
        out["max_speed"] = float(np.abs(s["v_mean_z [m/s]"]).max())
    out.update(finite=bool(finite), speed_bound=bound, kinetic_energy_max=float(ke.max()),
               kinetic_energy_bound=ke_bound)
    for key in ("solid_volume_error_max", "continuity_residual_max", "porosity_floored_nodes",
                "porosity_floored_particles", "momentum_exchange_imbalance", "terminal_velocity_error"):
        if key in d:
            out[key] = d[key]
    speed = s["v_mean_z [m/s]"] if case.has("gravity") and not case.domain.has_flow else None
    if "pressure_disturbance [Pa]" in s:
        out["pressure_growth"] = _growth(t, s["pressure_disturbance [Pa]"], speed)
        out["pressure_oscillation"] = _oscillation(s["pressure_disturbance [Pa]"])
        out["pressure_disturbance_max"] = float(s["pressure_disturbance [Pa]"].max())
    if "sph_density_deviation [-]" in s:
        out["density_growth"] = _growth(t, s["sph_density_deviation [-]"], speed)
        out["density_oscillation"] = _oscillation(s["sph_density_deviation [-]"])
        out["density_deviation_max"] = float(s["sph_density_deviation [-]"].max())
    if "sph_density_deviation_about_mean [-]" in s:
        out["density_growth_about_mean"] = _growth(t, s["sph_density_deviation_about_mean [-]"], speed)
    if plateau is not None:
        on = t >= plateau * t[-1]
        v = np.abs(s[plateau_of])
        end = v[t >= 0.9 * t[-1]].mean()
        out["plateau_drift"] = float((v[on].max() - v[on].min()) / end)
    if outputs and not case.has("gravity") and case.has("drag"):
        from fesed.physics.settling import relaxation_time

        tau = relaxation_time(p.diameter, p.density, case.fluid.viscosity)
        p0 = m * outputs[0][2].sum(axis=0)
        errs = [float(np.abs(m * v.sum(axis=0) - p0 * math.exp(-tt / tau)).max() / np.abs(p0).max())
                for tt, _, v in outputs]
        out["momentum_decay_error"] = max(errs)
        out["kinetic_energy_ratio_end"] = float(ke[-1] / ke[0])
    return out
