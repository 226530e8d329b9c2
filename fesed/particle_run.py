"""A scene whose fluid is at rest and is not solved (one-way): the DEM alone.

Gravity, buoyancy of the quiescent fluid, drag against it and contacts, each only when the
case names it. Time stepping: the DEM step is ``numerics.dt_dem``, else
``numerics.dt / numerics.dem_substeps`` with ``dt`` defaulting to tau_p/10 (seed section 3),
and never above t_c / steps_per_collision when contacts are on.
"""

import math
import time

import numpy as np

from fesed import analytic
from fesed.dem.arrangements import initial_particles
from fesed.dem.simulation import DEMConfig, DEMSimulation, walls_of_box
from fesed.results import Progress
from fesed.xdmf import ParticleXDMF

#: Terminal velocity "on the plateau": the relative change over the last tenth of the run.
PLATEAU_TOLERANCE = 1e-3


def time_steps(case, contact):
    """(fluid step or None, DEM step) [s] for a case."""
    num, p, f = case.numerics, case.particles, case.fluid
    dt = num.dt
    if dt is None and case.has("drag"):
        dt = analytic.relaxation_time(p.diameter, p.density, f.viscosity) / 10.0
    dt_dem = num.dt_dem or (dt / num.dem_substeps if dt else num.t_end / 1000.0)
    if contact is not None:
        m = p.density * math.pi / 6 * p.diameter**3
        dt_dem = min(dt_dem, contact.contact_time(0.5 * m) / case.effect("contacts").steps_per_collision)
    return dt, dt_dem


def run_particles(case, comm, effects, folder, max_steps=None, log=print):
    """Run the DEM for the scene; returns diagnostics for summary.json."""
    rank = comm.Get_rank()
    contact = effects.get("contacts")
    dt, dt_dem = time_steps(case, contact)
    box, periodic = case.domain.size, case.domain.periodic
    config = DEMConfig(box=box, periodic=periodic, dt=dt_dem, contact=contact,
                       walls=walls_of_box(box, periodic) if contact is not None else ())
    body = [effects[name] for name in ("gravity", "buoyancy") if name in effects]
    sim = DEMSimulation(comm, config, body_forces=body, drag=effects.get("drag"))
    pos, vel, blocks = initial_particles(case)
    sim.add_particles(pos, case.particles.diameter, case.particles.density, velocities=vel, blocks=blocks)
    sim.setup()

    n_steps = int(math.ceil(case.numerics.t_end / dt_dem - 1e-9))
    if max_steps is not None:
        n_steps = min(n_steps, max_steps)
    sample_every = max(1, int(round((case.output.sample_interval or dt or dt_dem) / dt_dem)))
    if rank == 0:
        log(f"DEM: {len(pos)} particle(s), dt_dem = {dt_dem:.4e} s, {n_steps} steps, "
            f"one-way (quiescent fluid, not solved)")

    ref = None
    single = len(pos) == 1
    if single and case.has("drag") and case.has("gravity"):
        from fesed.references import settling_history, settling_reference

        ref = settling_reference(case)
        # the reference at every planned sample time, in one integration (not one per sample)
        marks = sorted(set(range(0, n_steps + 1, sample_every)) | {n_steps})
        times = np.array(marks, dtype=float) * dt_dem
        v_reference = iter(-settling_history(case, times) if times[-1] > 0 else np.zeros(len(times)))
    columns = ["t [s]", "v_mean_z [m/s]", "kinetic_energy [J]"]
    if ref is not None:
        columns += ["v_reference_z [m/s]", "relative_error [-]"]
    series = folder.timeseries("timeseries.csv", columns)
    xdmf = ParticleXDMF(folder.path, rank) if case.output.xdmf else None
    progress = Progress(case.numerics.t_end, case.output.progress_interval, rank)

    samples_t, samples_v = [], []
    start = time.perf_counter()

    def sample():
        g = sim.gather(("pid", "x", "v", "radius", "f", "gamma", "u_fluid"))
        ke = sim.kinetic_energy()
        vz = float(np.mean(g["v"][:, 2])) if len(g["v"]) else 0.0
        row = [sim.time, vz, ke]
        if ref is not None:
            v_ref = float(next(v_reference))
            row += [v_ref, abs(vz - v_ref) / abs(v_ref) if v_ref else 0.0]
        series.append(*row)
        samples_t.append(sim.time)
        samples_v.append(vz)
        if xdmf is not None:
            xdmf.write(sim.time, g["x"], {"velocity": g["v"], "diameter": 2 * g["radius"],
                                          "id": g["pid"],
                                          "force": g["f"] + g["gamma"][:, None] * (g["u_fluid"] - g["v"])})

    sample()
    done = 0
    while done < n_steps:
        chunk = min(sample_every, n_steps - done)
        sim.step(chunk)
        done += chunk
        sample()
        progress.update(sim.time, done)
    series.close()
    if xdmf is not None:
        xdmf.close()
    wall = time.perf_counter() - start

    diag = {
        "simulated": True,
        "method": "dem (one-way: fluid at rest, not solved)",
        "particles": sim.count(),
        "dt_dem": dt_dem,
        "dt_fluid": dt,
        "steps": sim.counters["steps"],
        "neighbour_rebuilds": sim.counters["rebuilds"],
        "dem_wall_time": wall,
        "particle_steps_per_second": sim.count() * sim.counters["steps"] / wall if wall > 0 else None,
    }
    if ref is not None:
        v_end = -samples_v[-1]
        tail = [-v for t, v in zip(samples_t, samples_v) if t >= 0.9 * samples_t[-1]]
        plateau = (max(tail) - min(tail)) / abs(v_end) < PLATEAU_TOLERANCE if v_end else False
        vt = ref["terminal_velocity"]
        diag.update({
            "terminal_velocity": v_end,
            "terminal_velocity_reference": vt,
            "terminal_velocity_error": abs(v_end - vt) / vt,
            "on_plateau": bool(plateau),
            "reference": ref,
        })
        if rank == 0:
            word = "terminal velocity" if plateau else "final velocity (not yet on the plateau)"
            log(f"{word}: {v_end:.6e} m/s; analytic ({ref['kind']}, '{ref['drag_law']}'): "
                f"{vt:.6e} m/s; error {100 * abs(v_end - vt) / vt:.3g} %")
    return diag
