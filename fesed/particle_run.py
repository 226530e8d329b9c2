"""A scene whose fluid is at rest and is not solved (one-way): the DEM alone.

Gravity, buoyancy of the quiescent fluid, drag against it and contacts, each only when the
case names it. Time stepping: the DEM step is ``numerics.dt_dem``, else
``numerics.dt / numerics.dem_substeps`` with ``dt`` defaulting to tau_p/10 (seed section 3),
and never above t_c / steps_per_collision when contacts are on.

The pieces a coupled run shares (building the DEM, recording v(t) against the analytic
reference, the terminal velocity on the plateau) are here too.
"""

import math
import time

import numpy as np

from fesed import analytic
from fesed.dem.arrangements import initial_particles
from fesed.dem.simulation import DEMConfig, DEMSimulation, walls_of_box
from fesed.results import Progress
from fesed.xdmf import ParticleXDMF

#: Terminal velocity "on the plateau": the relative spread over the last tenth of the run.
PLATEAU_TOLERANCE = 1e-3
#: The plateau: the last tenth of the simulated time.
PLATEAU_FRACTION = 0.1


def plateau_mean(t, v, window=None):
    """(mean, relative spread (max - min) / |mean|, span [s]) of the samples ``v`` at times ``t``
    over the plateau: the last PLATEAU_FRACTION of the run, or the last ``window`` seconds if
    that is longer (at most the whole run)."""
    span, start = PLATEAU_FRACTION * t[-1], (1.0 - PLATEAU_FRACTION) * t[-1]
    if window and window > span:
        span = min(window, t[-1])
        start = t[-1] - span
    tail = v[t >= start]
    mean = float(np.mean(tail))
    return mean, float((tail.max() - tail.min()) / abs(mean)) if mean else math.inf, span


def time_steps(case, contact):
    """(fluid step or None, DEM step) [s] for a case."""
    num, p, f = case.numerics, case.particles, case.fluid
    dt = num.dt
    if dt is None and case.has("drag"):
        dt = analytic.relaxation_time(p.diameter, p.density, f.viscosity) / 10.0
    dt_dem = num.dt_dem or (dt / num.dem_substeps if dt else num.t_end / 1000.0)
    return dt, collision_limited(case, contact, dt_dem)


def collision_limited(case, contact, dt_dem):
    """``dt_dem`` [s], no longer than t_c / steps_per_collision when contacts are on."""
    if contact is None:
        return dt_dem
    p = case.particles
    m = p.density * math.pi / 6 * p.diameter**3
    return min(dt_dem, contact.contact_time(0.5 * m) / case.effect("contacts").steps_per_collision)


def build_dem(case, comm, effects, dt_dem, fluid=None, drag=None, particles=None, setup=True):
    """The DEM of the scene, particles added and (unless ``setup`` is False) set up; ``fluid``
    samples a solved fluid; ``particles``: the case's :func:`initial_particles`, if made."""
    contact = effects.get("contacts")
    box, periodic = case.domain.size, case.domain.periodic
    config = DEMConfig(box=box, periodic=periodic, dt=dt_dem, contact=contact,
                       walls=walls_of_box(box, periodic) if contact is not None else ())
    body = [effects[name] for name in ("gravity", "buoyancy") if name in effects]
    sim = DEMSimulation(comm, config, body_forces=body, drag=drag or effects.get("drag"), fluid=fluid)
    pos, vel, blocks = particles or initial_particles(case)
    sim.add_particles(pos, case.particles.diameter, case.particles.density, velocities=vel, blocks=blocks)
    if setup:
        sim.setup()
    return sim


def sample_steps(n_steps, every):
    """The steps at which a run records: 0, every, 2 every, ..., and the last."""
    return sorted(set(range(0, n_steps + 1, every)) | {n_steps})


class SettlingRecorder:
    """v(t) of the particles into ``timeseries.csv`` (with eq 18 / the law's history for a
    single particle), the particle XDMF, and the terminal velocity at the end."""

    def __init__(self, case, folder, rank, sample_times, extra_columns=(), resume=None):
        """``resume``: :meth:`checkpoint_state` of a checkpointed run (a restart): its rows
        and output times are kept and the recorder continues after them."""
        from fesed.references import settling_history, settling_reference

        self.case, self.rank = case, rank
        single = case.particles.arrangement.type == "single"
        self.ref = settling_reference(case)
        self.t = [] if resume is None else [float(t) for t in resume["t"]]
        self.v = [] if resume is None else [float(v) for v in resume["v"]]
        done = len(self.t) if resume is not None else None
        self.history = None
        if self.ref is not None and single:
            times = np.asarray(sample_times, dtype=float)
            values = -settling_history(case, times) if times[-1] > 0 else np.zeros(len(times))
            self.history = iter(values[done or 0:])
        columns = ["t [s]", "v_mean_z [m/s]", "kinetic_energy [J]"]
        if self.history is not None:
            columns += ["v_reference_z [m/s]", "relative_error [-]"]
        self.extra = tuple(extra_columns)
        self.series = folder.timeseries("timeseries.csv", columns + list(self.extra), keep_rows=done)
        self.xdmf = ParticleXDMF(folder.path, rank, keep_steps=done) if case.output.xdmf else None

    def checkpoint_state(self):
        """The samples so far (exact, for the terminal velocity after a restart)."""
        return {"t": np.asarray(self.t, float), "v": np.asarray(self.v, float)}

    def sample(self, sim, extra=()):
        g = sim.gather(("pid", "x", "v", "radius", "f", "gamma", "u_fluid"))
        ke = sim.kinetic_energy()
        vz = float(np.mean(g["v"][:, 2])) if len(g["v"]) else 0.0
        row = [sim.time, vz, ke]
        if self.history is not None:
            v_ref = float(next(self.history))
            row += [v_ref, abs(vz - v_ref) / abs(v_ref) if v_ref else 0.0]
        self.series.append(*row, *extra)
        self.t.append(sim.time)
        self.v.append(vz)
        if self.xdmf is not None:
            self.xdmf.write(sim.time, g["x"], {"velocity": g["v"], "diameter": 2 * g["radius"], "id": g["pid"],
                                               "force": g["f"] + g["gamma"][:, None] * (g["u_fluid"] - g["v"])})

    def close(self):
        self.series.close()
        if self.xdmf is not None:
            self.xdmf.close()

    def terminal(self, log=print, window=None):
        """Diagnostics of the settling velocity: the mean over the plateau (the last tenth of the
        run, or the last ``window`` seconds if longer: a method whose velocity swings with a
        known period averages over a whole one), its spread, and the error against the reference."""
        if self.ref is None or not self.v:
            return {}
        t = np.asarray(self.t)
        v = -np.asarray(self.v)
        v_end, spread, span = plateau_mean(t, v, window)
        plateau = spread < PLATEAU_TOLERANCE
        vt = self.ref["terminal_velocity"]
        out = {"terminal_velocity": v_end, "terminal_velocity_reference": vt,
               "terminal_velocity_error": abs(v_end - vt) / vt, "plateau_spread": spread,
               "on_plateau": bool(plateau), "final_velocity": float(v[-1]), "plateau_window": span,
               "reference": self.ref}
        if self.rank == 0:
            word = "terminal velocity" if plateau else "final velocity (not yet on the plateau)"
            share = 100.0 * span / t[-1] if t[-1] > 0 else 100.0
            log(f"{word}: {v_end:.6e} m/s (mean of the last {share:.0f} % of the run, spread "
                f"{100 * spread:.2g} %); analytic ({self.ref['kind']}, '{self.ref['drag_law']}'): "
                f"{vt:.6e} m/s; error {100 * abs(v_end - vt) / vt:.3g} %")
        return out


def run_particles(case, comm, effects, folder, max_steps=None, log=print, restart=False):
    """Run the DEM for the scene; returns diagnostics for summary.json. ``restart``: resume
    from the folder's last checkpoint (fesed/checkpoint.py)."""
    from fesed.checkpoint import Checkpoints, interval_steps

    rank = comm.Get_rank()
    dt, dt_dem = time_steps(case, effects.get("contacts"))
    sim = build_dem(case, comm, effects, dt_dem)

    n_steps = int(math.ceil(case.numerics.t_end / dt_dem - 1e-9))
    if max_steps is not None:
        n_steps = min(n_steps, max_steps)
    sample_every = max(1, int(round((case.output.sample_interval or dt or dt_dem) / dt_dem)))
    count = sim.count()                        # collective: on every rank, before the rank-0 log
    if rank == 0:
        log(f"DEM: {count} particle(s), dt_dem = {dt_dem:.4e} s, {n_steps} steps, "
            f"one-way (quiescent fluid, not solved)")
    marks = sample_steps(n_steps, sample_every)
    checkpoints, every = Checkpoints(folder.path, comm, case, fresh=not restart), interval_steps(case, dt_dem)
    done, resume = 0, None
    if restart:
        meta, parts = checkpoints.resume(log)
        sim.restore_state(parts["dem"])
        done, resume = meta["step"], parts["recorder"]
    recorder = SettlingRecorder(case, folder, rank, np.array(marks, dtype=float) * dt_dem, resume=resume)
    progress = Progress(case.numerics.t_end, case.output.progress_interval, rank)

    start = time.perf_counter()
    if not restart:
        recorder.sample(sim)
    while done < n_steps:
        chunk = min(sample_every, n_steps - done)
        sim.step(chunk)
        done += chunk
        recorder.sample(sim)
        if every and done // every > (done - chunk) // every and done < n_steps:
            checkpoints.save(done, sim.time, {"dem": sim.checkpoint_state(), "recorder": recorder.checkpoint_state()})
        progress.update(sim.time, done)
    recorder.close()
    wall = time.perf_counter() - start

    diag = {
        "simulated": True,
        "method": "dem (one-way: fluid at rest, not solved)",
        "particles": sim.count(),
        "dt_dem": dt_dem,
        "dt_fluid": dt,
        "steps": sim.counters["steps"],
        "neighbour_rebuilds": sim.counters["rebuilds"],
        "checkpoints_written": checkpoints.written,
        "restarted_from_step": meta["step"] if restart else None,
        "dem_wall_time": wall,
        "particle_steps_per_second": sim.count() * sim.counters["steps"] / wall if wall > 0 else None,
    }
    diag.update(recorder.terminal(log))
    return diag
