r"""A two-way DEM-CFD scene: the DEM and the volume-averaged fluid, exchanging through a kernel
or the cells of a particle-in-cell grid (fesed/coupling/exchange.py).

One fluid step of :math:`\Delta t` (``numerics.dt``, default tau_p/10 as in the seed) is

1. the DEM advances :math:`n_s` sub-steps (``numerics.dem_substeps``) with the fluid velocity,
   porosity and pressure-gradient force sampled after the last fluid step; its drag is
   integrated exactly for the frozen :math:`\gamma, \bar u` (fesed/dem/integrator.py), so any
   :math:`\Delta t / \tau_p` is stable;
2. the particles at the new time are deposited on the mesh (porosity and drag sources);
3. the fluid takes one BDF step with the exchange :math:`-(\beta u - m)` implicit in u and
   :math:`\partial\varepsilon/\partial t` in continuity (fesed/fem/vans.py);
4. the new fluid is read back at the particles with the same weights.

Particles feel gravity, drag with the case's law and, with the ``pressure_gradient`` effect,
:math:`-V\nabla p` of the solved fluid (which carries buoyancy: there is no separate buoyancy
in a two-way scene). Details and verification: docs/dem_cfd.md.
"""

import time

import numpy as np

from fesed.coupling.exchange import Exchange, cell_grid
from fesed.dem.arrangements import initial_particles
from fesed.dem.sampled_fluid import SampledFluid
from fesed.dem.scene import build_dem
from fesed.dem.time_step import substeps, time_steps
from fesed.physics.column import mean_pressure_gradient
from fesed.physics.inflow import superficial_velocity
from fesed.physics.settling import particle_volume
from fesed.runs.stepper import Stepper
from fesed.verification.beds import BED_COLUMNS, BED_ROW, bed_row
from fesed.verification.suspensions import SuspensionSamples

#: The pressure block of a coupled run takes PETSc's GAMG instead of hypre's BoomerAMG, which
#: failed at random on one rank in two-way runs ("Error in HYPRE solver, error code 1"; the
#: other rank then waits); docs/dem_cfd.md. ``numerics.petsc`` overrides it.
COUPLED_PETSC = {"fieldsplit_p_pc_type": "gamg"}


def column_gradient(case, solid):
    """G [Pa/m] of a column periodic in z for particles of volume ``solid`` [m^3]
    (fesed/physics/column.py): the fluid feels -eps G (model A) or -G (model B), each particle
    with ``pressure_gradient`` -V G."""
    if not case.has("gravity"):
        return np.zeros(3)
    box = float(np.prod(case.domain.size))
    acted = (box - solid if case.numerics.fluid_model == "A" else box) + (solid if case.has("pressure_gradient") else 0.0)
    return mean_pressure_gradient(case.fluid.density * (box - solid), case.particles.density * solid, acted,
                                  (0.0, 0.0, -case.effect("gravity").g))


def fluid_solver(case, comm, planes_z=(), solid_volume=0.0):
    """(VANSSolver, mesh) of the case's column, terms from its effects; ``planes_z``: heights
    the mesh must have faces at; ``solid_volume`` [m^3] of the particles."""
    from fesed.fem.mesh import column_mesh
    from fesed.fem.terms import fluid_terms, solver_settings
    from fesed.fem.vans import VANSSolver

    d = case.domain
    mesh, _, facets = column_mesh(comm, d.size, case.numerics.cell_size, d.periodic, planes_z=planes_z,
                                  kind=case.numerics.mesh)
    gravity = (0.0, 0.0, -case.effect("gravity").g) if case.has("gravity") else None
    solver, options = solver_settings(case)
    space = "DG0" if case.numerics.porosity_scheme == "cell" else "P1"
    fluid = VANSSolver(mesh, facets, d.size, fluid_terms(case, coupled=True), gravity=gravity,
                       solver=solver, petsc_options={**COUPLED_PETSC, **options}, coupling_space=space,
                       mean_pressure_gradient=column_gradient(case, solid_volume) if d.periodic[2] else None)
    return fluid, mesh


class DEMCFD(Stepper):
    """The DEM, the VANS fluid and their exchange; a driver step is one fluid step."""

    method = "dem-cfd (two-way)"
    columns = ("fluid_krylov_iterations [-]", "continuity_residual [-]", "pressure_disturbance [Pa]")
    compares_to_seed = True

    def __init__(self, case, comm, effects):
        t0 = time.perf_counter()
        self.case, self.comm = case, comm
        dt, dt_dem = time_steps(case, effects.get("contacts"))
        self.substeps, self.dt_dem = substeps(dt, dt_dem)
        self.dt = self.sample_interval = dt
        self.cells = case.numerics.porosity_scheme == "cell"
        self.grid, self.planes = cell_grid(case) if self.cells else (None, ())
        particles = initial_particles(case)
        self.n_particles = len(particles[0])
        self.fluid, self.mesh = fluid_solver(case, comm, self.planes,
                                             self.n_particles * particle_volume(case.particles.diameter))
        self.sampled = SampledFluid(case.has("pressure_gradient"), implicit=case.numerics.counterflow == "implicit")
        self.sim = build_dem(case, comm, effects, self.dt_dem, fluid=self.sampled, particles=particles, setup=False)
        self.ex = Exchange(case, self.sim, self.fluid, effects, self.grid)
        self.periodic_z = bool(case.domain.periodic[2])
        if case.has("gravity") and not self.periodic_z:   # hydrostatic rest (periodic z: p~ = 0, G carries it)
            rho, g, top = case.fluid.density, case.effect("gravity").g, case.domain.size[2]
            self.fluid.p.interpolate(lambda X: rho * g * (top - X[2]))
        self.volume = self.ex.deposit(first=True)
        self.ex.read_back()
        self.sim.setup()       # once, with the sampled fluid: each force call advances contact springs
        self.solid = float(comm.allreduce(float(np.sum(self.ex.own()[2]))))
        self.loop = {"iterations": 0, "setups": 0, "last_its": 0, "dem_s": 0.0, "coupling_s": 0.0, "fluid_s": 0.0,
                     "assemble_s": 0.0, "solve_s": 0.0, "continuity_residual": 0.0, "solid_volume_error": 0.0,
                     "exchange_bytes": 0, "exchange_steps": 0}
        self.resid = (0.0, 0.0)                # continuity residual (absolute, relative) of the last sample
        self.inflow, self.driven = case.domain.bottom == "inlet", case.domain.driven
        self.flow = self.inflow or self.driven   # a flow-through column: an inlet, or driven by G
        self._set_flow(0.0)
        self.bed_rows = []                     # (t, *BED_COLUMNS) at the samples of a flow-through column
        self.suspension = SuspensionSamples(case, self.solid) if SuspensionSamples.applies(case) else None
        if self.suspension is not None:
            self.columns = self.columns + self.suspension.columns
        if self.flow:
            self.columns = self.columns + BED_COLUMNS
        self.fields = None
        self.setup_s = time.perf_counter() - t0

    def describe(self, n_steps):
        case, grid, planes = self.case, self.grid, self.planes
        scheme = (f"cell porosity on {'x'.join(map(str, grid.shape))} grid cells"
                  + (f", mesh faces at z = {', '.join(f'{z:.6g}' for z in planes)} m" if planes else "")
                  if self.cells else f"kernel radius {case.kernel_radius:g} m")
        return (f"DEM-CFD two-way: {self.n_particles} particle(s), fluid {self.fluid.dofs} dofs "
                f"(h = {case.numerics.cell_size:g} m), {scheme}, dt = {self.dt:.4e} s ({n_steps} steps), "
                f"{self.substeps} DEM sub-steps of {self.dt_dem:.4e} s; solid volume on the mesh {self.volume:.6e} m^3")

    def advance(self, n, sample):
        loop, ex, fluid = self.loop, self.ex, self.fluid
        for i in range(n):
            check = sample and i == n - 1
            sent = ex.coupling.router.bytes_sent
            a = time.perf_counter()
            self.sim.step(self.substeps)
            b = time.perf_counter()
            deposited = ex.deposit()
            self._set_flow(self.sim.time)
            c = time.perf_counter()
            info = fluid.step(self.dt, residual=check)
            ex.advance_own(self.dt)
            d = time.perf_counter()
            ex.read_back(check=check)
            if self.solid > 0:
                loop["solid_volume_error"] = max(loop["solid_volume_error"], abs(deposited - self.solid) / self.solid)
            if check:
                self.resid = fluid.last_residual
                loop["continuity_residual"] = max(loop["continuity_residual"], self.resid[1])
            e = time.perf_counter()
            loop["dem_s"] += b - a
            loop["coupling_s"] += (c - b) + (e - d)
            loop["fluid_s"] += d - c
            loop["iterations"] += info.iterations
            loop["setups"] += info.setups
            loop["last_its"] = info.iterations
            loop["assemble_s"] += info.assemble_s
            loop["solve_s"] += info.solve_s
            loop["exchange_steps"] += 1
            loop["exchange_bytes"] += ex.coupling.router.bytes_sent - sent

    def row(self):
        g = self.case.effect("gravity").g if self.case.has("gravity") and not self.periodic_z else 0.0
        disturbance = self.fluid.pressure_disturbance(self.case.fluid.density, g, self.case.domain.size[2])
        row = (self.loop["last_its"], self.resid[1], disturbance)
        if self.flow or self.suspension is not None:   # the particle heights, gathered at samples only
            g = self.sim.gather(("x", "v"))
        if self.flow:
            friction = self.fluid.end_friction() if self.inflow else 0.0
            row += bed_row(self.case, self.sim.time, self.pressure_drop(), g["x"][:, 2],
                           self.ex.fluid_particle_force()[2], friction)
            self.bed_rows.append((self.sim.time, *row[-len(BED_COLUMNS):]))
        if self.suspension is not None:
            uf = None if self.suspension.closed else float(self.fluid.mean_velocity()[2])
            row += self.suspension.sample_particles(self.sim.time, g["x"][:, 2], g["v"], uf,
                                                    self.ex.fluid_particle_force()[2])
        return row

    def report(self, log=print):
        if self.suspension is not None and self.suspension.rows:
            return self.suspension.report(self.comm.Get_rank(), log, z_end=self.sim.gather(("x",))["x"][:, 2])
        if not self.flow:
            return {}
        from fesed.verification.beds import bed_report

        return bed_report(self.case, np.asarray(self.bed_rows, float).reshape(-1, BED_ROW), self.n_particles,
                          self.comm.Get_rank(), log)

    def _set_flow(self, t):
        """The inlet's velocity or the driven column's held flux at time ``t`` (collective)."""
        if self.inflow:
            self.fluid.set_inlet(superficial_velocity(self.case.domain, t))
        elif self.driven:
            self.fluid.hold_flux(superficial_velocity(self.case.domain, t))

    def pressure_drop(self):
        """[Pa] the pressure at z = 0 minus that at Lz: mean inlet minus mean outlet pressure, or
        -G_z Lz in a driven column. Collective."""
        if self.driven:
            return -float(self.fluid.mean_pressure_gradient[2]) * self.case.domain.size[2]
        p_in, p_out = self.fluid.end_pressures()
        return p_in - p_out

    def open_output(self, folder, kept_rows, kept_time):
        if self.case.output.xdmf:
            from fesed.output.xdmf import FieldXDMF

            self.fields = FieldXDMF(folder.path, self.mesh, keep_until=kept_time)

    def write_output(self):
        if self.fields is not None:
            self.fluid.write(self.fields, self.sim.time)

    def close_output(self):
        if self.fields is not None:
            self.fields.close()

    def progress_note(self):
        return f"fluid iterations {self.loop['last_its']}"

    def checkpoint_state(self):
        loop = {**self.loop, "imbalance": self.ex.imbalance, "floored_max": self.ex.floored_max}
        own = {} if self.ex.disturbance is None else {"own": self.ex.disturbance.checkpoint_state()}
        return {"dem": self.sim.checkpoint_state(), "fluid": self.fluid.checkpoint_state(), **own,
                "loop": loop,
                "bed": {"rows": np.asarray(self.bed_rows, float).reshape(-1, BED_ROW),
                        "suspension": self.suspension.state() if self.suspension else SuspensionSamples.empty()}}

    def restore_state(self, parts):
        self.sim.restore_state(parts["dem"])
        self.fluid.restore_state(parts["fluid"])
        if self.ex.disturbance is not None:
            self.ex.disturbance.restore_state(parts["own"])
        self.sampled.restore_state(self.sim.state, parts.get("sampled"))
        self.bed_rows = [tuple(r) for r in np.asarray(parts["bed"]["rows"]).reshape(-1, BED_ROW)] if "bed" in parts else []
        if self.suspension is not None and "bed" in parts:
            self.suspension.restore(parts["bed"]["suspension"])
        loop = parts["loop"]
        for key, value in self.loop.items():
            self.loop[key] = type(value)(loop.get(key, value))
        self.ex.imbalance, self.ex.floored_max = float(loop["imbalance"]), int(loop["floored_max"])

    def floored(self):
        return self.ex.floored_max, "mesh node(s)"

    def exchange_volume(self):
        """What the particle-mesh exchange moves (fesed/coupling/routing.py), on the busiest
        rank: bytes sent per fluid step, particle records held, and real particles owned.
        Collective."""
        from mpi4py import MPI

        per_step = self.loop["exchange_bytes"] / max(self.loop["exchange_steps"], 1)
        return {"exchange_bytes_per_step_max": self.comm.allreduce(per_step, op=MPI.MAX),
                "exchange_records_max": self.comm.allreduce(self.ex.coupling.router.records, op=MPI.MAX),
                "particles_per_rank_max": self.comm.allreduce(self.sim.state.n_real, op=MPI.MAX)}

    def diagnostics(self, n_steps, loop_s):
        case, fluid, loop = self.case, self.fluid, self.loop
        return {
            "particles": self.n_particles, "dt_fluid": self.dt, "dt_dem": self.dt_dem, "dem_substeps": self.substeps,
            "fluid_steps": n_steps, "fluid_dofs": fluid.dofs, "cell_size": case.numerics.cell_size,
            "porosity_scheme": case.numerics.porosity_scheme,
            "mean_pressure_gradient": None if fluid.mean_pressure_gradient is None else fluid.mean_pressure_gradient.tolist(),
            "kernel_radius": None if self.cells else case.kernel_radius,
            "pic_cells": list(self.grid.shape) if self.cells else None,
            "steps": self.sim.counters["steps"], "fluid_krylov_iterations": loop["iterations"],
            "fluid_preconditioner_setups": loop["setups"],
            "momentum_exchange_imbalance": self.ex.imbalance, "porosity_floored_nodes": self.ex.floored_max,
            "solid_volume_on_mesh": self.volume, "solid_volume_error_max": loop["solid_volume_error"],
            "continuity_residual_max": loop["continuity_residual"],
            "own_disturbance_max": None if self.ex.disturbance is None else self.ex.disturbance.largest,
            "dem_s": loop["dem_s"], "coupling_s": loop["coupling_s"], "fluid_s": loop["fluid_s"],
            "fluid_assemble_s": loop["assemble_s"], "fluid_solve_s": loop["solve_s"], **self.exchange_volume(),
        }

    def close(self):
        if self.ex.disturbance is not None:
            self.ex.disturbance.destroy()
        self.fluid.destroy()
