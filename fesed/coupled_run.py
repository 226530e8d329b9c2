r"""A two-way DEM-CFD scene: the DEM and the volume-averaged fluid, exchanging through a kernel.

One fluid step of :math:`\Delta t` (``numerics.dt``, default tau_p/10 as in the seed) is

1. the DEM advances :math:`n_s` sub-steps (``numerics.dem_substeps``) with the fluid velocity,
   porosity and pressure-gradient force sampled after the last fluid step; its drag is
   integrated exactly for the frozen :math:`\gamma, \bar u` (fesed/dem/integrator.py), so any
   :math:`\Delta t / \tau_p` is stable;
2. the particles at the new time are smoothed onto the mesh (fesed/coupling/mesh.py):
   porosity, :math:`\beta = \sum\gamma_j W_j` and :math:`m = \sum\gamma_j v_j W_j`, with
   :math:`\gamma_j` from the drag law at the particle's slip and porosity;
3. the fluid takes one BDF step with the exchange :math:`-(\beta u - m)` implicit in u and
   :math:`\partial\varepsilon/\partial t` in continuity;
4. the new fluid is read back at the particles with the same kernel, so the particle drag
   :math:`\sum_j\gamma_j(\bar u_j - v_j)` is exactly minus the drag on the fluid.

Particles feel gravity, drag with the case's law and, with the ``pressure_gradient`` effect,
:math:`-V\nabla p` of the solved fluid (which carries buoyancy: there is no separate
buoyancy in a two-way scene). The first DEM half-kick of a fluid step still uses the fluid of
the step before (forces are evaluated at the end of each DEM step).
"""

import math
import time

import numpy as np

from fesed.coupling.mesh import MeshCoupling
from fesed.particle_run import SettlingRecorder, build_dem, sample_steps, time_steps
from fesed.references import report_seed_error
from fesed.results import Progress


#: The pressure block of a coupled run takes PETSc's GAMG instead of hypre's BoomerAMG: in
#: two-way runs on the 3.6k-dof column, BoomerAMG failed at random ("Error in HYPRE solver,
#: error code 1" on rank 0, in 5 of about 40 runs of 129 steps, at different steps of the
#: same deterministic run; the other rank then waits forever). GAMG: 29 instead of 26 Krylov
#: iterations and 0.61 instead of 0.43 s per fluid step at 21k dofs. numerics.petsc overrides it.
COUPLED_PETSC = {"fieldsplit_p_pc_type": "gamg"}


class SampledFluid:
    """The fluid the DEM sees between two fluid steps, per particle id: velocity [m/s],
    porosity [-] and the pressure-gradient force [N] (the DEM's ``fluid`` hook)."""

    def __init__(self, n, pressure_force):
        self.u = np.zeros((n, 3))
        self.eps = np.ones(n)
        self.force = np.zeros((n, 3)) if pressure_force else None

    def update(self, u, eps, force=None):
        self.u[:], self.eps[:] = u, eps
        if self.force is not None:
            self.force[:] = force

    def checkpoint_state(self):
        out = {"u": self.u.copy(), "eps": self.eps.copy()}
        if self.force is not None:
            out["force"] = self.force.copy()
        return out

    def restore_state(self, data):
        self.update(data["u"], data["eps"], data.get("force"))

    def sample(self, state):
        ids = state.pid[: state.n_real]
        return self.u[ids], self.eps[ids], None if self.force is None else self.force[ids]


def cell_grid(case):
    """(CellGrid, mesh planes z) of the cell porosity scheme: the lattice cells of a block
    arrangement (whose top and bottom become mesh faces) unless numerics.pic_cell_size is set,
    else cells of about numerics.cell_size."""
    from fesed.config.schema import Block
    from fesed.coupling.cells import lattice_grid, uniform_grid
    from fesed.dem.arrangements import lattice_block

    d, num, arr = case.domain, case.numerics, case.particles.arrangement
    if isinstance(arr, Block) and num.pic_cell_size is None:
        pos, spacing = lattice_block(arr, case.particles.diameter, d.size, d.periodic)
        grid = lattice_grid(pos[0], spacing, d.size, d.periodic)
        faces = (pos[:, 2].min() - 0.5 * spacing[2], pos[:, 2].max() + 0.5 * spacing[2])
        tol = 1e-9 * d.size[2]
        planes = () if d.periodic[2] else tuple(z for z in faces if tol < z < d.size[2] - tol)
        return grid, planes
    return uniform_grid(d.size, num.pic_cell_size or num.cell_size), ()


def fluid_solver(case, comm, planes_z=(), solid_volume=0.0):
    """(VANSSolver, mesh) of the case's column, terms from its effects; ``planes_z``: heights
    the mesh must have faces at; ``solid_volume`` [m^3] of the particles (a column periodic in
    z carries their weight by its mean pressure gradient)."""
    from fesed.fem.mesh import column_mesh
    from fesed.fem.terms import fluid_terms, solver_settings
    from fesed.fem.vans import VANSSolver

    d = case.domain
    mesh, _, facets = column_mesh(comm, d.size, case.numerics.cell_size, d.periodic, planes_z=planes_z)
    gravity = (0.0, 0.0, -case.effect("gravity").g) if case.has("gravity") else None
    solver, options = solver_settings(case)
    space = "DG0" if case.numerics.porosity_scheme == "cell" else "P1"
    fluid = VANSSolver(mesh, facets, d.size, fluid_terms(case, coupled=True), gravity=gravity,
                       solver=solver, petsc_options={**COUPLED_PETSC, **options}, coupling_space=space,
                       mean_pressure_gradient=mean_pressure_gradient(case, solid_volume) if d.periodic[2] else None)
    return fluid, mesh


def mean_pressure_gradient(case, solid):
    """G [Pa/m] of a column periodic in z: the mean pressure gradient that carries the weight of
    fluid and particles, since no wall does. The fluid feels -eps G (model A; -G in model B)
    and, with ``pressure_gradient``, each particle -V G, so G times the volume they act on is
    the total weight: G = (rho_f V_fluid + rho_p V_solid) g / (V_fluid [or V_box] + V_solid),
    ``solid`` = V_solid [m^3]."""
    if not case.has("gravity"):
        return np.zeros(3)
    g = np.array([0.0, 0.0, -case.effect("gravity").g])
    box = float(np.prod(case.domain.size))
    weight = case.fluid.density * (box - solid) + case.particles.density * solid
    acted = (box - solid if case.numerics.fluid_model == "A" else box) + (solid if case.has("pressure_gradient") else 0.0)
    return weight * g / acted


class Exchange:
    """Steps 2 and 4 of the module docstring for one DEM and one fluid."""

    def __init__(self, case, sim, fluid, effects, grid=None):
        self.case, self.sim, self.fluid = case, sim, fluid
        params = case.effect("two_way")
        radius = None if grid is not None else case.kernel_radius
        self.coupling = MeshCoupling(fluid, case.domain.size, case.domain.periodic, radius,
                                     params.porosity_floor, grid=grid)
        self.drag = effects["drag"]
        self.pressure = case.has("pressure_gradient")
        self.sampled = sim.fluid
        self.imbalance = 0.0
        self.floored_max = 0

    def particles(self):
        return self.sim.gather(("pid", "x", "v", "volume", "radius"))

    def deposit(self, first=False):
        """Step 2: particles -> mesh at their current positions. Returns the deposited volume."""
        g = self.particles()
        self.coupling.locate(g["x"])
        s = self.sampled
        slip = np.linalg.norm(g["v"] - s.u, axis=1)
        gamma = self.drag.coefficient(slip, s.eps, 2.0 * g["radius"])
        self._last = (g, gamma)
        volume = self.coupling.project(g["volume"], gamma, g["v"])
        self.floored_max = max(self.floored_max, self.coupling.floored)
        if first:
            self.fluid.start_porosity()
        return volume

    def read_back(self, check=False):
        """Step 4: mesh -> particles. ``check``: record the drag balance (costs 3 assemblies)."""
        u, eps, gradp = self.coupling.sample()
        g, gamma = self._last
        if self.fluid.mean_pressure_gradient is not None:
            gradp = gradp + self.fluid.mean_pressure_gradient
        force = -g["volume"][:, None] * gradp if self.pressure else None
        self.sampled.update(u, eps, force)
        if check:
            on_particles = np.sum(gamma[:, None] * (u - g["v"]), axis=0)
            on_fluid = self.coupling.fluid_exchange()
            scale = max(np.abs(on_particles).max(), 1e-300)
            self.imbalance = max(self.imbalance, float(np.abs(on_particles + on_fluid).max() / scale))
        return u, eps, gradp


def run_coupled(case, comm, effects, folder, max_steps=None, log=print, restart=False):
    """Run a two-way scene; returns diagnostics for summary.json. ``max_steps`` caps fluid
    steps; ``restart``: resume from the folder's last checkpoint (fesed/checkpoint.py)."""
    from fesed.checkpoint import Checkpoints, interval_steps
    from fesed.xdmf import FieldXDMF

    rank = comm.Get_rank()
    dt, dt_dem = time_steps(case, effects.get("contacts"))
    substeps = max(1, int(math.ceil(dt / dt_dem - 1e-9)))
    dt_dem = dt / substeps
    n_steps = int(math.ceil(case.numerics.t_end / dt - 1e-9))
    if max_steps is not None:
        n_steps = min(n_steps, max_steps)
    sample_every = max(1, int(round((case.output.sample_interval or dt) / dt)))

    t0 = time.perf_counter()
    cells = case.numerics.porosity_scheme == "cell"
    grid, planes = cell_grid(case) if cells else (None, ())
    from fesed.analytic import particle_volume
    from fesed.dem.arrangements import initial_particles

    particles = initial_particles(case)
    n_particles = len(particles[0])
    fluid, mesh = fluid_solver(case, comm, planes, n_particles * particle_volume(case.particles.diameter))
    sampled = SampledFluid(n_particles, case.has("pressure_gradient"))
    sim = build_dem(case, comm, effects, dt_dem, fluid=sampled, particles=particles, setup=False)
    ex = Exchange(case, sim, fluid, effects, grid)
    periodic_z = bool(case.domain.periodic[2])
    if case.has("gravity") and not periodic_z:     # start from hydrostatic rest (periodic z: p~ = 0, G carries it)
        rho, g, top = case.fluid.density, case.effect("gravity").g, case.domain.size[2]
        fluid.p.interpolate(lambda X: rho * g * (top - X[2]))
    volume = ex.deposit(first=True)
    ex.read_back()
    sim.setup()                # once, with the sampled fluid: each force call advances contact springs
    setup_s = time.perf_counter() - t0
    if rank == 0:
        scheme = (f"cell porosity on {'x'.join(map(str, grid.shape))} grid cells"
                  + (f", mesh faces at z = {', '.join(f'{z:.6g}' for z in planes)} m" if planes else "")
                  if cells else f"kernel radius {case.kernel_radius:g} m")
        log(f"DEM-CFD two-way: {n_particles} particle(s), fluid {fluid.dofs} dofs (h = {case.numerics.cell_size:g} m), "
            f"{scheme}, dt = {dt:.4e} s ({n_steps} steps), "
            f"{substeps} DEM sub-steps of {dt_dem:.4e} s; solid volume on the mesh {volume:.6e} m^3")

    marks = sample_steps(n_steps, sample_every)
    sampled_steps = set(marks)
    checkpoints, every = Checkpoints(folder.path, comm, case, fresh=not restart), interval_steps(case, dt)
    clock = {"dem_s": 0.0, "coupling_s": 0.0, "fluid_s": 0.0}
    iterations, last_its, first, resume, t_resume = 0, 0, 1, None, None
    resid = (0.0, 0.0)                     # continuity residual (absolute, relative) of the last sample
    worst = {"continuity_residual": 0.0, "solid_volume_error": 0.0}
    solid = float(np.sum(ex.particles()["volume"]))
    if restart:
        meta, parts = checkpoints.resume(log)
        sim.restore_state(parts["dem"])
        fluid.restore_state(parts["fluid"])
        sampled.restore_state(parts["sampled"])
        loop = parts["loop"]
        iterations, last_its = int(loop["iterations"]), int(loop["last_its"])
        ex.imbalance, ex.floored_max = float(loop["imbalance"]), int(loop["floored_max"])
        worst = {key: float(loop[key]) for key in worst}
        clock = {key: float(loop[key]) for key in clock}
        first, resume, t_resume = meta["step"] + 1, parts["recorder"], meta["time"]
    recorder = SettlingRecorder(case, folder, rank, np.array(marks, dtype=float) * dt, resume=resume,
                                extra_columns=("fluid_krylov_iterations [-]", "continuity_residual [-]",
                                               "pressure_disturbance [Pa]"))
    g = case.effect("gravity").g if case.has("gravity") and not periodic_z else 0.0   # p's disturbance: p - p_h, or p~
    fields = FieldXDMF(folder.path, mesh, keep_until=t_resume) if case.output.xdmf else None
    progress = Progress(case.numerics.t_end, case.output.progress_interval, rank)

    def record():
        fluid_state = (last_its, resid[1], fluid.pressure_disturbance(case.fluid.density, g, case.domain.size[2]))
        recorder.sample(sim, fluid_state)
        if fields is not None:
            fluid.write(fields, sim.time)

    def checkpoint(k):
        loop = {"iterations": iterations, "last_its": last_its, "imbalance": ex.imbalance,
                "floored_max": ex.floored_max, **clock, **worst}
        checkpoints.save(k, sim.time, {"dem": sim.checkpoint_state(), "fluid": fluid.checkpoint_state(),
                                       "sampled": sampled.checkpoint_state(), "loop": loop,
                                       "recorder": recorder.checkpoint_state()})

    if not restart:
        record()
    for k in range(first, n_steps + 1):
        a = time.perf_counter()
        sim.step(substeps)
        b = time.perf_counter()
        deposited = ex.deposit()
        c = time.perf_counter()
        info = fluid.step(dt, residual=k in sampled_steps)
        d = time.perf_counter()
        ex.read_back(check=(k in sampled_steps))
        if solid > 0:
            worst["solid_volume_error"] = max(worst["solid_volume_error"], abs(deposited - solid) / solid)
        if k in sampled_steps:
            resid = fluid.last_residual
            worst["continuity_residual"] = max(worst["continuity_residual"], resid[1])
        e = time.perf_counter()
        clock["dem_s"] += b - a
        clock["coupling_s"] += (c - b) + (e - d)
        clock["fluid_s"] += d - c
        iterations += info.iterations
        last_its = info.iterations
        if k in sampled_steps:
            record()
        if every and k % every == 0 and k < n_steps:
            checkpoint(k)
        progress.update(sim.time, k, f"fluid iterations {info.iterations}")
    recorder.close()
    if fields is not None:
        fields.close()
    if ex.floored_max and rank == 0:
        log(f"WARNING: the porosity fell below two_way.porosity_floor = {case.effect('two_way').porosity_floor:g} "
            f"at up to {ex.floored_max} mesh node(s); it was raised to the floor there (solid volume not conserved)")
    wall = time.perf_counter() - t0
    diag = {
        "simulated": True,
        "method": "dem-cfd (two-way)",
        "particles": n_particles,
        "dt_fluid": dt,
        "dt_dem": dt_dem,
        "dem_substeps": substeps,
        "fluid_steps": n_steps,
        "fluid_dofs": fluid.dofs,
        "cell_size": case.numerics.cell_size,
        "porosity_scheme": case.numerics.porosity_scheme,
        "mean_pressure_gradient": None if fluid.mean_pressure_gradient is None else fluid.mean_pressure_gradient.tolist(),
        "kernel_radius": None if cells else case.kernel_radius,
        "pic_cells": list(grid.shape) if cells else None,
        "steps": sim.counters["steps"],
        "fluid_krylov_iterations": iterations,
        "momentum_exchange_imbalance": ex.imbalance,
        "porosity_floored_nodes": ex.floored_max,
        "solid_volume_on_mesh": volume,
        "solid_volume_error_max": worst["solid_volume_error"],
        "continuity_residual_max": worst["continuity_residual"],
        "checkpoints_written": checkpoints.written,
        "restarted_from_step": first - 1 if restart else None,
        "setup_s": setup_s,
        **clock,
        "wall_time": wall,
    }
    diag.update(recorder.terminal(log))
    report_seed_error(case, diag, rank, log)
    fluid.destroy()
    return diag
