"""DEM time steps of a case: the fluid step, the DEM sub-step and the collision limit.

The fluid step defaults to tau_p / 10 (seed section 3) when the case has drag; the DEM step
is ``numerics.dt_dem``, else ``dt / numerics.dem_substeps``, and never above
t_c / steps_per_collision when contacts are on (t_c: the linear spring-dashpot's contact
time of two particles, fesed/dem/contact_laws.py).
"""

import math

from fesed.physics import settling


def time_steps(case, contact):
    """(fluid step or None, DEM step) [s] for a case; ``contact``: its contact law or None."""
    num, p, f = case.numerics, case.particles, case.fluid
    dt = num.dt
    if dt is None and case.has("drag"):
        dt = settling.relaxation_time(p.diameter, p.density, f.viscosity) / 10.0
    dt_dem = num.dt_dem or (dt / num.dem_substeps if dt else num.t_end / 1000.0)
    return dt, collision_limited(case, contact, dt_dem)


def collision_limited(case, contact, dt_dem):
    """``dt_dem`` [s], no longer than t_c / steps_per_collision when contacts are on."""
    if contact is None:
        return dt_dem
    p = case.particles
    m = p.density * math.pi / 6 * p.diameter**3
    return min(dt_dem, contact.contact_time(0.5 * m) / case.effect("contacts").steps_per_collision)


def substeps(dt, dt_dem):
    """(DEM sub-steps per fluid step, the DEM step that divides ``dt`` evenly [s])."""
    n = max(1, int(math.ceil(dt / dt_dem - 1e-9)))
    return n, dt / n
