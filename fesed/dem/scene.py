"""The DEM of a case: its box, walls, body forces, drag and particles."""

import numpy as np

from fesed.dem.arrangements import initial_particles
from fesed.dem.simulation import DEMConfig, DEMSimulation, walls_of_box


def build_dem(case, comm, effects, dt_dem, fluid=None, drag=None, particles=None, setup=True):
    """The DEM of the scene, particles added and (unless ``setup`` is False) set up; ``fluid``
    samples a solved fluid (:class:`fesed.dem.sampled_fluid.SampledFluid`); ``particles``: the
    case's :func:`initial_particles`, if already made."""
    contact = effects.get("contacts")
    box, periodic = case.domain.size, case.domain.particle_periodic
    config = DEMConfig(box=box, periodic=periodic, dt=dt_dem, contact=contact,
                       walls=walls_of_box(box, periodic) if contact is not None else ())
    body = [effects[name] for name in ("gravity", "buoyancy") if name in effects]
    sim = DEMSimulation(comm, config, body_forces=body, drag=drag or effects.get("drag"), fluid=fluid)
    pos, vel, blocks = particles or initial_particles(case)
    fixed = np.full(len(pos), case.particles.arrangement.fixed) if case.particles.arrangement.fixed else None
    sim.add_particles(pos, case.particles.diameter, case.particles.density, velocities=vel, blocks=blocks, fixed=fixed)
    if setup:
        sim.setup()
    return sim
