"""The stability advisor: what a case's numbers say before it runs (``python -m fesed check``).

Every run prints the advisor's findings first; a finding of level ``refuse`` is a setting
that is known to fail (it ends the run before anything is computed, with the remedy), a
``warning`` is a setting that runs but costs accuracy, ``info`` gives the scales the verdicts
come from. The checks and their physics:

- DEM collision time t_c = pi / (omega_0 sqrt(1 - zeta^2)) of the linear spring-dashpot for
  two particles; the DEM step is capped at t_c / steps_per_collision, and below t_c / 50
  restitution is accurate to 0.5 % (tests/dem/test_contacts.py).
- Particle relaxation time tau_p = rho_p d^2 / (18 mu) (seed eq 19). The drag is integrated
  exactly for the frozen fluid (fesed/dem/integrator.py), so the explicit-drag limit
  dt < 2 tau_p does not bind; a fluid step above tau_p is stable but resolves the transient
  only every step (seed Fig 5, docs/study/fig5_time_step_ratio.png).
- Fluid Courant number C = v dt / h of the settling velocity on the mesh (DEM-CFD, convection
  semi-implicit: stable, accurate for C <~ 1).
- Solid fraction an isolated particle deposits at its own position through the coupling
  kernel, phi_0 = V W(0): Wendland C2 in 3-D has W(0) = 21 / (2 pi R^3) for support radius R
  (DEM-CFD) and 21 / (16 pi h^3) for support 2h (SPH, seed eq 4). phi_0 >= 1 - porosity_floor
  drives the porosity to the floor (solid volume no longer conserved): refused.
- SPH (weakly compressible): density error ~ Ma^2 = (v / c)^2, so c >= 10 v for 1 %;
  c <= v (Ma >= 1) breaks the weakly compressible model: refused. Smoothing length h > 2 d
  (Robinson et al. 2014). Step limits: sound-speed CFL cfl h / c, viscous h^2 / (8 nu),
  body force 0.25 sqrt(h / g) (fesed/sph/fluid.py picks the smallest).
- A porous block in SPH without density diffusion grew a layered pressure mode and blew up
  (measured, docs/sph_dem.md): refused.
- A DEM-CFD block: under ``numerics.counterflow = "lagged"`` the pressure-gradient force
  carries the counter-flow's drag back to the particles one fluid step late; with its
  multiplier lambda (:func:`block_coupling_multiplier`) below -0.5 the block's velocity
  oscillates (warned), at -0.9 and below it did not settle (refused; measured, see
  SLOW_DECAY). The implicit counter-flow (the default) has 0 <= lambda < 1 at every step (info).
- Drag-law validity: Stokes drag for Re > 0.5 (seed section 4.1).
- Stokes number St = tau_p v / d, density ratio, added mass 0.5 rho_f / rho_p of the
  particle's inertia (not modelled: it changes the transient, not the terminal velocity).
- Settling distance: a particle settling for t_end at the terminal velocity must not reach a
  wall (the terminal velocity would be measured on the wall).
- Size: DEM particles, mesh cells (about 6 V / h^3 tetrahedra) and SPH particles (V / dx^3)
  beyond what a node's memory holds (about 1-10 kB each) are refused before anything is
  allocated; the number of DEM steps is reported.
"""

import dataclasses
import math

from fesed.physics import settling
from fesed.config.schema import SPH_BLOCK_EDGE_RATIO, Block, FromFile, Single, block_edge_spacing, block_spans_z
from fesed.dem.time_step import time_steps
from fesed.verification.suspensions import SuspensionSamples

LEVELS = ("info", "warning", "refuse")
#: DEM steps per collision below which restitution misses by more than 0.5 %.
ACCURATE_STEPS_PER_COLLISION = 50.0
#: Sound speed over the largest velocity for a 1 % density error (Ma^2).
SOUND_SPEED_FACTOR = 10.0
#: Sizes refused before anything is allocated (about 1 kB per DEM or SPH particle, 10 kB per
#: Taylor-Hood cell with its solver: 50 GB, 100 GB, 50 GB).
MAX_PARTICLES = 5e7
MAX_CELLS = 1e7
MAX_SPH_PARTICLES = 5e7
#: The lagged pressure-gradient coupling of a block (:func:`block_coupling_multiplier`):
#: below lambda = -SLOW_DECAY the block's velocity oscillates from step to step (warning);
#: at or below -NO_DECAY it did not settle (refused). Measured (tests/stability): lambda =
#: -0.58 decays as predicted (fitted -0.64); lambda = -0.92 (eps = 0.5 at tau_p/10) oscillated with a period
#: of about 3.5 steps and did not decay in 20 steps -- the one-variable model leaves out the
#: fluid's inertia, which matters there -- so the refusal starts at 0.9, not at 1.
SLOW_DECAY = 0.5
NO_DECAY = 0.9


@dataclasses.dataclass(frozen=True)
class Finding:
    """One verdict: ``quantity`` = ``value`` against ``limit``; ``remedy`` for warnings and refusals."""

    level: str
    quantity: str
    value: float
    message: str
    limit: float | None = None
    remedy: str = ""
    key: str = ""

    def line(self):
        text = f"{self.level.upper():8s} {self.quantity} = {self.value:.3g}: {self.message}"
        return text + (f" -> {self.remedy}" if self.remedy else "")


def _info(q, v, msg, limit=None):
    return Finding("info", q, v, msg, limit)


def _warn(q, v, msg, limit, remedy):
    return Finding("warning", q, v, msg, limit, remedy)


def _refuse(q, v, msg, limit, remedy, key):
    return Finding("refuse", q, v, msg, limit, remedy, key)


def velocity_scale(case):
    """The scene's velocity [m/s]: the analytic terminal velocity (single particle or block),
    else a single particle's Stokes settling velocity; None without gravity."""
    from fesed.verification.references import settling_reference

    ref = settling_reference(case)
    if ref is not None:
        return ref["terminal_velocity"]
    if not case.has("gravity"):
        return None
    p, f = case.particles, case.fluid
    return abs(settling.stokes_terminal_velocity(p.diameter, p.density, f.density, f.viscosity,
                                                 case.effect("gravity").g)) or None


def advise(case):
    """All findings for ``case``, in the order of the module docstring."""
    out = _sizes(case)
    if refusals(out):
        return out                      # nothing else is worth estimating for a case that cannot be held
    p, f, num = case.particles, case.fluid, case.numerics
    d = p.diameter
    v = velocity_scale(case)
    tau = settling.relaxation_time(d, p.density, f.viscosity)
    dt, dt_dem = time_steps(case, None)
    out += _collisions(case)
    if case.has("drag"):
        out += _relaxation(case, tau, dt, dt_dem)
    two_way = case.has("two_way")
    if two_way and num.method == "dem-cfd":
        out += _dem_cfd(case, v, dt)
    if two_way and num.method == "sph-dem":
        out += _sph(case, v)
    if case.has("drag") and v:
        out += _drag_law(case, v)
        st = tau * v / d
        out.append(_info("stokes_number", st, f"St = tau_p v / d ({tau:.3g} s x {v:.3g} m/s / {d:g} m)"))
    ratio = f.density / p.density
    if not any(case.has(e) for e in ("drag", "buoyancy", "two_way")):
        pass                                              # a dry scene: the fluid plays no part
    elif ratio < 1e-2:
        out.append(_info("density_ratio", ratio, f"added mass negligible: rho_f/rho_p = {ratio:.2g}"))
    else:
        out.append(_info("density_ratio", ratio, f"rho_f/rho_p = {ratio:.2g}: added mass (not modelled) is "
                         f"{0.5 * ratio:.2g} of the particle's inertia; it changes the transient v(t), "
                         "not the terminal velocity"))
    if v:
        out += _distance(case, v)
    return out


def particle_count(case):
    """The number of DEM particles the arrangement makes (a lattice block: (1 - eps) V / V_p)."""
    arr = case.particles.arrangement
    if isinstance(arr, Single):
        return 1
    if isinstance(arr, Block):
        return (1.0 - arr.porosity) * math.prod(arr.extent) / settling.particle_volume(case.particles.diameter)
    if isinstance(arr, FromFile):
        from fesed.output.results import read_particles

        return len(read_particles(arr.path)[0])
    return arr.count


def _cube(ratio):
    """ratio**3, inf where that overflows (a mistyped 5.0e-114 m cell is refused, not a crash)."""
    return math.inf if ratio > 1e100 else ratio**3


def _sizes(case):
    num = case.numerics
    vol = math.prod(case.domain.size)
    n = particle_count(case)
    out = []
    if n > MAX_PARTICLES:
        out.append(_refuse("particles", n, "more DEM particles than one node's memory holds", MAX_PARTICLES,
                           "a larger particle diameter, a smaller block or fewer particles", "particles.arrangement"))
    if case.has("two_way") and num.method == "dem-cfd":
        cells = 6.0 * _cube(vol ** (1 / 3) / num.cell_size)
        if cells > MAX_CELLS:
            out.append(_refuse("mesh_cells", cells, "estimated tetrahedra (6 V / h^3): more than one node's memory "
                               "holds", MAX_CELLS, f"numerics.cell_size >= {(6.0 * vol / MAX_CELLS) ** (1 / 3):.3g} m",
                               "numerics.cell_size"))
        else:
            out.append(_info("mesh_cells", cells, "estimated tetrahedra of the fluid mesh (6 V / h^3)"))
    if case.has("two_way") and num.method == "sph-dem":
        m = _cube(vol ** (1 / 3) / case.sph_spacing)
        if m > MAX_SPH_PARTICLES:
            out.append(_refuse("sph_particles", m, "SPH fluid particles (V / dx^3): more than one node's memory holds",
                               MAX_SPH_PARTICLES, f"numerics.sph.spacing >= {(vol / MAX_SPH_PARTICLES) ** (1 / 3):.3g} m",
                               "numerics.sph.spacing"))
        else:
            out.append(_info("sph_particles", m, "SPH fluid particles (V / dx^3)"))
    return out


def _collisions(case):
    if not case.has("contacts"):
        return [_info("contacts", 0.0, "no contacts in the scene: the DEM step is set by the fluid step alone")]
    from fesed.effects import build_effects

    contact = build_effects(case)["contacts"]
    p = case.particles
    m = p.density * math.pi / 6 * p.diameter**3
    tc = contact.contact_time(0.5 * m)
    _, dt_dem = time_steps(case, contact)
    steps = tc / dt_dem
    out = [_info("collision_time", tc, f"t_c of two particles [s]; DEM step {dt_dem:.3g} s = t_c / {steps:.3g}")]
    if steps < ACCURATE_STEPS_PER_COLLISION:
        out.append(_warn("steps_per_collision", steps, "restitution is accurate to 0.5 % only at >= 50 DEM steps "
                         "per collision", ACCURATE_STEPS_PER_COLLISION,
                         "raise effects.contacts.steps_per_collision or lower numerics.dt_dem"))
    return out


def _relaxation(case, tau, dt, dt_dem):
    out = [_info("relaxation_time", tau, "tau_p = rho_p d^2 / (18 mu) [s] (seed eq 19); the drag update is exact, "
                 f"so the explicit-drag limit 2 tau_p does not bind (DEM step {dt_dem:.3g} s = {dt_dem / tau:.3g} tau_p)")]
    if case.has("two_way") and dt is not None:
        r = dt / tau
        if r > 1.0:
            out.append(_warn("fluid_step_over_tau_p", r, "stable (drag implicit on both sides) but the particle's "
                             "transient is resolved only once per fluid step", 1.0,
                             f"numerics.dt <= tau_p = {tau:.3g} s to resolve v(t) (seed Fig 5)"))
        else:
            out.append(_info("fluid_step_over_tau_p", r, "fluid step / tau_p"))
    return out


def _dem_cfd(case, v, dt):
    num, p = case.numerics, case.particles
    out = []
    h = num.cell_size
    if v and dt:
        c = v * dt / h
        if c > 1.0:
            out.append(_warn("courant_number", c, "the settling particle crosses more than a cell per fluid step",
                             1.0, "lower numerics.dt or coarsen numerics.cell_size"))
        else:
            out.append(_info("courant_number", c, "v dt / h of the settling velocity"))
    if case.has("fluid_inertia") and case.effect("fluid_inertia").convection == "explicit" and dt:
        out.append(_explicit_convection(case, v, dt, h))
    floor = case.effect("two_way").porosity_floor
    if num.porosity_scheme == "cell":
        out += _cell_scheme(case, floor)
    else:
        out += _kernel_scheme(case, floor)
    if isinstance(p.arrangement, Block) and case.has("pressure_gradient") and v and dt:
        out += _block_coupling(case, v, dt)
    return out


#: Largest fluid Courant number of explicit convection (extrapolated BDF2 is stable for advection
#: up to about 0.6; Ascher, Ruuth & Wetton 1995).
EXPLICIT_COURANT = 0.5


def _explicit_convection(case, v, dt, h):
    """Convection on the right-hand side is stable only while the flow crosses less than about
    half a cell per fluid step: the velocity scale is the larger of the settling velocity and a
    driven column's flow (its interstitial velocity at the bed's porosity is not known here)."""
    from fesed.sph.acoustics import largest_flow_velocity

    u = max(v or 0.0, largest_flow_velocity(case.domain))
    c = u * dt / h
    msg = f"fluid Courant number u dt / h = {c:.3g} of the explicit convection (u = {u:.3g} m/s)"
    if c > EXPLICIT_COURANT:
        return _warn("explicit_convection_courant", c, msg + ": explicit convection grows above about 0.6",
                     EXPLICIT_COURANT, "effects.fluid_inertia.convection = 'oseen', or a smaller numerics.dt")
    return _info("explicit_convection_courant", c, msg)


def _cell_scheme(case, floor):
    p, num = case.particles, case.numerics
    if isinstance(p.arrangement, Block) and num.pic_cell_size is None:
        return [_info("cell_solid_fraction", 1.0 - p.arrangement.porosity, "cell-volume porosity on the block's "
                      "lattice cells: one particle per cell, the block's solid fraction exactly, up to its faces")]
    size = num.pic_cell_size or num.cell_size
    phi = math.pi / 6.0 * _cube(p.diameter / size)
    msg = f"solid fraction of one particle in one grid cell of {size:g} m (cell-volume porosity)"
    if phi >= 1.0 - floor:
        return [_refuse("cell_solid_fraction", phi, msg + f": the porosity would fall below the floor {floor:g}",
                        1.0 - floor, f"numerics.pic_cell_size > {(settling.particle_volume(p.diameter) / (1.0 - floor)) ** (1 / 3):.3g} m",
                        "numerics.pic_cell_size")]
    return [_info("cell_solid_fraction", phi, msg + "; the count, and so the porosity, jumps as particles cross cell faces")]


def _kernel_scheme(case, floor):
    num, p = case.numerics, case.particles
    out = []
    h, radius = num.cell_size, case.kernel_radius
    phi0 = 21.0 / 12.0 * _cube(p.diameter / radius)        # V W(0), Wendland C2
    msg = (f"solid fraction an isolated particle deposits at its centre, V W(0) with kernel radius R = {radius:g} m "
           f"(R/d = {radius / p.diameter:.3g}, R/h = {radius / h:.3g})")
    if phi0 >= 1.0 - floor:
        out.append(_refuse("kernel_solid_fraction", phi0, msg + ": the porosity would fall below the floor "
                           f"{floor:g} and the solid volume would not be conserved", 1.0 - floor,
                           f"numerics.kernel_width > d (1.75 / (1 - floor))^(1/3) = {p.diameter * (1.75 / (1.0 - floor)) ** (1 / 3):.3g} m",
                           "numerics.kernel_width"))
    elif radius < 2.0 * p.diameter:
        out.append(_warn("kernel_solid_fraction", phi0, msg + "; the kernel is narrower than 2 d, so the particle's "
                         "own disturbance biases its drag strongly", 2.0 * p.diameter,
                         f"numerics.kernel_width >= 2 d = {2 * p.diameter:g} m"))
    else:
        out.append(_info("kernel_solid_fraction", phi0, msg))
    if h < p.diameter:
        out.append(_info("cell_over_diameter", h / p.diameter, "cells smaller than a particle: the kernel smoothing "
                         "keeps the porosity bounded (the cell-volume scheme would not)"))
    out += _own_disturbance(case)
    return out


#: What the main job's sphere reads back of its own disturbance (fesed/coupling/disturbance.py, docs/stability.md).
OWN_DISTURBANCE_MEASURED = ("the main job settles 0.70 % faster than eq 18 at 0.02 s and 2.26 % at 0.2 s; "
                            "less its own disturbance 0.055 % and 0.065 %")


def _own_disturbance(case):
    """A few particles in a closed column read back the fluid their own drag set moving; say so,
    and that ``numerics.self_disturbance`` takes it out, where it applies."""
    from fesed.coupling.disturbance import MAX_PARTICLES

    d, num = case.domain, case.numerics
    n = particle_count(case)
    if num.self_disturbance == "subtract" and n > MAX_PARTICLES and case.has("two_way"):
        return [_refuse("own_disturbance", n, "particles each solving their own disturbance (one fluid solve "
                        "per particle and step)", MAX_PARTICLES, "numerics.self_disturbance = 'none' (read the "
                        "fluid as solved)", "numerics.self_disturbance")]
    if not d.closed or n > MAX_PARTICLES:
        return []
    if num.self_disturbance == "subtract":
        return [_info("own_disturbance", n, f"{n:g} particle(s) read the fluid less their own disturbance "
                      f"(one more fluid solve each per step; {OWN_DISTURBANCE_MEASURED})")]
    how = "numerics.self_disturbance = 'subtract'" + (
        "" if case.fluid_convection in ("none", "explicit") else " with fluid_inertia.convection = 'explicit'")
    return [_info("own_disturbance", n, f"{n:g} particle(s) read back the fluid their own drag sets moving, "
                  f"which lowers their slip ({OWN_DISTURBANCE_MEASURED}); {how} takes it out")]


def block_coupling_multiplier(eps, a, implicit=False):
    r"""Per-fluid-step multiplier of a block's velocity error under DEM-CFD's lagged coupling.

    In a block spanning a closed column the fluid flows back through it,
    :math:`u = -k v` with :math:`k = (1-\varepsilon)/\varepsilon` (continuity), and the fluid's
    pressure gradient carries the fluid's share of the drag back to the particles:
    :math:`-V\nabla p \ni k\gamma(u - v)` (model A: :math:`\varepsilon\nabla p = \beta(v - u) + ...`,
    :math:`V\beta/\varepsilon = k\gamma`). The DEM integrates the drag :math:`\gamma(u^n - v)`
    exactly over the fluid step but holds :math:`u^n` and the pressure force of the last fluid
    solve, so a velocity error :math:`\delta v` maps to
    :math:`\lambda\,\delta v` with :math:`\lambda = e^{-a}(1 + k(2+k)) - k(2+k)`,
    :math:`a = \gamma\Delta t/m`. A negative lambda is a step-to-step oscillation. The model
    leaves out the fluid's inertia (see :data:`NO_DECAY` for where that shows). ``implicit``
    (``numerics.counterflow``, fesed/dem/sampled_fluid.py): both responses are linearised into
    the drag, whose exact update then relaxes the error by :math:`e^{-a(1+k)^2}`."""
    k = (1.0 - eps) / eps
    if implicit:
        return math.exp(-a * (1.0 + k) ** 2)
    c = k * (2.0 + k)
    return math.exp(-a) * (1.0 + c) - c


def _block_coupling(case, v, dt):
    from fesed.physics.drag import drag_coefficient, drag_law

    p, f = case.particles, case.fluid
    eps = p.arrangement.porosity
    gamma = drag_coefficient(drag_law(case.effect("drag").law), v / eps, eps, p.diameter, f.density, f.viscosity)
    mass = p.density * settling.particle_volume(p.diameter)
    a = gamma * dt / mass
    implicit = case.numerics.counterflow == "implicit"
    lam = block_coupling_multiplier(eps, a, implicit)
    c = (1.0 - eps) / eps * (2.0 + (1.0 - eps) / eps)
    scheme = "implicit counter-flow" if implicit else "lagged pressure-gradient"
    msg = (f"per-step multiplier of the block's velocity error under the {scheme} coupling "
           f"(porosity {eps:g}, gamma dt / m = {a:.3g})")
    if lam > -SLOW_DECAY:                   # lambda > 0: a monotone (physical) relaxation
        return [_info("block_coupling_multiplier", lam, msg)]
    # the largest step with lambda >= -SLOW_DECAY (lambda falls from 1 at dt = 0 to -c)
    dt_ok = dt * (-math.log((c - SLOW_DECAY) / (1.0 + c)) / a)
    remedy = f"numerics.counterflow = 'implicit', or numerics.dt <= {dt_ok:.3g} s (lambda = -{SLOW_DECAY:g})"
    if lam <= -NO_DECAY:
        return [_refuse("block_coupling_multiplier", lam, msg + ": the block oscillates without settling",
                        -NO_DECAY, remedy, "numerics.dt")]
    return [_warn("block_coupling_multiplier", lam, msg + f": the block's velocity oscillates, decaying by "
                  f"{abs(lam):.2g} per fluid step", -SLOW_DECAY, remedy)]


def _sph(case, v):
    from fesed.sph.fluid import SPHConfig, step_limits
    from fesed.sph.acoustics import BLOCK_ACOUSTIC_RATIO, background_pressure, block_rebound, block_sound_speed, sound_speed

    s, p, f = case.numerics.sph, case.particles, case.fluid
    g = case.effect("gravity").g if case.has("gravity") else 0.0
    try:
        c = sound_speed(case, round(particle_count(case)), g)
    except ValueError:
        return [_refuse("sound_speed", 0.0, "no velocity scale for the SPH sound speed", None,
                        "set numerics.sph.sound_speed", "numerics.sph.sound_speed")]
    out = []
    if case.numerics.self_disturbance == "subtract":
        out.append(_info("own_disturbance", 0.0, "numerics.self_disturbance = 'subtract' is DEM-CFD's: SPH-DEM reads "
                         "the fluid as solved, its own disturbance included (docs/sph_dem.md)"))
    h = s.smoothing_factor * case.sph_spacing
    if v:
        mach = v / c
        if mach >= 1.0:
            out.append(_refuse("mach_number", mach, f"settling velocity {v:.3g} m/s over the sound speed {c:.3g} m/s: "
                               "the weakly compressible model breaks down", 1.0,
                               f"numerics.sph.sound_speed >= {SOUND_SPEED_FACTOR * v:.3g} m/s",
                               "numerics.sph.sound_speed"))
        elif mach > 1.0 / SOUND_SPEED_FACTOR:
            out.append(_warn("mach_number", mach, "density error ~ Ma^2 exceeds 1 %", 1.0 / SOUND_SPEED_FACTOR,
                             f"numerics.sph.sound_speed >= {SOUND_SPEED_FACTOR * v:.3g} m/s"))
        else:
            out.append(_info("mach_number", mach, f"v / c with c = {c:.3g} m/s"))
    p0 = background_pressure(case, round(particle_count(case)), g)
    where = "transport velocity only" if s.scheme == "transport" else "momentum, volume form"
    out.append(_info("background_pressure", p0, f"P_0 [Pa] of the SPH fluid ({where}, fesed/sph/fluid.py), "
                     f"{p0 / (f.density * c * c / SPHConfig.eos_exponent):.2g} of the stiffness B"))
    limits = step_limits(h, c, f.viscosity / f.density, s.cfl, body=g)
    binding = min(limits, key=limits.get)
    out.append(_info("sph_time_step", limits[binding], "SPH step limits [s]: "
                     + ", ".join(f"{k} {val:.3g}" for k, val in limits.items()) + f" ({binding} binds)"))
    if h < 2.0 * p.diameter * (1.0 - 1e-6):           # (1e-6: a spacing typed to 6 digits)
        out.append(_warn("smoothing_over_diameter", h / p.diameter, "h below 2 d (Robinson et al. 2014): the "
                         "porosity at SPH particles becomes grainy", 2.0, "coarsen numerics.sph.spacing"))
    phi0 = 21.0 / 96.0 * _cube(p.diameter / h)             # V W(0), eq 4
    out.append(_info("kernel_solid_fraction", phi0, f"solid fraction an isolated particle deposits at an SPH "
                     f"particle on top of it (eq 4, h = {h:.3g} m)"))
    need = block_sound_speed(case)
    if need is not None:
        out.append(_sph_block_acoustics(case, c, need, BLOCK_ACOUSTIC_RATIO))
    rebound = block_rebound(case, c)
    if rebound is not None:
        out.append(_sph_block_rebound(c, rebound, need))
        dt = min([*limits.values()] + ([case.numerics.dt] if case.numerics.dt else []))
        out.append(_sph_block_steps(case.numerics.t_end, dt, s.continuity))
    if isinstance(p.arrangement, Block) and not block_spans_z(p.arrangement, case.domain):
        out.append(_sph_block_edges(case, h, s.smoothing_factor))
    if isinstance(p.arrangement, Block) and s.continuity == "mixture" and s.scheme == "transport":
        out.append(_warn("sph_mixture_transport", 1.0, "a block under the mixture continuity with the transport "
                         "scheme went wrong (eps 0.6 at 20 ms, then 1.4-1.6 times eq 20; measured)", 0.0,
                         "numerics.sph.scheme = 'seed'"))
    if _settles_into_a_bed(case):
        out.append(_sph_sediment(case.numerics.t_end))
    if isinstance(p.arrangement, Block) and s.density_diffusion == 0.0:
        out.append(_refuse("density_diffusion", 0.0, "a porous block without density diffusion grew a layered "
                           "pressure mode and blew up (measured)", 0.1, "numerics.sph.density_diffusion >= 0.1",
                           "numerics.sph.density_diffusion"))
    return out


def _settles_into_a_bed(case):
    """A free suspension (the runs' own test, fesed/verification/suspensions.py) with contacts in
    a column closed at the bottom: it forms a sediment."""
    return SuspensionSamples.applies(case) and case.has("contacts") and not case.domain.periodic[2]


#: How long the SPH-DEM sediment's hindered phase held before its bed's density mode grew,
#: measured [s] (_sph_sediment).
SPH_SEDIMENT_HELD = 0.18


def _sph_sediment(t_end):
    """SPH-DEM does not run a suspension into a sediment (cases/sediment_bed.toml, 1 x 1 x 4 mm,
    solid fraction 0.2; docs/beds.md "By SPH-DEM"): under seed eq 5 (h = 2.1 d) the hindered
    velocity drifted from 2.89 to 3.7 mm/s by 0.2 s and the fluid's kernel outgrew the period in
    the forming bed; with the mixture continuity (h = 1.9 d) it held 2.90-2.94 mm/s to 0.17 s,
    then a density mode grew with the bed (deviation 1.1e-4 to 2.2e-3, U_s to 6 mm/s by 0.35 s)."""
    msg = ("a suspension settling into a sediment by SPH-DEM: the hindered phase held (mixture continuity) for "
           f"{SPH_SEDIMENT_HELD:g} s, then a density mode grew with the bed (measured: U_s 2.1 times "
           "Richardson-Zaki by 0.35 s, the bed 0.6 mm high)")
    if t_end <= SPH_SEDIMENT_HELD:
        return _info("sph_sediment", t_end, msg)
    return _warn("sph_sediment", t_end, msg, SPH_SEDIMENT_HELD,
                 f"numerics.method = 'dem-cfd' (measured to rest: docs/beds.md), or numerics.t_end <= "
                 f"{SPH_SEDIMENT_HELD:g} s")


def _sph_block_acoustics(case, c, need, limit):
    """A block spanning a closed column rides on the fluid below it, which SPH makes
    compressible: the block settles only as fast as sound crosses the column (``need``: the
    sound speed that crosses it in ``limit`` tau_p, fesed/sph/acoustics.py block_sound_speed). Measured (2 x 2 x
    6 mm column, eps = 0.8, tau_p = 1.56 ms, 8 ms): at c = 1.08 m/s (L/c = 3.6 tau_p) v swung
    between 0.55 and 2.35 times eq 20 (mean +58 % after 4 ms), at c = 10 m/s (0.38 tau_p) +3.8 %,
    at 20 m/s +3.0 %. The velocity swings about its plateau with the column's acoustic period
    (1 x 1 x 6 mm column, dx = 4 mm / 30, eps = 0.7, v after 3 ms over eq 20): 0.86-1.12 at
    0.49 tau_p, 0.95-1.04 at 0.30 tau_p."""
    p, f = case.particles, case.fluid
    tau = settling.relaxation_time(p.diameter, p.density, f.viscosity)
    crossing = case.domain.size[2] / c
    ratio = crossing / tau
    msg = (f"acoustic crossing L_z / c = {crossing:.3g} s over tau_p = {tau:.3g} s with c = {c:.3g} m/s: a block "
           "(or suspension) in the closed column rides on the compressible SPH fluid below it")
    if ratio > limit:
        return _warn("block_acoustic_crossing", ratio, msg + " (at 3.6 tau_p it swung between 0.55 and 2.35 "
                     "times eq 20, at 0.49 tau_p between 0.86 and 1.12 after 3 ms, measured)",
                     limit, f"numerics.sph.sound_speed >= {need:.3g} m/s")
    return _info("block_acoustic_crossing", ratio, msg)


#: Porosity above which the edges' smoothing stayed within 3 % of eq 20 at any measured h (below
#: it, 2h / H must be at most schema.SPH_BLOCK_EDGE_RATIO, which a block's default spacing keeps).
BLOCK_EDGE_POROSITY = 0.85


def _sph_block_edges(case, h, factor):
    """The kernel smooths the block's top and bottom over 2h, so the particles near them see too
    high a porosity and the block settles too fast. Measured under seed eq 5 (block 4 mm tall,
    mean after 3 ms against eq 20, eps = 0.6 / 0.7 / 0.8 / 0.9): 2h/H = 0.19 (dx = 0.25 mm):
    +10.7 / +4.3 / +3.5 / +0.6 % (the seed's column); 0.125: +4.2 / +3.2 / +1.2 / -0.1 %; 0.1:
    -0.3 / -0.5 / -0.8 / -1.2 % (1 mm column; seed eq 5's face layer slows the block). For a
    rigid block the message gives the steady bias of the smoothing itself, the one-dimensional
    model of fesed/sph/block_faces.py, which the mixture continuity's runs follow (at 2h/H = 0.1:
    +6.0 / +4.3 / +2.7 / +1.3 % by the model, +6.6 / +3.8 / +2.3 / +1.0 % over 5-10 ms; with
    ``background_on_particles`` +6.7 to +7.2 / +3.8 to +4.1 / +2.3 to +2.5 / +1.0 to +1.1 % over
    5-50 ms)."""
    block = case.particles.arrangement
    ratio = 2.0 * h / block.extent[2]
    msg = (f"kernel support over block height 2h/H = {ratio:.3g}: the block's edges are smoothed over 2h "
           f"(h = {h:.3g} m), so it settles too fast")
    if block.rigid and case.has("gravity") and case.has("drag"):
        from fesed.sph.block_faces import smoothed_block_speed

        p, f = case.particles, case.fluid
        v, exact = smoothed_block_speed(block.porosity, block.extent[2], h, p.diameter, p.density, f.density,
                                        f.viscosity, case.effect("gravity").g, case.effect("drag").law)
        msg += (f"; the smoothing alone puts a rigid block at {100 * (v / exact - 1):+.1f} % of eq 20 "
                "(fesed/sph/block_faces.py), which no finer step or other scheme removes at this h/H (the "
                "mixture continuity's blocks ran within 0.6 % of eq 20 of it at 2h/H = 0.1, within 1 % at 0.075 "
                "after 5 ms, and within 1.2 % for 50 ms with numerics.sph.background_on_particles; seed eq 5's face "
                "layer slows them)")
    if ratio > SPH_BLOCK_EDGE_RATIO and block.porosity < BLOCK_EDGE_POROSITY:
        spacing = block_edge_spacing(block, factor)
        return _warn("block_edge_smoothing", ratio, msg + " (at 0.19: +10.7 % at eps 0.6, +3.5 % at 0.8; at 0.1: "
                     "within 1.2 %, measured under seed eq 5)", SPH_BLOCK_EDGE_RATIO,
                     f"numerics.sph.spacing <= {spacing:.4g} m (2h/H <= {SPH_BLOCK_EDGE_RATIO:g})")
    return _info("block_edge_smoothing", ratio, msg)


#: Most fluid steps of an SPH-DEM block run that stayed stable at every measured porosity, by
#: continuity form (fesed/advisor.py _sph_block_steps).
MAX_SPH_BLOCK_STEPS = {"superficial": 2500, "mixture": 21000}


def _sph_block_steps(t_end, dt, continuity="superficial"):
    """Long SPH-DEM block runs (1 x 1 x 6 mm column, dx = 4 mm / 30; docs/sph_dem.md "Long block
    runs"). Seed eq 5 (``superficial``): the block at eps = 0.6 blew up after 2950 steps at
    c = 20.2 m/s (7 ms), 2770 at 32.4 m/s and 3650 at 32.4 m/s with half the step; at eps = 0.7
    v drifted to 0.94 of eq 20 by 3210 steps (12 ms): the superficial density at the block's
    faces drifts away from the porosity the particles give it. The ``mixture`` continuity at its
    default P_0 ran every seed block for 50 ms (13 380 steps at eps 0.7-0.9, 21 126 at 0.6) with
    no growing mode (density growth 0.996-1.10: a slow creep; 0.985-1.04 with ``conserve_volume``;
    with ``background_on_particles`` too the blocks' speed held within 0.6 % over 5-50 ms, growth
    0.984-1.04). The seed's 4 ms take 1026-1619 steps."""
    steps = t_end / dt
    limit = MAX_SPH_BLOCK_STEPS[continuity]
    msg = f"about {steps:.0f} fluid steps of {dt:.3g} s to t_end = {t_end:g} s"
    if steps <= limit:
        return _info("sph_block_steps", steps, msg)
    if continuity == "mixture":
        return _warn("sph_block_steps", steps, msg + ": with the mixture continuity SPH-DEM blocks were run for "
                     "13 380-21 126 steps (50 ms, eps 0.6-0.9) without a growing mode; longer is not measured",
                     limit, f"numerics.t_end <= {limit * dt:.3g} s")
    return _warn("sph_block_steps", steps, msg + ": under seed eq 5 an SPH-DEM block blew up after 2770-3650 "
                 "steps at eps 0.6 and drifted 5-6 % low by 3200-4100 steps at eps 0.7 (measured: the density at "
                 "the block's faces drifts from the porosity)", limit,
                 f"numerics.t_end <= {limit * dt:.3g} s, or numerics.sph.continuity = 'mixture' (stable to "
                 f"{MAX_SPH_BLOCK_STEPS['mixture']} steps; with numerics.sph.conserve_volume = true its mean "
                 "density does not drift)")


def _sph_block_rebound(c, rebound, need):
    """The block's rebound on the compressible fluid below it (fesed/sph/acoustics.py block_rebound):
    underdamped below a damping ratio of 1. Measured (2 x 2 x 6 mm column, eps = 0.6): zeta = 0.48
    at c = 7.69 m/s, v swung between 0.38 and 2.0 times eq 20 with a period of 1.5 ms (the model
    gives 1.46 ms); zeta = 1.24 at c = 20 m/s, settled within 1.5 ms."""
    zeta, period = rebound
    msg = (f"damping ratio of the block's rebound on the fluid below it at c = {c:.3g} m/s (period "
           f"{period:.3g} s)")
    if zeta < 1.0:
        return _warn("block_rebound_damping", zeta, msg + ": the block bounces instead of settling (at 0.48 it "
                     "swung between 0.38 and 2.0 times eq 20, measured)", 1.0,
                     f"numerics.sph.sound_speed >= {need:.3g} m/s")
    return _info("block_rebound_damping", zeta, msg)


def _drag_law(case, v):
    p, f = case.particles, case.fluid
    law = case.effect("drag").law
    re = settling.reynolds_number(v, p.diameter, f.density, f.viscosity)
    out = [_info("reynolds_number", re, f"particle Re at the terminal velocity ({law})")]
    if law == "stokes" and re > 0.5:
        out.append(_warn("reynolds_number", re, "Stokes drag assumes creeping flow (Re < 0.5, seed section 4.1); "
                         "eq 18 is then a reference for the model, not for the real sphere", 0.5,
                         "effects.drag.law = 'clift', 'schiller_naumann' or 'di_felice' for the real sphere"))
    return out


def _distance(case, v):
    p, dom = case.particles, case.domain
    if dom.periodic[2] or not isinstance(p.arrangement, (Single, Block)):
        return []
    if isinstance(p.arrangement, Single):
        room = p.arrangement.position[2] - 0.5 * p.diameter
    else:
        room = p.arrangement.center[2] - 0.5 * p.arrangement.extent[2]
    travel = v * case.numerics.t_end
    if travel >= room:
        return [_warn("settling_distance", travel, f"at the terminal velocity the particles would travel "
                      f"{travel:.3g} m in t_end, but the bottom wall is {room:.3g} m below", room,
                      "shorten numerics.t_end, start higher, or make z periodic")]
    return [_info("settling_distance", travel, f"distance settled in t_end [m] ({room:.3g} m to the bottom wall)")]


def refusals(findings):
    return [f for f in findings if f.level == "refuse"]


def check(case, log=None):
    """Advise on ``case``; print the findings with ``log`` (if given); raise a
    :class:`CaseError` naming the key of the first refusal. Deterministic: every rank reaches
    the same verdict from the same case, so it needs no collective."""
    from fesed.config import CaseError
    from fesed.config.errors import MISSING

    findings = advise(case)
    if log is not None:
        for line in report(findings):
            log(f"  advisor: {line}")
    bad = refusals(findings)
    if bad:
        f = bad[0]
        raise CaseError(case.source, f.key, MISSING, f"{f.message} -> {f.remedy}",
                        reason=f"stability advisor: {f.quantity} = {f.value:.3g}")
    return findings


def report(findings):
    """The findings as text lines, refusals and warnings first."""
    order = {"refuse": 0, "warning": 1, "info": 2}
    return [f.line() for f in sorted(findings, key=lambda f: order[f.level])]
