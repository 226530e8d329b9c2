r"""The DEM-CFD exchange: particles -> mesh (porosity, drag sources) and mesh -> particles.

After the DEM has moved, the particles at the new time are smoothed onto the mesh
(fesed/coupling/mesh.py): porosity, :math:`\beta = \sum\gamma_j W_j` and
:math:`m = \sum\gamma_j v_j W_j`, with :math:`\gamma_j` from the drag law at the particle's slip
and porosity; after the fluid step the new fluid is read back at the particles with the same
weights, so the particle drag :math:`\sum_j\gamma_j(\bar u_j - v_j)` is exactly minus the drag
on the fluid. With the ``pressure_gradient`` effect the particles also feel :math:`-V\nabla p`
of the solved fluid (plus the periodic column's mean gradient).
"""

import numpy as np

from fesed.coupling.mesh import MeshCoupling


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


class Exchange:
    """The exchange between one DEM and one VANS fluid (the module docstring)."""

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
        self.disturbance = None               # each particle's own disturbance (fesed/coupling/disturbance.py)
        self._own_new = None                  # its newest value, between the fluid's step and the read-back
        if case.numerics.self_disturbance == "subtract":
            from fesed.coupling.disturbance import OwnDisturbance

            self.disturbance = OwnDisturbance(fluid, self.coupling, int(fluid.comm.allreduce(sim.state.n_real)))

    def own(self):
        """This rank's real particles (x, v, volume, radius): views of the DEM state."""
        s = self.sim.state
        n = s.n_real
        return s.x[:n], s.v[:n], s.volume[:n], s.radius[:n]

    def deposit(self, first=False):
        """Particles -> mesh at their current positions (each rank its own particles, routed to
        the mesh ranks they reach). Returns the deposited volume (global)."""
        x, v, volume, radius = self.own()
        u, eps, _ = self.sampled.sample(self.sim.state)
        gamma = self.drag.coefficient(np.linalg.norm(v - u, axis=1), eps, 2.0 * radius)
        self.coupling.locate(x)
        self._last = (gamma, v.copy(), volume.copy())
        moving = v
        if self.disturbance is not None:            # the fluid is pushed by the drag the particle feels
            s = self.sim.state
            moving = v + s.fluid_own[: s.n_real]
            self.disturbance.deposit(s.pid[: s.n_real], gamma, moving)
        deposited = self.coupling.project(volume, gamma, moving)
        self.floored_max = max(self.floored_max, self.coupling.floored)
        if first:
            self.fluid.start_porosity()
        return deposited

    def _total(self, local):
        """Sum over every rank of a per-rank (3,) sum."""
        return np.asarray(self.fluid.comm.allreduce(np.asarray(local, float)))

    def fluid_particle_force(self):
        """[N] the fluid's whole force on all particles after the last read-back: the drag
        sum gamma (u - v) and the pressure force sum -V grad p (whether or not the particles
        are moved by it). In a steady flow-through column it is the pressure drop times the
        area, less the fluid's own friction. Collective."""
        (gamma, v, volume), (u, gradp) = self._last, self._read
        return self._total(np.sum(gamma[:, None] * (u - v) - volume[:, None] * gradp, axis=0))

    def advance_own(self, dt):
        """After the fluid's step: each particle's own disturbance over it (nothing without
        ``numerics.self_disturbance``); :meth:`read_back` hands it to the particles. Collective."""
        if self.disturbance is not None:
            s = self.sim.state
            self._own_new = self.disturbance.step(dt, s.pid[: s.n_real])

    def read_back(self, check=False):
        """Mesh -> particles (this rank's): the fluid less each particle's own disturbance where
        it is solved, the one its deposit carried (so the drag on the fluid is exactly minus the
        drag on the particles; the step's own increment of u' is read, and taken out a step
        later), which then becomes the newest. ``check``: record the drag balance (costs 3
        assemblies)."""
        u, eps, gradp = self.coupling.sample()
        if self.disturbance is not None:
            s = self.sim.state
            u = u - s.fluid_own[: s.n_real]
            if self._own_new is not None:
                s.fluid_own[: s.n_real] = self._own_new
                self._own_new = None
        gamma, v, volume = self._last
        if self.fluid.mean_pressure_gradient is not None:
            gradp = gradp + self.fluid.mean_pressure_gradient
        force = -volume[:, None] * gradp if self.pressure else None
        self.sampled.update(self.sim.state, u, eps, force, v if self.sampled.implicit else None)
        self._read = (u, gradp)
        if check:
            on_particles = self._total(np.sum(gamma[:, None] * (u - v), axis=0))
            on_fluid = self.coupling.fluid_exchange()
            scale = max(np.abs(on_particles).max(), 1e-300)
            self.imbalance = max(self.imbalance, float(np.abs(on_particles + on_fluid).max() / scale))
        return u, eps, gradp
