r"""A two-way SPH-DEM scene: the DEM and a weakly compressible SPH fluid (seed section 2.2).

The case is the same as for DEM-CFD; ``numerics.method = "sph-dem"`` is the only difference.
One SPH step of :math:`\Delta t` (chosen automatically, below) is

1. the fluid rates at the current state (continuity, momentum with the coupling forces of
   eq 8 from the last exchange); the DEM advances :math:`n_s` sub-steps
   (``numerics.dem_substeps``) with the fluid sampled at the same state, drag integrated
   exactly for the frozen :math:`\gamma, \tilde u` (so :math:`\Delta t > \tau_p` is stable);
2. the fluid takes a symplectic-Euler step;
3. exchange at the new state (fesed/sph/coupling.py): porosity (eq 4), pressures, fluid at the
   particles, coupling forces, their reaction on the fluid (eq 8).

Hydrostatics (``numerics.sph.hydrostatic``): by default the hydrostatic pressure
:math:`p_h` with :math:`\nabla p_h = G` is carried analytically. The fluid's body
acceleration becomes :math:`g - G/\rho_f` and the particles feel :math:`-V_j G` in their
pressure-gradient force, so the SPH pressure is the disturbance the particles cause, and the
sound speed only has to exceed the flow's velocities, not :math:`\sqrt{gH}`. In a walled
column :math:`G = \rho_f g` (the fluid's weight rests on the bottom); in a column periodic in z
(air: the particle falls through it) :math:`G` balances the total weight,
:math:`G\,(M_f/\rho_f + V_p) = (M_f + M_p)\,g` — with :math:`V_p` only when the particles feel
the pressure gradient — so the mixture's momentum stays zero. With ``"solved"`` the SPH
pressure carries the fluid's weight itself (walled columns only).

Time step: the smallest of the sound-speed CFL, viscous, body-force and drag-relaxation
limits (fesed/sph/fluid.py :meth:`time_step_limits`) and ``numerics.dt`` if the case sets it;
the DEM sub-step also obeys the collision time when contacts are on. The sound speed
defaults to 10 times the largest of the expected settling velocity, :math:`\sqrt{\Delta p/\rho_f}`
for the pressure :math:`\Delta p` the fluid must carry under the suspended particles (their
net weight over the cross-section, or one particle's over :math:`4\pi h^2`), and, when the
hydrostatics are solved, :math:`\sqrt{g L_z}` — so the density varies by about 1 % — and for
a block in a closed column at least :math:`L_z/(0.3\,\tau_p)`, so that sound crosses the
column within 0.3 relaxation times (BLOCK_ACOUSTIC_RATIO), and at least the speed at which the
block's rebound on the compressible fluid below it has the damping ratio BLOCK_DAMPING
(:func:`block_rebound`).
"""

import math
import time

import numpy as np

from fesed.analytic import particle_volume, relaxation_time
from fesed.config.schema import Block
from fesed.coupled_run import SampledFluid
from fesed.dem.arrangements import initial_particles
from fesed.particle_run import SettlingRecorder, build_dem, collision_limited, sample_steps
from fesed.references import report_seed_error, settling_reference
from fesed.results import Progress
from fesed.sph.coupling import DEMExchange
from fesed.sph.fluid import SPHConfig, SPHFluid, eos_density


#: Largest acoustic crossing time L_z / c of a closed column over tau_p for a block (a block
#: spanning the column rides on the compressible fluid below it; fesed/advisor.py warns above it).
#: The block's velocity swings about its plateau with the column's acoustic period (about
#: 2 L_z / c) and the swing decays over a few periods. Measured (1 x 1 x 6 mm column, dx =
#: 4 mm / 30, v after 3 ms over eq 20): eps = 0.7 at ratio 0.49 (c = 7.93 m/s) 0.86-1.12, at
#: 0.30 (12.7 m/s) 0.95-1.04; eps = 0.8 at 0.30: 0.96-1.01; eps = 0.9 at 0.30: 0.97-0.99.
BLOCK_ACOUSTIC_RATIO = 0.3

#: Damping ratio the default sound speed gives a block's rebound on the fluid (1: critical).
#: Measured (eps = 0.6, block 4 mm tall): 1.25 (c = 20.2 m/s) settled and stayed stable through
#: 6 ms at dx = 0.25, 0.133 and 0.125 mm; 2 (32.4 m/s) settled as well at dx = 0.25 mm but grew
#: an instability at the block's edges after 4 ms at dx = 0.133 mm (1 x 1 mm column too). It
#: grows per step rather than per unit time: with half the step (cfl 0.125) it set in at 2.7 ms
#: instead of 4.1 ms; recomputing h and eq 4 after the density step changed nothing, and so
#: did dropping the pressure-gradient coupling (3.9 ms); twice the delta-SPH coefficient (0.2)
#: held it off through 5 ms. At eps 0.7 and 32.4 m/s v drifted to 0.95 of eq 20 by 6 ms.
#: Not understood. (At eps = 0.7-0.9 the
#: crossing rule above binds: 12.8 m/s, ratio 2.0 at eps 0.7, stable through 6 ms.)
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
    :math:`\zeta = \sqrt{kM}/(2R)` and the period :math:`2\pi\sqrt{M/k}`. Measured (2 x 2 x 6 mm
    column, eps = 0.6, dx = 0.25 mm): at c = 7.69 m/s (zeta = 0.48, period 1.46 ms) the block's
    velocity swung between 0.38 and 2.0 times eq 20 with a period of about 1.5 ms; at c = 20 m/s
    (zeta = 1.24) it settled within 1.5 ms, at 32.4 m/s (zeta = 2) within 1 ms, to the same
    velocity (+10.1 % at this dx: the edges' smoothing, README)."""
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
    about the column's acoustic period 2 L_z / c (measured, 1 x 1 x 6 mm column, dx = 4 mm / 30:
    1.9 ms at eps = 0.7 and c = 7.93 m/s, 1.06 ms at 12.7 m/s; 2 L_z / c = 1.51 and 0.94 ms);
    None for any other scene (:func:`block_rebound`). The run's terminal velocity is the mean
    over at least this long, so that the swing averages out."""
    if block_rebound(case, sound_speed) is None:
        return None
    return 2.0 * case.domain.size[2] / sound_speed


def block_sound_speed(case):
    """The least sound speed [m/s] of a block spanning a closed column: the larger of
    L_z / (BLOCK_ACOUSTIC_RATIO tau_p), so that sound crosses the column within that fraction of
    a relaxation time, and the speed at which the block's rebound (:func:`block_rebound`) has
    the damping ratio BLOCK_DAMPING; None for any other scene."""
    p = case.particles
    if not isinstance(p.arrangement, Block) or case.domain.periodic[2]:
        return None
    tau = relaxation_time(p.diameter, p.density, case.fluid.viscosity)
    crossing = case.domain.size[2] / (BLOCK_ACOUSTIC_RATIO * tau)
    rebound = block_rebound(case, 1.0)               # zeta grows as c
    damped = BLOCK_DAMPING / rebound[0] if rebound else 0.0
    return max(crossing, damped)


#: Default background pressure over the pressure the fluid carries under the particles.
BACKGROUND_FACTOR = 10.0


def carried_pressure(case, n_particles, g):
    """The pressure [Pa] the fluid must carry under the suspended particles: their net weight
    over the cross-section, or one particle's over 4 pi h^2, whichever is larger."""
    p, f, size = case.particles, case.fluid, case.domain.size
    net = particle_volume(p.diameter) * abs(p.density - f.density) * g
    h = case.numerics.sph.smoothing_factor * case.sph_spacing
    return max(n_particles * net / (size[0] * size[1]), net / (4.0 * math.pi * h * h))


def background_pressure(case, n_particles, g):
    """P_0 [Pa]: the case's, else BACKGROUND_FACTOR times :func:`carried_pressure` (the disturbance
    pressure is of that size and negative above the particles; P_0 keeps the total positive)."""
    s = case.numerics.sph
    if s.background_pressure is not None:
        return s.background_pressure
    return BACKGROUND_FACTOR * carried_pressure(case, n_particles, g)


def sound_speed(case, n_particles, g):
    """The default artificial sound speed [m/s] of the module docstring."""
    s, f = case.numerics.sph, case.fluid
    if s.sound_speed:
        return s.sound_speed
    ref = settling_reference(case)
    v = ref["terminal_velocity"] if ref else 0.0
    speeds = [v, math.sqrt(carried_pressure(case, n_particles, g) / f.density)]
    if s.hydrostatic == "solved":
        speeds.append(math.sqrt(g * case.domain.size[2]))
    c = max(10.0 * max(speeds), block_sound_speed(case) or 0.0)
    if c <= 0.0:
        raise ValueError("no velocity scale for the SPH sound speed in this scene: set numerics.sph.sound_speed")
    return c


class SPHDEM:
    """The fluid, the DEM and their exchange for one scene (set up, not yet stepped)."""

    def __init__(self, case, comm, effects):
        self.case, self.comm = case, comm
        d, f, num = case.domain, case.fluid, case.numerics
        g = case.effect("gravity").g if case.has("gravity") else 0.0
        gvec = np.array([0.0, 0.0, -g])
        pos, vel, blocks = initial_particles(case)
        n = len(pos)
        self.n_particles = n
        vol = np.full(n, particle_volume(case.particles.diameter))
        diam = np.full(n, case.particles.diameter)
        pressure = case.has("pressure_gradient")
        solved = num.sph.hydrostatic == "solved"
        c = sound_speed(case, n, g)
        config = SPHConfig(box=tuple(d.size), periodic=tuple(d.periodic), spacing=case.sph_spacing,
                           density=f.density, viscosity=f.viscosity, sound_speed=c,
                           body=tuple(gvec) if solved else (0.0, 0.0, 0.0), walls=(d.bottom, d.top),
                           h_factor=num.sph.smoothing_factor, cfl=num.sph.cfl,
                           density_diffusion=num.sph.density_diffusion,
                           background_pressure=background_pressure(case, n, g))
        top = d.size[2]
        hydro = (lambda z: f.density * g * (top - z)) if solved else None
        fluid = SPHFluid(comm, config, hydrostatic=hydro)
        ex = DEMExchange(fluid, effects["drag"], vol, diam, pressure,
                         porosity_floor=case.effect("two_way").porosity_floor)
        # porosity of eq 4 at the start; superficial density eps rho_f (x hydrostatic factor),
        # masses eps rho_f dx^3: the fluid starts at rest with P = p_h (seed, issue 6)
        ex.locate(pos)
        p0 = fluid.p[: fluid.nf]                   # owned and ghost rows, from the same values
        fluid.rho[: fluid.nf] = eos_density(p0, fluid.eps[: fluid.nf], f.density, fluid.B, fluid.gam, fluid.pbg)
        fluid.m[: fluid.nf] = fluid.rho[: fluid.nf] * fluid.volume0
        # the analytically carried hydrostatic gradient G and the fluid's body acceleration
        if solved or g == 0.0:
            G = np.zeros(3)
        elif d.periodic[2]:
            m_fluid = float(np.sum(fluid.gather("m")))   # in id order: the same sum on any ranks
            m_part = float(np.sum(vol)) * case.particles.density
            G = (m_fluid + m_part) * gvec / (m_fluid / f.density + (float(np.sum(vol)) if pressure else 0.0))
        else:
            G = f.density * gvec
        fluid.body = gvec - G / f.density if not solved else gvec
        ex.mean_gradient = G
        self.mean_gradient = G
        self.fluid, self.ex = fluid, ex
        self.exchange(vel)
        # time steps
        limits = fluid.time_step_limits(extra_rate=ex.max_rate())
        if num.dt is not None:
            limits["numerics.dt"] = num.dt
        self.limits = limits
        self.binding = min(limits, key=limits.get)
        self.dt = limits[self.binding]
        contact = effects.get("contacts")
        dt_dem = collision_limited(case, contact, num.dt_dem or self.dt / num.dem_substeps)
        self.substeps = max(1, int(math.ceil(self.dt / dt_dem - 1e-9)))
        self.dt_dem = self.dt / self.substeps
        self.sampled = SampledFluid(n, pressure)
        self.sampled.update(*self._sampled)
        self.sim = build_dem(case, comm, effects, self.dt_dem, fluid=self.sampled,
                             particles=(pos, vel, blocks), setup=False)
        self.sim.setup()
        self.imbalance = 0.0
        self._check_balance()

    def exchange(self, velocities):
        """Step 3 of the module docstring at the fluid's current state and the given particle
        velocities (positions from the last :meth:`locate`)."""
        fl, ex = self.fluid, self.ex
        fl.pressures()
        self._sampled = ex.sample(velocities)
        ex.react()

    def _check_balance(self):
        resid, scale = self.ex.balance()
        if scale > 0:
            self.imbalance = max(self.imbalance, float(np.abs(resid).max() / scale))

    def checkpoint_state(self):
        """The parts of a checkpoint (fesed/checkpoint.py): fluid, exchange, DEM, sampled fluid."""
        u, eps, pressure = self._sampled
        sampled = {"u": np.array(u), "eps": np.array(eps)}
        if pressure is not None:
            sampled["pressure"] = np.array(pressure)
        return {"sph": self.fluid.checkpoint_state(), "exchange": self.ex.checkpoint_state(),
                "dem": self.sim.checkpoint_state(), "sampled": sampled,
                "coupled": {"imbalance": self.imbalance}}

    def restore_state(self, parts):
        self.fluid.restore_state(parts["sph"])
        self.ex.restore_state(parts["exchange"])
        self.sim.restore_state(parts["dem"])
        s = parts["sampled"]
        self._sampled = (s["u"], s["eps"], s.get("pressure"))
        self.imbalance = float(parts["coupled"]["imbalance"])

    def step(self, check=False):
        """One SPH step and its DEM sub-steps; returns seconds (sph, dem, coupling)."""
        fl, ex = self.fluid, self.ex
        a = time.perf_counter()
        fl.rates()
        fl.advance(self.dt)
        b = time.perf_counter()
        self.sampled.update(*self._sampled)
        self.sim.step(self.substeps)
        c = time.perf_counter()
        g = self.sim.gather(("pid", "x", "v"))
        ex.locate(g["x"])                          # the fluid's lists too
        self.exchange(g["v"])
        if check:
            self._check_balance()
        d = time.perf_counter()
        return b - a, c - b, d - c


def run_sph(case, comm, effects, folder, max_steps=None, log=print, restart=False):
    """Run a two-way SPH-DEM scene; returns diagnostics for summary.json. ``restart``: resume
    from the folder's last checkpoint (fesed/checkpoint.py)."""
    from fesed.checkpoint import Checkpoints, interval_steps
    from fesed.xdmf import ParticleXDMF
    from mpi4py import MPI

    rank = comm.Get_rank()
    t0 = time.perf_counter()
    run = SPHDEM(case, comm, effects)
    fl, dt = run.fluid, run.dt
    setup_s = time.perf_counter() - t0
    n_steps = int(math.ceil(case.numerics.t_end / dt - 1e-9))
    if max_steps is not None:
        n_steps = min(n_steps, max_steps)
    sample_every = max(1, int(round((case.output.sample_interval or dt) / dt)))
    if rank == 0:
        lim = ", ".join(f"{k} {v:.3e}" for k, v in sorted(run.limits.items(), key=lambda kv: kv[1]))
        log(f"SPH-DEM two-way: {run.n_particles} particle(s), {fl.n_fluid} SPH fluid + {fl.n_wall} wall particles "
            f"(spacing {case.sph_spacing:g} m, h = {fl.h_wall:.3g} m), sound speed {fl.config.sound_speed:.3g} m/s, "
            f"background pressure {fl.pbg:.3g} Pa; "
            f"dt = {dt:.4e} s set by {run.binding} (limits [s]: {lim}); {n_steps} steps, "
            f"{run.substeps} DEM sub-steps of {run.dt_dem:.4e} s")
    marks = sample_steps(n_steps, sample_every)
    sampled_steps = set(marks)
    checkpoints, every = Checkpoints(folder.path, comm, case, fresh=not restart), interval_steps(case, dt)
    clock = {"sph_s": 0.0, "dem_s": 0.0, "coupling_s": 0.0}
    deviation = {"max": 0.0}
    floored, first, resume = 0, 1, None
    if restart:
        meta, parts = checkpoints.resume(log)
        run.restore_state(parts)
        loop = parts["loop"]
        clock = {key: float(loop[key]) for key in clock}
        deviation["max"], floored = float(loop["deviation"]), int(loop["floored"])
        first, resume = meta["step"] + 1, parts["recorder"]
    recorder = SettlingRecorder(case, folder, rank, np.array(marks, dtype=float) * dt,
                                extra_columns=("sph_density_deviation [-]",), resume=resume)
    kept = None if resume is None else len(resume["t"])
    cloud = ParticleXDMF(folder.path, rank, name="sph", keep_steps=kept) if case.output.xdmf else None
    progress = Progress(case.numerics.t_end, case.output.progress_interval, rank)

    def record():
        own = fl.n_own
        dev = float(np.abs(fl.rho[:own] / (fl.eps[:own] * fl.rho0) - 1.0).max()) if own else 0.0
        dev = comm.allreduce(dev, op=MPI.MAX)
        deviation["max"] = max(deviation["max"], dev)
        recorder.sample(run.sim, (dev,))
        if cloud is not None:
            fields = {"x": "x", "velocity": "u", "density": "rho", "pressure": "p", "porosity": "eps",
                      "smoothing_length": "h"}
            data = {k: np.concatenate([fl.gather(v), fl.gather(v, walls=True)]) for k, v in fields.items()}
            data["wall"] = (np.arange(fl.n_fluid + fl.n_wall) >= fl.n_fluid).astype(np.int64)
            cloud.write(run.sim.time, data.pop("x"), data)

    if not restart:
        record()
    for k in range(first, n_steps + 1):
        s, dm, cp = run.step(check=(k in sampled_steps))
        clock["sph_s"] += s
        clock["dem_s"] += dm
        clock["coupling_s"] += cp
        floored = max(floored, run.ex.floored)
        if k in sampled_steps:
            record()
        if every and k % every == 0 and k < n_steps:
            parts = run.checkpoint_state()
            parts["loop"] = {"deviation": deviation["max"], "floored": floored, **clock}
            parts["recorder"] = recorder.checkpoint_state()
            checkpoints.save(k, run.sim.time, parts)
        progress.update(run.sim.time, k)
    recorder.close()
    if cloud is not None:
        cloud.close()
    if floored and rank == 0:
        log(f"WARNING: the porosity fell below two_way.porosity_floor = {case.effect('two_way').porosity_floor:g} "
            f"at up to {floored} SPH particle(s); it was raised to the floor there")
    wall = time.perf_counter() - t0
    diag = {
        "simulated": True,
        "method": "sph-dem (two-way)",
        "particles": run.n_particles,
        "sph_fluid_particles": fl.n_fluid,
        "sph_wall_particles": fl.n_wall,
        "sph_spacing": case.sph_spacing,
        "smoothing_length": fl.h_wall,
        "sound_speed": fl.config.sound_speed,
        "background_pressure": fl.pbg,
        "hydrostatic": case.numerics.sph.hydrostatic,
        "mean_pressure_gradient": run.mean_gradient.tolist(),
        "dt_fluid": dt,
        "dt_limits": run.limits,
        "dt_binding": run.binding,
        "dt_dem": run.dt_dem,
        "dem_substeps": run.substeps,
        "fluid_steps": n_steps,
        "steps": run.sim.counters["steps"],
        "neighbour_rebuilds": fl.rebuilds,
        "momentum_exchange_imbalance": run.imbalance,
        "porosity_floored_particles": floored,
        "density_deviation_max": deviation["max"],
        "checkpoints_written": checkpoints.written,
        "restarted_from_step": first - 1 if restart else None,
        "fluid_particle_steps_per_second": fl.n_fluid * n_steps / clock["sph_s"] if clock["sph_s"] > 0 else None,
        "setup_s": setup_s,
        **clock,
        "wall_time": wall,
    }
    diag.update(recorder.terminal(log, window=block_acoustic_period(case, fl.config.sound_speed)))
    report_seed_error(case, diag, rank, log)
    return diag
