r"""Particles <-> the fluid mesh: porosity, drag and pressure gradient, both ways, in parallel.

Particle -> mesh (seed eq 3 with a smooth kernel instead of a delta), on the P1 nodes i:

.. math:: 1 - \varepsilon_i = \sum_j V_j \frac{w_{ij}}{D_j}, \qquad
          \beta_i = \sum_j \gamma_j \frac{w_{ij}}{D_j}, \qquad
          m_i = \sum_j \gamma_j v_j \frac{w_{ij}}{D_j},

with :math:`D_j = \sum_i M_i w_{ij}` (fesed/coupling/kernel.py), so that
:math:`\int(1-\varepsilon_h)dx = \sum_j V_j`, :math:`\int\beta_h dx = \sum_j\gamma_j` and
:math:`\int m_h dx = \sum_j \gamma_j v_j` hold to round-off. The fluid gets
:math:`-(\beta_h u - m_h)` (fesed/fem/vans.py).

Mesh -> particle, with the same weights (the adjoint of the deposit):

.. math:: \bar u_j = \frac{1}{D_j}\sum_i w_{ij}\int\phi_i u_h\,dx, \qquad
          \overline{\nabla p}_j = \frac{1}{D_j}\sum_i w_{ij}\int\phi_i\nabla p_h\,dx, \qquad
          \bar\varepsilon_j = \frac{1}{D_j}\sum_i w_{ij} M_i\varepsilon_i .

Then :math:`\sum_j\gamma_j(\bar u_j - v_j) = \int(\beta_h u_h - m_h)dx` exactly: the drag on
the particles is minus the drag on the fluid; and :math:`\sum_j V_j\overline{\nabla p}_j =
\int(1-\varepsilon_h)\nabla p_h dx`, so the pressure force on particles and the fluid's
:math:`-\varepsilon\nabla p` (model A) add up to :math:`-\int\nabla p_h dx`.

Parallel: each rank passes its own particles (the DEM's); they are routed to the ranks whose
part of the mesh they reach, with a reach-wide halo (fesed/coupling/routing.py). A rank sums
over the nodes it owns; the per-particle sums (:math:`D_j` and the read-back) go back to the
particle's owner and are added there; nodal values are then sent to ghost copies. 1 and 2
ranks differ by summation order only, and no rank holds more than its share plus the halo.
"""

import numpy as np

from fesed.coupling import kernel
from fesed.coupling.routing import Router
from fesed.parallel import all_agree


class MeshCoupling:
    """The exchange between the particles and one :class:`fesed.fem.vans.VANSSolver`.

    Kernel scheme (``grid`` None, the fluid's coupling space P1): ``radius`` is the kernel's
    support radius [m]. Cell scheme (``grid`` a :class:`fesed.coupling.cells.CellGrid`, the
    coupling space DG0): particles are counted in the grid's cells. ``porosity_floor``: the
    smallest porosity the fluid is given (values below it are raised to it; :attr:`floored`
    counts them).
    """

    def __init__(self, fluid, box, periodic, radius=None, porosity_floor=0.05, grid=None):
        import ufl
        import dolfinx.fem.petsc  # noqa: F401

        from fesed.fem.compat import forms

        self.fluid, self.comm = fluid, fluid.comm
        self.box = np.asarray(box, float)
        self.periodic = np.asarray(periodic, dtype=np.bool_)
        self.floor = float(porosity_floor)
        self.radius = None if radius is None else float(radius)
        S = fluid.beta.function_space
        wanted = "P1" if grid is None else "DG0"
        if fluid.coupling_space != wanted or fluid.eps.function_space.ufl_element() != S.ufl_element():
            raise ValueError(f"the {'kernel' if grid is None else 'cell'} scheme needs the fluid's eps, beta "
                             f"and m in {wanted} (VANSSolver coupling_space = {wanted!r})")
        self.n_owned = S.dofmap.index_map.size_local
        if grid is None:
            nodes = np.ascontiguousarray(S.tabulate_dof_coordinates()[: self.n_owned])
            counts, start, order = kernel.node_search(nodes, self.box, self.radius)
            self._pairs = lambda x: kernel.kernel_pairs(nodes, counts, start, order, self.box, self.periodic,
                                                        self.radius, x)
            owned, reach = nodes, np.full(3, self.radius)
        else:
            from fesed.coupling.cells import CellWeights
            from fesed.fem.compat import cell_tetrahedra

            tets = cell_tetrahedra(S)
            self.cells = CellWeights(tets, grid)
            self._pairs = self.cells.pairs
            owned, reach = np.asarray(tets, float).reshape(-1, 3), grid.extent
        lo = owned.min(axis=0) if len(owned) else np.full(3, np.inf)
        hi = owned.max(axis=0) if len(owned) else np.full(3, -np.inf)
        self.router = Router(self.comm, lo, hi, reach, self.box, self.periodic)
        psi = ufl.TestFunction(fluid.particle_momentum.function_space)
        made = forms(self.comm, {"lumped": ufl.TestFunction(S) * ufl.dx, "velocity": ufl.inner(fluid.u, psi) * ufl.dx,
                                 "gradp": ufl.inner(ufl.grad(fluid.p), psi) * ufl.dx}
                     | {k: (fluid.beta * fluid.u[k] - fluid.particle_momentum[k]) * ufl.dx for k in range(3)})
        self.lumped = self.load_vector(made["lumped"]).reshape(-1, 1)
        self._velocity_form, self._gradp_form = made["velocity"], made["gradp"]
        self._exchange_forms = [made[k] for k in range(3)]
        self.pairs = None
        self.floored = 0

    def load_vector(self, form):
        """Owned entries of an assembled P1 load vector (ghost contributions added)."""
        from dolfinx import fem
        from petsc4py import PETSc

        vec = fem.petsc.assemble_vector(form)
        vec.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        out = vec.getArray(readonly=True).copy()
        vec.destroy()
        return out

    def locate(self, positions):
        """Route this rank's particle positions (n, 3) to the mesh ranks they reach, pair the
        records with the owned nodes (cells), and D_j of each own particle. Collective."""
        x = np.array(positions, dtype=float).reshape(-1, 3)
        # the DEM wraps periodic coordinates at its list rebuilds only; the images need them in the box
        x[:, self.periodic] = np.mod(x[:, self.periodic], self.box[self.periodic])
        pairs = self._pairs(self.router.route(x))
        norm = self.router.backward(kernel.particle_sums(*pairs, self.lumped))[:, 0]
        message = None
        if np.any(norm <= 0.0):
            j = int(np.argmin(norm))
            if self.radius is None:
                message = (f"particle at {x[j].tolist()} lies in a grid cell that overlaps no mesh cell "
                           "(is it outside the box?)")
            else:
                message = (f"particle at {x[j].tolist()} reaches no mesh node: the kernel radius "
                           f"{self.radius:g} m is too small for this mesh")
        if not all_agree(message is None, self.comm):      # every rank raises the same error
            raise ValueError(next(m for m in self.comm.allgather(message) if m is not None))
        self.pairs, self.inverse_norm = pairs, 1.0 / norm
        return self

    def deposit(self, charges):
        """Nodal values (owned nodes) of sum_j charges_j w_ij / D_j over every rank's particles;
        charges (n,) or (n, k) of this rank's located particles."""
        q = np.ascontiguousarray(charges, dtype=float)
        q2 = (q[:, None] if q.ndim == 1 else q) * self.inverse_norm[:, None]
        records = self.router.forward(q2)
        out = kernel.deposit(*self.pairs, np.ones(len(records)), records, self.n_owned)
        return out[:, 0] if q.ndim == 1 else out

    def average(self, nodal_integrals):
        """Per own particle, sum_i w_ij N_i / D_j over every rank's owned nodal integrals N_i."""
        n = np.ascontiguousarray(nodal_integrals, dtype=float)
        n2 = n[:, None] if n.ndim == 1 else n
        out = self.router.backward(kernel.particle_sums(*self.pairs, n2)) * self.inverse_norm[:, None]
        return out[:, 0] if n.ndim == 1 else out

    # -- particle -> mesh ------------------------------------------------------------------
    def project(self, volume, gamma=None, velocity=None, porosity=True):
        """Fill the fluid's eps (and beta, m when gamma is given; and the solid volume flux
        J = sum V_j v_j W_j when the fluid takes its porosity source as a flux) from the
        located particles.

        Returns the solid volume deposited before the floor [m^3] (global).
        """
        f = self.fluid
        n = self.n_owned
        volume = np.asarray(volume, float).reshape(-1)
        columns = [volume[:, None]]                         # one message for every deposited charge
        if f.solid_flux is not None:                        # the particles' volume flux J = sum V_j v_j W_j
            columns.append(volume[:, None] * np.asarray(velocity, float))
        if gamma is not None:
            g = np.asarray(gamma, float).reshape(-1, 1)
            columns += [g, g * np.asarray(velocity, float)]
        nodal = self.deposit(np.hstack(columns))
        solid = nodal[:, 0]
        deposited = float(self.comm.allreduce(float(np.dot(solid, self.lumped[:, 0]))))
        if porosity:
            eps = 1.0 - solid
            low = eps < self.floor
            self.floored = int(self.comm.allreduce(int(np.count_nonzero(low))))
            eps[low] = self.floor
            f.eps.x.array[:n] = eps
            f.eps.x.scatter_forward()
        c = 1
        if f.solid_flux is not None:
            f.solid_flux.x.array[: 3 * n] = nodal[:, c:c + 3].ravel()
            f.solid_flux.x.scatter_forward()
            c += 3
        if gamma is not None:
            f.beta.x.array[:n] = nodal[:, c]
            f.particle_momentum.x.array[: 3 * n] = nodal[:, c + 1:c + 4].ravel()
            f.beta.x.scatter_forward()
            f.particle_momentum.x.scatter_forward()
        return deposited

    # -- mesh -> particle ------------------------------------------------------------------
    def sample(self):
        """(u_bar (n, 3) [m/s], eps_bar (n,), grad_p_bar (n, 3) [Pa/m]) at this rank's located particles."""
        n = self.n_owned
        u_int = self.load_vector(self._velocity_form).reshape(n, 3)
        g_int = self.load_vector(self._gradp_form).reshape(n, 3)
        eps_int = self.fluid.eps.x.array[:n, None] * self.lumped
        both = self.average(np.hstack([u_int, g_int, eps_int]))
        return both[:, 0:3], both[:, 6], both[:, 3:6]

    # -- diagnostics -----------------------------------------------------------------------
    def fluid_exchange(self):
        """-integral of (beta u - m) over the mesh [N]: the drag the particles put on the fluid."""
        from dolfinx import fem

        return -np.array([self.comm.allreduce(fem.assemble_scalar(form)) for form in self._exchange_forms])
