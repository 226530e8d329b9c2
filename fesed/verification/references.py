"""The analytic reference a case is measured against, chosen from its scene and effects.

Only named effects enter: without ``buoyancy`` the net weight is the full weight, without
``drag`` there is no terminal velocity.
"""

import numpy as np

from fesed.physics import settling
from fesed.physics.inflow import superficial_velocity
from fesed.config.schema import Block, Single


def settling_reference(case):
    """Reference numbers for a settling scene, or None if the scene has no analytic one.

    Returns a dict with the drag law, the terminal velocity [m/s] (single particle: force
    balance of the law; block: seed eq 20 generalised to the law), relaxation time [s],
    Reynolds and Archimedes numbers. None also when the particles do not settle (not heavier
    than the fluid) or the law has no force balance.
    """
    inlet = case.domain.bottom == "inlet"
    if not (case.has("gravity") and case.has("drag")) or case.particles.arrangement.fixed \
            or (inlet and case.particles.arrangement.type != "single"):
        return None
    p, f = case.particles, case.fluid
    g = case.effect("gravity").g
    rho = f.density if (case.has("buoyancy") or case.has("pressure_gradient")) else 0.0
    law = case.effect("drag").law
    arr = p.arrangement
    try:
        if isinstance(arr, Single):
            vt = settling.terminal_velocity(law, p.diameter, p.density, rho, f.viscosity, g)
            kind = "single sphere, force balance of the drag law"
            if law == "stokes":
                kind = "single sphere, seed eq 18 (Stokes)"
        elif isinstance(arr, Block):
            vt = settling.block_terminal_velocity(arr.porosity, p.diameter, p.density, rho, f.viscosity, g, law)
            kind = "constant-porosity block, seed eq 20 generalised to the drag law"
        else:
            return None
    except ValueError:
        return None
    upflow = 0.0
    if inlet:                         # the fluid far from the particle moves up at U (eps = 1 there)
        upflow = superficial_velocity(case.domain, case.numerics.t_end)
        kind = f"single sphere in an upflow of {upflow:g} m/s: v_t - U"
    return {
        "upflow": upflow,
        "slip_terminal_velocity": vt,
        "kind": kind,
        "drag_law": law,
        "terminal_velocity": vt - upflow,
        "relaxation_time": settling.relaxation_time(p.diameter, p.density, f.viscosity),
        "reynolds": settling.reynolds_number(vt, p.diameter, f.density, f.viscosity),
        "archimedes": settling.archimedes_number(p.diameter, p.density, f.density, f.viscosity, g),
    }


#: What the seed reports for its DEM-CFD runs (section 4, conclusions), by scene and fluid.
SEED_REPORTED_ERROR = {("single", "air"): 0.05, ("single", "water"): 0.03, ("single", "water-glycerol"): 0.01,
                       ("block", "water"): 0.08}
#: SPH-DEM where the seed reports it differently (conclusions: blocks "5 % for SPH-DEM").
SEED_REPORTED_ERROR_SPH = {("block", "water"): 0.05}


def seed_reported_error(case):
    """The seed's reported terminal-velocity error for this scene, fluid and method, or None."""
    key = (case.particles.arrangement.type, case.fluid.name)
    if case.domain.bottom == "inlet":                  # the seed has no flow-through scene
        return None
    if case.numerics.method == "sph-dem" and key in SEED_REPORTED_ERROR_SPH:
        return SEED_REPORTED_ERROR_SPH[key]
    return SEED_REPORTED_ERROR.get(key)


def report_seed_error(case, diag, rank, log=print):
    """Add the seed's reported error for the scene to ``diag`` (when it has one and the run
    measured a terminal-velocity error) and print it beside ours on rank 0."""
    seed = seed_reported_error(case)
    if seed is None or "terminal_velocity_error" not in diag:
        return
    diag["seed_reported_error"] = seed
    if rank == 0:
        kind = "single particle" if case.particles.arrangement.type == "single" else "block"
        method = "SPH-DEM, " if case.numerics.method == "sph-dem" else ""
        log(f"seed (Ebrahimi et al., {method}{kind} in {case.fluid.name}): up to {100 * seed:g} % error; "
            f"fesed: {100 * diag['terminal_velocity_error']:.3g} %")


def settling_history(case, t):
    """Reference downward speed v(t) [m/s] of a single particle released from rest."""
    p, f = case.particles, case.fluid
    g = case.effect("gravity").g
    rho = f.density if (case.has("buoyancy") or case.has("pressure_gradient")) else 0.0
    law = case.effect("drag").law
    if law == "stokes":
        return settling.stokes_settling_velocity(t, p.diameter, p.density, rho, f.viscosity, g)
    return settling.settling_velocity_history(law, np.asarray(t), p.diameter, p.density, rho, f.viscosity, g)
