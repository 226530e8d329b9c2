r"""Each particle's own disturbance of the fluid, solved apart (``numerics.self_disturbance``).

A drag law gives the force on a sphere in the fluid velocity that would be there without it.
The kernel coupling deposits a particle's force over the kernel's radius R and reads the
fluid back with the same kernel, so the velocity it reads contains the fluid that particle
has set moving itself: its slip, and so its drag, is too small (the main job settles 2.3 %
faster than eq 18 after 0.15 s; docs/stability.md). Point-particle methods model this
self-induced velocity (Horwitz & Mani, J. Comput. Phys. 318, 2016; Balachandar, Liu &
Lakhote, J. Comput. Phys. 376, 2019). Here it is solved.

With convection explicit or absent, the fluid step is linear in u for the porosity it is
given. Writing the exchange as a force, the step is

.. math:: A_0\,u = b + \sum_j f_j, \qquad
          f_j = \gamma_j W_j\,(v_j + u'_j - u)\quad\text{[N/m}^3\text{]},

with :math:`A_0` the operator without the exchange's :math:`\beta u` (fesed/fem/vans.py) and
b the rest (history, gravity, the porosity source). Particle j's disturbance :math:`u'` solves
:math:`A_0\,u'_j = f_j` with its own time history, no slip on the walls and
:math:`\nabla\cdot(\varepsilon u'_j) = 0`, so that :math:`u - \sum_j u'_j` is the fluid that no
particle's own force has moved. Particle j reads :math:`\bar u_j - \bar u'_j` (the background
and every other particle's disturbance, not its own) with the :math:`\bar u'_j` of the last
step, the one its fluid momentum source :math:`\gamma_j(v_j + \bar u'_j)` carried, so the drag on
the fluid stays minus the drag on the particles to round-off; it reads the latest step's
increment of its own disturbance, which the next step takes out. A single sphere in still
fluid then reads the undisturbed flow, zero: its drag is the law's on its own velocity. The
particle's own pressure disturbance is left in its pressure force: a symmetric kernel reads
the antisymmetric pressure of its own force as nearly zero (1e-4 of its buoyant weight in the
main job, docs/stability.md).

Cost: one more fluid solve per particle and step, on an operator assembled once a step (so
:data:`MAX_PARTICLES`), and one field history per particle.
"""

import dataclasses

import numpy as np

#: The most particles a run may subtract its own disturbance for (one fluid solve each a step).
MAX_PARTICLES = 64

#: The disturbance's Krylov tolerance. The fluid's own (ksp_rtol 1e-10, fesed/fem/vans.py) is
#: relative to a right-hand side that gravity dominates: its velocity part, the particle's
#: forcing, is solved to about 1e-5 of itself. The disturbance's right-hand side is that forcing
#: alone, so 1e-8 of it is still a thousand times closer (numerics.petsc overrides both).
OWN_PETSC = {"ksp_rtol": 1e-8}

#: A particle's history, from the disturbance solver's fields.
HISTORY = ("u", "u_n", "u_nn", "p", "_w")


class OwnDisturbance:
    """The own disturbance u'_j of every particle (the module docstring), for one
    :class:`fesed.fem.vans.VANSSolver` ``fluid`` and its :class:`fesed.coupling.mesh.MeshCoupling`.
    ``n_particles``: the global count (ids 0..n-1)."""

    def __init__(self, fluid, coupling, n_particles):
        import ufl
        from dolfinx import fem

        from fesed.fem.vans import VANSSolver

        if n_particles > MAX_PARTICLES:         # the count is the same on every rank
            raise ValueError(f"numerics.self_disturbance = 'subtract' solves the fluid once per particle: "
                             f"{n_particles} particles, allowed at most {MAX_PARTICLES}")
        self.fluid, self.coupling, self.n = fluid, coupling, int(n_particles)
        self.beta = fem.Function(fluid.beta.function_space)
        self.momentum = fem.Function(fluid.particle_momentum.function_space)
        exchange = self.momentum - self.beta * fluid.u
        source = exchange if fluid.terms.model == "A" else exchange / fluid.eps
        terms = dataclasses.replace(fluid.terms, convection="none", porosity_source=False, porosity_flux=False,
                                    exchange=False)
        self.solver = VANSSolver(fluid.mesh, fluid.facets, fluid.box, terms, source=source, solver=fluid.solver,
                                 petsc_options={**OWN_PETSC, **fluid.petsc_options}, options_prefix=fluid.prefix + "own_",
                                 coupling_space=fluid.coupling_space)
        psi = ufl.TestFunction(fluid.particle_momentum.function_space)
        self._velocity_form = fem.form(ufl.inner(self.solver.u, psi) * ufl.dx)
        self.history = {name: np.zeros((self.n, len(getattr(self.solver, name).x.array))) for name in HISTORY}
        self._columns = None                    # nodal gamma_j w_ij / D_j, one column per particle
        self._velocity = np.zeros((self.n, 3))  # v_j + u'_j at the deposit, by id
        self.largest = 0.0                      # max |u'_j| read so far [m/s]

    def deposit(self, ids, gamma, velocity):
        """After the coupling located this rank's particles: their ids, drag coefficients
        gamma [kg/s] and momentum velocities v + u' [m/s] (the same rows). Collective."""
        ids = np.asarray(ids, np.int64)
        charges = np.zeros((len(ids), self.n))
        charges[np.arange(len(ids)), ids] = gamma
        self._columns = self.coupling.deposit(charges).reshape(-1, self.n)
        velocity_by_id = np.zeros((self.n, 3))
        velocity_by_id[ids] = velocity
        self._velocity = self.fluid.comm.allreduce(velocity_by_id)   # each id is on one rank

    def step(self, dt, ids):
        """Advance every particle's disturbance over the fluid step just taken (call after the
        fluid's step, before its read-back) and return u'_j read at this rank's particles
        ``ids`` (the rows of the last deposit) [m/s]. Collective."""
        from mpi4py import MPI

        f, ds, n_owned = self.fluid, self.solver, self.coupling.n_owned
        ds.eps.x.array[:] = f.eps.x.array
        integrals = np.zeros((n_owned, 3 * self.n))
        for j in range(self.n):
            self.beta.x.array[:n_owned] = self._columns[:, j]
            self.momentum.x.array[: 3 * n_owned] = (self._columns[:, j, None] * self._velocity[j]).ravel()
            self.beta.x.scatter_forward()
            self.momentum.x.scatter_forward()
            for name in HISTORY:
                getattr(ds, name).x.array[:] = self.history[name][j]
            ds.keep_operator = j > 0                # one operator a step, for every particle
            if ds.terms.inertia:
                ds.steps = f.steps - 1              # the BDF order of the fluid's step just taken
                ds.step(dt)
            else:
                ds.solve()
            for name in HISTORY:
                self.history[name][j] = getattr(ds, name).x.array
            integrals[:, 3 * j:3 * j + 3] = self.coupling.load_vector(self._velocity_form).reshape(n_owned, 3)
        ds.keep_operator = False
        read = self.coupling.average(integrals).reshape(-1, self.n, 3)
        own = read[np.arange(len(ids)), np.asarray(ids, np.int64)]
        local = float(np.abs(own).max(initial=0.0))
        self.largest = max(self.largest, self.fluid.comm.allreduce(local, op=MPI.MAX))
        return own

    def checkpoint_state(self):
        """The per-particle field histories (this rank's dofs), and the dof coordinates."""
        return {**{f"history_{k}": v.copy() for k, v in self.history.items()},
                "dof_coordinates": self.solver._dof_fingerprint(), "largest": self.largest}

    def restore_state(self, data):
        if not np.array_equal(data["dof_coordinates"], self.solver._dof_fingerprint()):
            raise RuntimeError("the checkpoint's disturbance dofs are not this run's (another mesh or partition)")
        for name in HISTORY:
            self.history[name][:] = data[f"history_{name}"]
        self.largest = float(data["largest"])
        self.solver._pc["fresh"] = True

    def destroy(self):
        self.solver.destroy()
