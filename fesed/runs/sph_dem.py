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
column :math:`G = \rho_f g`; in a column periodic in z G balances the total weight
(fesed/physics/column.py). With ``"solved"`` the SPH pressure carries the fluid's weight
itself (walled columns only).

Time step: the smallest of the sound-speed CFL, viscous, body-force and drag-relaxation
limits (fesed/sph/fluid.py :meth:`time_step_limits`) and ``numerics.dt`` if the case sets it;
the DEM sub-step also obeys the collision time when contacts are on. Sound speed and
background pressure: fesed/sph/acoustics.py. Details and verification: docs/sph_dem.md.
"""

import time

import numpy as np

from fesed.dem.arrangements import initial_particles
from fesed.dem.sampled_fluid import SampledFluid
from fesed.dem.scene import build_dem
from fesed.dem.time_step import collision_limited, substeps
from fesed.physics.column import mean_pressure_gradient
from fesed.physics.inflow import superficial_velocity
from fesed.physics.settling import particle_volume
from fesed.runs.stepper import Stepper
from fesed.sph.acoustics import background_pressure, block_acoustic_period, sound_speed
from fesed.sph.coupling import DEMExchange
from fesed.sph.fluid import SPHConfig, SPHFluid, eos_density
from fesed.verification.beds import BED_COLUMNS, BED_ROW, bed_row
from fesed.verification.suspensions import SuspensionSamples


class SPHDEM(Stepper):
    """The SPH fluid, the DEM and their exchange for one scene; a driver step is one SPH step."""

    method = "sph-dem (two-way)"
    #: the intrinsic density rho/(eps rho_0) - 1 of the fluid: its largest magnitude, the fluid's
    #: mean (its mass over its intrinsic volume, sum m / sum (m eps/rho)), and the largest magnitude
    #: about that mean (a uniform offset exerts no force in a closed column; a mode is not uniform)
    columns = ("sph_density_deviation [-]", "sph_density_mean_deviation [-]", "sph_density_deviation_about_mean [-]")
    compares_to_seed = True

    def __init__(self, case, comm, effects):
        t0 = time.perf_counter()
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
                           density_diffusion=num.sph.density_diffusion, diffusion_form=num.sph.diffusion_form,
                           continuity=num.sph.continuity, conserve_volume=num.sph.conserve_volume,
                           scheme=num.sph.scheme,
                           background_pressure=background_pressure(case, n, g))
        top = d.size[2]
        hydro = (lambda z: f.density * g * (top - z)) if solved else None
        fluid = SPHFluid(comm, config, hydrostatic=hydro)
        ex = DEMExchange(fluid, effects["drag"], pressure, porosity_floor=case.effect("two_way").porosity_floor,
                         background_on_particles=num.sph.background_on_particles)
        # porosity of eq 4 at the start; superficial density eps rho_f (x hydrostatic factor),
        # masses eps rho_f dx^3: the fluid starts at rest with P = p_h (seed). Each rank hands
        # the exchange the particles of its slab, as the DEM will own them.
        own = np.flatnonzero(fluid.slabs.owner(pos[:, 0]) == comm.Get_rank())
        ex.locate(own, pos[own], vel[own], diam[own])
        p0 = fluid.p[: fluid.nf]                   # owned and ghost rows, from the same values
        fluid.rho[: fluid.nf] = eos_density(p0, fluid.eps[: fluid.nf], f.density, fluid.B, fluid.gam, fluid.pbg)
        fluid.m[: fluid.nf] = fluid.rho[: fluid.nf] * fluid.volume0
        fluid.rhoi[: fluid.nf] = fluid.rho[: fluid.nf] / fluid.eps[: fluid.nf]
        # the analytically carried hydrostatic gradient G and the fluid's body acceleration
        if solved or g == 0.0:
            G = np.zeros(3)
        elif d.periodic[2]:
            m_fluid = float(np.sum(fluid.gather("m")))   # in id order: the same sum on any ranks
            m_part = float(np.sum(vol)) * case.particles.density
            G = mean_pressure_gradient(m_fluid, m_part, m_fluid / f.density + (float(np.sum(vol)) if pressure else 0.0),
                                       gvec)
        else:
            G = f.density * gvec
        fluid.body = gvec - G / f.density if not solved else gvec
        ex.mean_gradient = G
        self.mean_gradient = G
        self.fluid, self.ex = fluid, ex
        first = self.exchange()
        # time steps
        limits = fluid.time_step_limits(extra_rate=ex.max_rate())
        if num.dt is not None:
            limits["numerics.dt"] = num.dt
        self.limits = limits
        self.binding = min(limits, key=limits.get)
        self.dt = limits[self.binding]
        contact = effects.get("contacts")
        dt_dem = collision_limited(case, contact, num.dt_dem or self.dt / num.dem_substeps)
        self.substeps, self.dt_dem = substeps(self.dt, dt_dem)
        self.sample_interval = self.dt
        self.sampled = SampledFluid(pressure)
        self.sim = build_dem(case, comm, effects, self.dt_dem, fluid=self.sampled,
                             particles=(pos, vel, blocks), setup=False)
        self.sampled.assign(self.sim.state, *self._by_id(own, first, n))     # set-up only: O(N)
        self.sim.setup()
        self.imbalance = 0.0
        self._check_balance()
        self.loop = {"sph_s": 0.0, "dem_s": 0.0, "coupling_s": 0.0, "deviation": 0.0, "floored": 0}
        self.cloud = None
        self.driven = d.driven
        self.suspension = SuspensionSamples(case, float(np.sum(vol))) if SuspensionSamples.applies(case) else None
        if self.suspension is not None:
            self.columns = self.columns + self.suspension.columns
        self.bed_rows = []                     # (t, *BED_COLUMNS) at the samples of a driven column
        if self.driven:
            self.columns = self.columns + BED_COLUMNS
        self.setup_s = time.perf_counter() - t0

    def exchange(self):
        """Step 3 of the module docstring at the fluid's current state, for the particles of the
        last :meth:`DEMExchange.locate`; returns their (u, eps, pressure force or None). The
        fluid's pressures pass it starts with is the fluid's time (``pressures_s``), not the
        exchange's."""
        t = time.perf_counter()
        self.fluid.pressures()
        self.pressures_s = time.perf_counter() - t
        sampled = self.ex.sample()
        self.ex.react()
        return sampled

    def _by_id(self, ids, sampled, n):
        """Every rank's sampled fluid at the particles ``ids`` as arrays of all n particles by id."""
        return [None if value is None else self.fluid.slabs.gather(ids, value, n) for value in sampled]

    def _check_balance(self):
        resid, scale = self.ex.balance()
        if scale > 0:
            self.imbalance = max(self.imbalance, float(np.abs(resid).max() / scale))

    def checkpoint_state(self):
        """The parts of a checkpoint (fesed/output/checkpoint.py): fluid, exchange, DEM (with the
        fluid sampled at its particles)."""
        return {"sph": self.fluid.checkpoint_state(), "exchange": self.ex.checkpoint_state(),
                "dem": self.sim.checkpoint_state(),
                "coupled": {"imbalance": self.imbalance,
                            "suspension": self.suspension.state() if self.suspension is not None else SuspensionSamples.empty(),
                            "bed": np.asarray(self.bed_rows, float).reshape(-1, BED_ROW),
                            "mean_gradient": np.array(self.mean_gradient), "body": np.asarray(self.fluid.body, float)},
                "loop": dict(self.loop)}

    def restore_state(self, parts):
        self.fluid.restore_state(parts["sph"])
        self.ex.restore_state(parts["exchange"])
        self.sim.restore_state(parts["dem"])
        self.imbalance = float(parts["coupled"]["imbalance"])
        coupled = parts["coupled"]
        if self.suspension is not None and "suspension" in coupled:
            self.suspension.restore(coupled["suspension"])
        if "bed" in coupled:
            self.bed_rows = [tuple(r) for r in np.asarray(coupled["bed"]).reshape(-1, BED_ROW)]
            self.mean_gradient[:] = coupled["mean_gradient"]
            self.fluid.body = np.asarray(coupled["body"], float)
        if "loop" in parts:
            for key, value in self.loop.items():
                self.loop[key] = type(value)(parts["loop"][key])

    def step(self, check=False):
        """One SPH step and its DEM sub-steps; returns seconds (sph, dem, coupling)."""
        fl, ex = self.fluid, self.ex
        a = time.perf_counter()
        fl.rates()
        if self.driven:
            self._drive()
        fl.advance(self.dt)
        b = time.perf_counter()
        self.sim.step(self.substeps)
        c = time.perf_counter()
        st, n = self.sim.state, self.sim.state.n_real
        ex.locate(st.pid[:n], st.x[:n], st.v[:n], 2.0 * st.radius[:n])     # the fluid's lists too
        self.sampled.update(st, *self.exchange())
        if check:
            self._check_balance()
        d = time.perf_counter()
        return b - a + self.pressures_s, c - b, d - c - self.pressures_s



    # -- the driver's side (fesed/runs/driver.py) ---------------------------------------------
    def _scheme(self):
        """The scheme and continuity a run uses, in words (numerics.sph; docs/sph_dem.md)."""
        s = self.case.numerics.sph
        words = [f"{s.scheme} scheme", "continuity: seed eq 5" if s.continuity == "superficial" else "continuity: mixture"]
        words += [w for on, w in ((s.conserve_volume, "volume held"), (s.background_on_particles, "P0 on the particles"))
                  if on]
        return ", ".join(words)

    def describe(self, n_steps):
        fl = self.fluid
        lim = ", ".join(f"{k} {v:.3e}" for k, v in sorted(self.limits.items(), key=lambda kv: kv[1]))
        return (f"SPH-DEM two-way: {self.n_particles} particle(s), {fl.n_fluid} SPH fluid + {fl.n_wall} wall particles "
                f"(spacing {self.case.sph_spacing:g} m, h = {fl.h_wall:.3g} m), sound speed {fl.config.sound_speed:.3g} m/s, "
                f"background pressure {fl.pbg:.3g} Pa; {self._scheme()}; "
                f"dt = {self.dt:.4e} s set by {self.binding} (limits [s]: {lim}); {n_steps} steps, "
                f"{self.substeps} DEM sub-steps of {self.dt_dem:.4e} s")

    def advance(self, n, sample):
        loop = self.loop
        for i in range(n):
            s, dm, cp = self.step(check=sample and i == n - 1)
            loop["sph_s"] += s
            loop["dem_s"] += dm
            loop["coupling_s"] += cp
            loop["floored"] = max(loop["floored"], self.ex.floored)

    def row(self):
        from mpi4py import MPI

        fl = self.fluid
        own = fl.n_own
        intrinsic = fl.rho[:own] / fl.eps[:own]
        rel = intrinsic / fl.rho0 - 1.0
        sums = np.array([fl.m[:own].sum(), (fl.m[:own] / intrinsic).sum()])      # mass, intrinsic volume
        self.comm.Allreduce(MPI.IN_PLACE, sums, op=MPI.SUM)
        mean = sums[0] / (fl.rho0 * sums[1]) - 1.0 if sums[1] > 0 else 0.0
        peaks = np.array([np.abs(rel).max(), np.abs(rel - mean).max()]) if own else np.zeros(2)
        self.comm.Allreduce(MPI.IN_PLACE, peaks, op=MPI.MAX)
        dev, about = peaks
        self.loop["deviation"] = max(self.loop["deviation"], dev)
        density = (float(dev), float(mean), float(about))
        if self.driven:
            return (*density, *self._bed_row())
        if self.suspension is None:
            return density
        uf = None
        if not self.suspension.closed:           # u_f: mass-weighted, int eps u / int eps
            uf = self.comm.allreduce(float((fl.m[:own] * fl.u[:own, 2]).sum())) / sums[0]
        g = self.sim.gather(("x", "v"))
        return (*density, *self.suspension.sample_particles(self.sim.time, g["x"][:, 2], g["v"], uf,
                                                       self.ex.fluid_particle_force()[2]))

    def _drive(self):
        r"""Hold the driven column's superficial velocity (1/V) sum m u_z / rho_f at its value at
        the end of this step: a uniform acceleration of every fluid particle, added to the rates
        just computed, makes the fluid's momentum after the kick exactly the target's; it is a
        change of the mean pressure gradient by :math:`-\rho_f \Delta a` (model A: the fluid
        feels :math:`-\varepsilon G`, the particles :math:`-V G`), kept for later steps.
        Collective."""
        fl, own = self.fluid, self.fluid.n_own
        rho, volume = self.case.fluid.density, float(np.prod(self.case.domain.size))
        target = superficial_velocity(self.case.domain, self.sim.time + self.dt) * rho * volume
        m = fl.m[:own]
        momentum = self.comm.allreduce(float(np.sum(m * (fl.u[:own, 2] + self.dt * fl.acc[:own, 2]))))
        mass = self.comm.allreduce(float(np.sum(m)))
        change = (target - momentum) / (mass * self.dt)
        fl.acc[:own, 2] += change
        fl.body = np.asarray(fl.body, float) + np.array([0.0, 0.0, change])
        self.mean_gradient[2] -= rho * change       # the exchange's mean_gradient is this array

    def _bed_row(self):
        """(U, dP, bed height, bed porosity, F_z) of a driven column now (collective)."""
        z = self.sim.gather(("x",))["x"][:, 2]
        row = bed_row(self.case, self.sim.time, -float(self.mean_gradient[2]) * self.case.domain.size[2], z,
                      self.ex.fluid_particle_force()[2])
        self.bed_rows.append((self.sim.time, *row))
        return row

    def report(self, log=print):
        if self.driven and self.bed_rows:
            from fesed.verification.beds import bed_report

            return bed_report(self.case, np.asarray(self.bed_rows, float).reshape(-1, BED_ROW), self.n_particles,
                              self.comm.Get_rank(), log)
        if self.suspension is None:
            return {}
        return self.suspension.report(self.comm.Get_rank(), log, z_end=self.sim.gather(("x",))["x"][:, 2])

    def open_output(self, folder, kept_rows, kept_time):
        if self.case.output.xdmf:
            from fesed.output.xdmf import ParticleXDMF

            self.cloud = ParticleXDMF(folder.path, self.comm.Get_rank(), name="sph", keep_steps=kept_rows)

    def write_output(self):
        if self.cloud is None:
            return
        fl = self.fluid
        fields = {"x": "x", "velocity": "u", "density": "rho", "pressure": "p", "porosity": "eps",
                  "smoothing_length": "h"}
        data = {k: np.concatenate([fl.gather(v), fl.gather(v, walls=True)]) for k, v in fields.items()}
        data["wall"] = (np.arange(fl.n_fluid + fl.n_wall) >= fl.n_fluid).astype(np.int64)
        self.cloud.write(self.sim.time, data.pop("x"), data)

    def close_output(self):
        if self.cloud is not None:
            self.cloud.close()

    def floored(self):
        return self.loop["floored"], "SPH particle(s)"

    def plateau_window(self):
        return block_acoustic_period(self.case, self.fluid.config.sound_speed)

    def diagnostics(self, n_steps, loop_s):
        fl, loop, case = self.fluid, self.loop, self.case
        return {
            "particles": self.n_particles, "sph_fluid_particles": fl.n_fluid, "sph_wall_particles": fl.n_wall,
            "sph_spacing": case.sph_spacing, "smoothing_length": fl.h_wall, "sound_speed": fl.config.sound_speed,
            "background_pressure": fl.pbg, "hydrostatic": case.numerics.sph.hydrostatic,
            "mean_pressure_gradient": self.mean_gradient.tolist(), "dt_fluid": self.dt, "dt_limits": self.limits,
            "dt_binding": self.binding, "dt_dem": self.dt_dem, "dem_substeps": self.substeps,
            "fluid_steps": n_steps, "steps": self.sim.counters["steps"], "neighbour_rebuilds": fl.rebuilds,
            "momentum_exchange_imbalance": self.imbalance, "porosity_floored_particles": loop["floored"],
            "density_deviation_max": loop["deviation"],
            "fluid_particle_steps_per_second": fl.n_fluid * n_steps / loop["sph_s"] if loop["sph_s"] > 0 else None,
            "sph_s": loop["sph_s"], "dem_s": loop["dem_s"], "coupling_s": loop["coupling_s"],
            **self.exchange_volume(n_steps),
        }

    def exchange_volume(self, n_steps):
        """What the SPH-DEM exchange moves (fesed/sph/coupling.py), on the busiest rank: bytes
        sent per fluid step, particles held (the roster), real particles owned. Collective."""
        from mpi4py import MPI

        per_step = self.ex.bytes_sent / max(n_steps, 1)
        return {"exchange_bytes_per_step_max": self.comm.allreduce(per_step, op=MPI.MAX),
                "exchange_records_max": self.comm.allreduce(len(self.ex.pid), op=MPI.MAX),
                "particles_per_rank_max": self.comm.allreduce(self.sim.state.n_real, op=MPI.MAX)}
