r"""The SPH fluid's artificial sound speed and background pressure for a scene, and the
acoustics of a porous block riding on the compressible fluid of a closed column.

The sound speed defaults to 10 times the largest of the expected settling velocity, a driven
column's largest flow velocity,
:math:`\sqrt{\Delta p/\rho_f}` for the pressure :math:`\Delta p` the fluid must carry under the
suspended particles (their net weight over the cross-section, or one particle's over
:math:`4\pi h^2`), and, when the hydrostatics are solved, :math:`\sqrt{g L_z}` — so the
density varies by about 1 % — and for a block in a closed column at least
:math:`L_z/(0.3\,\tau_p)`, so that sound crosses the column within 0.3 relaxation times
(BLOCK_ACOUSTIC_RATIO), and at least the speed at which the block's rebound on the
compressible fluid below it has the damping ratio BLOCK_DAMPING (:func:`block_rebound`).
Measurements behind the constants: docs/sph_dem.md.
"""

import math

from fesed.config.schema import Block, RandomPacking
from fesed.physics.settling import particle_volume, relaxation_time
from fesed.verification.references import settling_reference


#: Largest acoustic crossing time L_z / c of a closed column over tau_p for a block (a block
#: spanning the column rides on the compressible fluid below it, and its velocity swings about
#: its plateau with about the column's acoustic period 2 L_z / c; fesed/advisor.py warns above
#: it). At 0.3 the swing stays within +-5 % of eq 20 at eps 0.7-0.9 (docs/sph_dem.md).
BLOCK_ACOUSTIC_RATIO = 0.3

#: Damping ratio the default sound speed gives a block's rebound on the fluid (1: critical).
#: 1.25 settles the eps 0.6 block within 1.5 ms and stays stable; 2 grew an instability at the
#: block's edges at fine spacings (docs/sph_dem.md).
BLOCK_DAMPING = 1.25


def block_rebound(case, sound_speed):
    r"""The block's rebound on the compressible fluid of a closed column: (damping ratio,
    period [s]), or None for any other scene.

    The block (height :math:`H`, mass per area :math:`M = [(1-\varepsilon)\rho_p +
    \varepsilon\rho_f] H`) rests on the fluid layers below and above it (:math:`L_1, L_2`), a
    spring of stiffness per area :math:`k = \rho_f c^2 (1/L_1 + 1/L_2)`, in series with the
    drag of the flow through it, a damper :math:`R = W / v_t` (net weight per area
    :math:`W = (1-\varepsilon)|\rho_p - \rho_f| g H` over the terminal velocity of eq 20):
    :math:`M\dot v = W - \Delta p`, :math:`\dot{\Delta p} = k (v - \Delta p / R)`, whose
    characteristic equation :math:`s^2 + (k/R) s + k/M = 0` gives the damping ratio
    :math:`\zeta = \sqrt{kM}/(2R)` and the period :math:`2\pi\sqrt{M/k}`. At zeta = 0.48 the block swings
    between 0.4 and 2 times eq 20; at 1.24 it settles within 1.5 ms (docs/sph_dem.md)."""
    p, f, d = case.particles, case.fluid, case.domain
    arr = p.arrangement
    if not isinstance(arr, Block) or d.periodic[2] or not case.has("gravity"):
        return None
    ref = settling_reference(case)
    if not ref or not ref["terminal_velocity"]:
        return None
    eps, height = arr.porosity, arr.extent[2]
    below = arr.center[2] - 0.5 * height
    above = d.size[2] - (arr.center[2] + 0.5 * height)
    compliance = sum(1.0 / gap for gap in (below, above) if gap > 0.0)
    if compliance == 0.0:
        return None
    weight = (1.0 - eps) * abs(p.density - f.density) * case.effect("gravity").g * height
    damper = weight / abs(ref["terminal_velocity"])
    mass = ((1.0 - eps) * p.density + eps * f.density) * height
    stiffness = f.density * sound_speed**2 * compliance
    return math.sqrt(stiffness * mass) / (2.0 * damper), 2.0 * math.pi * math.sqrt(mass / stiffness)


def block_acoustic_period(case, sound_speed):
    """The period [s] with which a block's velocity swings about its plateau in a closed column,
    about the column's acoustic period 2 L_z / c (docs/sph_dem.md);
    None for any other scene (:func:`block_rebound`). The run's terminal velocity is the mean
    over at least this long, so that the swing averages out."""
    if block_rebound(case, sound_speed) is None:
        return None
    return 2.0 * case.domain.size[2] / sound_speed


def block_sound_speed(case):
    """The least sound speed [m/s] of a block, or a free random suspension, in a closed column:
    L_z / (BLOCK_ACOUSTIC_RATIO tau_p), so that sound crosses the column within that fraction of
    a relaxation time (a suspension rides on the compressible fluid below it as a block does: at
    the default speed of 10 x its settling scale, 0.66 m/s, the 3 mm column of
    cases/hindered_settling_closed.toml swung by +-40 %, at 6.4 m/s it is steady to 0.2 %), and
    for a block the speed at which its rebound (:func:`block_rebound`) has the damping ratio
    BLOCK_DAMPING; None for any other scene."""
    p = case.particles
    suspension = isinstance(p.arrangement, RandomPacking) and not p.arrangement.fixed and case.has("gravity")
    if not (isinstance(p.arrangement, Block) or suspension) or case.domain.periodic[2]:
        return None
    tau = relaxation_time(p.diameter, p.density, case.fluid.viscosity)
    crossing = case.domain.size[2] / (BLOCK_ACOUSTIC_RATIO * tau)
    if suspension:
        return crossing
    rebound = block_rebound(case, 1.0)               # zeta grows as c
    damped = BLOCK_DAMPING / rebound[0] if rebound else 0.0
    return max(crossing, damped)


#: Default background pressure over the pressure the fluid carries under the particles, by
#: continuity form: under the mixture form a third of seed eq 5's held the start-up's layered
#: mode off as well, without the density deviation's late growth (docs/sph_dem.md "Long block runs").
BACKGROUND_FACTOR = {"superficial": 10.0, "mixture": 10.0 / 3.0}


#: Default background pressure of the transport-velocity scheme over rho_f c^2 (Adami et al. 2013).
TRANSPORT_FACTOR = 0.075


def carried_pressure(case, n_particles, g):
    """The pressure [Pa] the fluid must carry under the suspended particles: their net weight
    over the cross-section, or one particle's over 4 pi h^2, whichever is larger."""
    p, f, size = case.particles, case.fluid, case.domain.size
    net = particle_volume(p.diameter) * abs(p.density - f.density) * g
    h = case.numerics.sph.smoothing_factor * case.sph_spacing
    return max(n_particles * net / (size[0] * size[1]), net / (4.0 * math.pi * h * h))


def background_pressure(case, n_particles, g):
    """P_0 [Pa]: the case's, else BACKGROUND_FACTOR (by continuity form) times :func:`carried_pressure`
    (the disturbance pressure is of that size and negative above the particles; P_0 keeps the total
    positive)."""
    s = case.numerics.sph
    if s.background_pressure is not None:
        return s.background_pressure
    if s.scheme == "transport":
        return TRANSPORT_FACTOR * case.fluid.density * sound_speed(case, n_particles, g) ** 2
    return BACKGROUND_FACTOR[s.continuity] * carried_pressure(case, n_particles, g)


def largest_flow_velocity(domain):
    """[m/s] the largest superficial velocity a driven column is held at (0 for any other)."""
    if not domain.driven:
        return 0.0
    if domain.flow_schedule is not None:
        return max(u for _, u in domain.flow_schedule)
    return domain.flow_velocity


def sound_speed(case, n_particles, g):
    """The default artificial sound speed [m/s] of the module docstring."""
    s, f = case.numerics.sph, case.fluid
    if s.sound_speed:
        return s.sound_speed
    ref = settling_reference(case)
    v = ref["terminal_velocity"] if ref else 0.0
    speeds = [v, math.sqrt(carried_pressure(case, n_particles, g) / f.density), largest_flow_velocity(case.domain)]
    if s.hydrostatic == "solved":
        speeds.append(math.sqrt(g * case.domain.size[2]))
    c = max(10.0 * max(speeds), block_sound_speed(case) or 0.0)
    if c <= 0.0:
        raise ValueError("no velocity scale for the SPH sound speed in this scene: set numerics.sph.sound_speed")
    return c
