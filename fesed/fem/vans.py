r"""Volume-averaged Navier-Stokes in the periodic column: Taylor-Hood P2-P1, one solver object.

Model A (seed eq 2, "set I" of Zhou et al., J. Fluid Mech. 661, 2010), non-conservative form
(the conservative left side minus u times continuity):

.. math:: \rho\varepsilon\Big(\frac{\partial u}{\partial t} + (a\cdot\nabla)u\Big)
          = -\varepsilon\nabla p + \nabla\cdot(\varepsilon\mu\nabla u) + f - (\beta u - m),
          \qquad
          \nabla\cdot(\varepsilon u) = -\frac{\partial\varepsilon}{\partial t} + g.

The exchange with the particles is implicit in u: beta [kg/(m^3 s)] and the particle
momentum-exchange density :math:`m = \beta u_p` [N/m^3] are P1 fields. m is a field of its own
(not beta times a u_p field) because the particle coupling deposits it directly: then
:math:`\int m\,dx = \sum_j \gamma_j v_j` holds exactly and the momentum exchange balances
(fesed/coupling/mesh.py). :meth:`VANSSolver.set_particle_velocity` fills m from a u_p.

Model B ("set II"): the pressure gradient acts on the mixture, :math:`-\nabla p`, and the
exchange becomes :math:`-(\beta u - m)/\varepsilon`; the rest is as model A.

Units: u [m/s], p [Pa], rho [kg/m^3], mu [Pa s], beta [kg/(m^3 s)], f [N/m^3], g [1/s].
With ``gravity`` given, f contains :math:`\varepsilon\rho g` written inside the form, which
keeps the discrete hydrostatic balance exact (docs/platform.md); ``source`` adds any UFL
vector (a manufactured forcing).

Time: BDF1 or BDF2 (started by one BDF1 step) for both :math:`\partial u/\partial t` and
:math:`\partial\varepsilon/\partial t`. Convection, when called for, is semi-implicit: Oseen
with the advecting velocity a extrapolated from the last steps (:math:`2u^n - u^{n-1}` for
BDF2), optionally followed by Picard iterations (a = the latest iterate) until the update is
below ``picard_tol``. The continuity source is made mean-free before it enters: the column is
closed, so :math:`\int\partial\varepsilon/\partial t\,dx` must vanish for the system to be
solvable, and kernel smoothing does not make it vanish exactly.

Every term is in the form only when :class:`FluidTerms` calls for it, so a scene without
fluid inertia is solved as (Brinkman-)Stokes and a scene without particles as plain Stokes.

Boundaries: at z = 0 and z = Lz each no-slip (the seed's bottom) or free-slip (w = 0, natural tangential
traction); periodic in x and y through :mod:`fesed.fem.periodic`. A column periodic in z too
(``terms.periodic[2]``, inertia required: without walls the mass term is what fixes the
velocity) has no walls, and nothing there carries the weight: the caller gives the mean
pressure gradient G [Pa/m] that does (``mean_pressure_gradient``: p = p~ + G.x with p~
periodic, so the fluid feels -eps G in model A and -G in model B). The pressure null space of
the closed column (1 on the non-slave pressure dofs of the constrained system) is attached to
the matrix and removed from the right-hand side; MUMPS is told to expect it (ICNTL(24)).

The constraint, forms, matrix, vectors, null space and KSP are built once; a step updates
coefficient Functions and ``fem.Constant`` values and re-assembles into the same objects.
"""

import dataclasses
import math
import time

import numpy as np

from fesed.fem.assembly import PatternAssembler
from fesed.fem.compat import cell_dofs, forms, petsc_vector, scalar_space, taylor_hood_space, vector_space
from fesed.fem.mesh import FACETS
from fesed.fem.periodic import periodic_constraint

MODELS = ("A", "B")
CONVECTION = ("none", "oseen", "picard", "explicit")
WALLS = ("no-slip", "free-slip")
#: What z = 0 and z = Lz may be: a wall, or an inlet (bottom) and an outlet (top).
BOTTOMS, TOPS = WALLS + ("inlet",), WALLS + ("outlet",)
SOLVERS = ("iterative", "mumps")

#: FGMRES + full Schur fieldsplit (selfp) + one BoomerAMG V-cycle per block (docs/platform.md).
#: ksp_atol 0: SI residuals are ~1e-9, so an absolute tolerance would stop at once. rtol 1e-10:
#: the discrete continuity residual (relative to the largest velocity's flux through a cell face)
#: is what binds, not the coupling: the test is relative to |b|, which momentum dominates. On a
#: 10 tau_p step it was 1.9e-4 / 1.6e-5 / 9.6e-7 at rtol 1e-8 / 1e-9 / 1e-10 with one SSOR
#: sweep on the velocity block, and 6.2e-5 / 3.2e-6 at 1e-9 / 1e-10 with two, while the
#: terminal velocity moved by 1e-7 (tests that compare solvers to 1e-7 ask for 1e-12). The
#: Krylov solve starts from the last solution (the test stays relative to the right-hand side,
#: so a step converges to the same accuracy in fewer iterations: 27 -> 16 at 135k dofs).
#: BoomerAMG's 3-D settings (HMIS, ext+i, P_max 4, one aggressive level) on the pressure block
#: and on the velocity block of a steady solve (a time step uses :data:`TIME_STEP_VELOCITY_PC`
#: there): hypre's defaults (Falgout, classical interpolation, threshold 0.25) gave the pressure
#: block of a 135k-dof step 20 ms a V-cycle and the whole solve 1.15 s, against 0.75 s with these.
#: ``pc_use_amat false`` on the pressure block: its multigrid smooths with the assembled Sp, not
#: with the Schur complement S itself (the fieldsplit hands the block (S, Sp); with S each
#: smoothing step applied the velocity block's inverse again: 6 SOR sweeps per outer iteration
#: instead of 2, the solve 2.4x slower on the main job).
ITERATIVE = {
    "ksp_type": "fgmres", "ksp_rtol": 1e-10, "ksp_atol": 0.0, "ksp_max_it": 500,
    "ksp_gmres_restart": 200,
    "pc_type": "fieldsplit", "pc_fieldsplit_type": "schur", "pc_fieldsplit_schur_fact_type": "full",
    "pc_fieldsplit_schur_precondition": "selfp",
    "fieldsplit_u_ksp_type": "preonly", "fieldsplit_u_pc_type": "hypre",
    "fieldsplit_u_pc_hypre_type": "boomeramg",
    "fieldsplit_u_pc_hypre_boomeramg_coarsen_type": "HMIS",
    "fieldsplit_u_pc_hypre_boomeramg_interp_type": "ext+i",
    "fieldsplit_u_pc_hypre_boomeramg_P_max": 4,
    "fieldsplit_u_pc_hypre_boomeramg_agg_nl": 1,
    "fieldsplit_u_pc_hypre_boomeramg_strong_threshold": 0.5,
    "fieldsplit_p_ksp_type": "preonly", "fieldsplit_p_pc_type": "hypre",
    "fieldsplit_p_pc_hypre_type": "boomeramg",
    "fieldsplit_p_pc_hypre_boomeramg_coarsen_type": "HMIS",
    "fieldsplit_p_pc_hypre_boomeramg_interp_type": "ext+i",
    "fieldsplit_p_pc_hypre_boomeramg_P_max": 4,
    "fieldsplit_p_pc_hypre_boomeramg_agg_nl": 1,
    "fieldsplit_p_pc_hypre_boomeramg_strong_threshold": 0.5,
    "fieldsplit_p_pc_use_amat": "false",
}

#: Velocity block of a time step: two SSOR sweeps (PETSc "sor", block Jacobi across ranks). With
#: the mass term rho eps c0/dt on the diagonal a sweep costs far less than a BoomerAMG
#: V-cycle: at 135k dofs (1 core) 19 iterations and 2.4 s of solve against 24 and 3.9 s. A
#: second sweep makes the block nearly rank-independent: at 135k dofs and rtol 1e-9 one sweep
#: took 19 iterations on 1 rank and 22 on 2, two sweeps 13 and 14 (three: 11 and 12), and the
#: solve 0.36 / 0.22 s against 0.34 / 0.18 s.
#: (Point Jacobi was cheaper still, 1.7 s, but broke down with strong Oseen convection:
#: hypre then failed on the pressure block of one rank.) The upper factorization skips the
#: full one's second velocity sweep: the main job took 23.4 s instead of 27.4 s (2 ranks, 40 against
#: 34 iterations a step, continuity residual 5.9e-5 against 4.1e-5, terminal velocity 1e-8 apart).
TIME_STEP_VELOCITY_PC = {"fieldsplit_u_pc_type": "sor", "fieldsplit_u_pc_sor_its": 2,
                         "pc_fieldsplit_schur_fact_type": "upper"}

#: When the iterative solver's preconditioner is set up again (PCSetUp: the fieldsplit's
#: sub-matrices, the selfp product and both blocks' set-up, 0.18 s of a 0.5 s solve at 135k dofs
#: on 1 core). Otherwise a solve keeps the last one (the operator itself is always the current
#: one, so the solution still meets ksp_rtol): after ``age`` solves, when a solve took more than
#: ``growth`` times the iterations of the one that set it up, when dt or the BDF order changed,
#: after a checkpoint or a restart (so a resumed run repeats the uninterrupted one), and once
#: more if a solve with the kept one did not converge within ``limit`` times the set-up solve's
#: iterations + 5 (a kept block preconditioner after a 1000-fold jump of the drag took 437
#: iterations where a fresh one took 20).
PC_REUSE = {"age": 10, "growth": 1.25, "limit": 2.0}

#: Which field pairs of the operator have entries (fields 0-2: the velocity components, 3: the
#: pressure): every pair but two different velocity components (see _component_pattern).
COMPONENTS_KEPT = np.array([[i == j or 3 in (i, j) for j in range(4)] for i in range(4)])

#: The spaces of eps, beta and m: (family, degree).
COUPLING_SPACES = {"P1": ("Lagrange", 1), "DG0": ("DG", 0)}

#: BDF coefficients (c0, c1, c2): du/dt ~ (c0 u^{n+1} + c1 u^n + c2 u^{n-1}) / dt.
BDF = {1: (1.0, -1.0, 0.0), 2: (1.5, -2.0, 0.5)}


def ufl_restrict_cells(form, tags, marker=1):
    """``form`` with its cell integrals restricted to the cells of ``tags`` marked ``marker``
    (facet integrals as they are)."""
    import ufl

    return ufl.Form([i.reconstruct(subdomain_id=marker, subdomain_data=tags) if i.integral_type() == "cell" else i
                     for i in form.integrals()])


@dataclasses.dataclass(frozen=True, kw_only=True)
class FluidTerms:
    r"""Which terms the fluid equations hold, and their constants (frozen: one per solver).

    density [kg/m^3] and viscosity [Pa s] of the fluid; ``inertia`` adds the BDF time
    derivative (False: steady); ``convection`` "none", "oseen", "picard" (needs inertia
    or, steady, "picard") or "explicit" (the extrapolated velocity's convection on the right-hand
    side, :math:`-\rho\varepsilon(\nabla u^*)u^*\cdot v`: the operator is then affine in eps and
    beta alone, and is assembled only where they differ from 1 and 0,
    :meth:`VANSSolver._assemble_operator`); ``porosity`` makes eps a field (else eps = 1 and
    the porosity terms are not in the form); ``porosity_source`` adds -d(eps)/dt to continuity (needs
    porosity; without inertia :meth:`VANSSolver.step` is then a quasi-steady Stokes solve
    with that source); ``porosity_flux`` writes that source as the divergence of the
    particles' volume flux at the new time, :math:`\partial_t\varepsilon = \nabla\cdot J`,
    :math:`J = \sum_j V_j v_j W_j` [m/s], a field the caller fills (:attr:`VANSSolver.solid_flux`),
    tested by parts: a cell-volume porosity is constant while a block moves inside its cells,
    so its own time derivative would miss the fluid the block displaces; ``exchange`` adds beta u - m; ``bottom`` and ``top``:
    "no-slip" (u = 0) or "free-slip" (w = 0, no tangential traction); or, together, ``bottom``
    "inlet" (u = (0, 0, U/eps_in), :meth:`VANSSolver.set_inlet`) and ``top`` "outlet" (zero
    traction: the natural condition of the form, which fixes the pressure level there).
    """

    density: float
    viscosity: float
    model: str = "A"
    inertia: bool = False
    bdf_order: int = 2
    convection: str = "none"
    picard_iterations: int = 20
    picard_tol: float = 1e-8
    porosity: bool = False
    porosity_source: bool = False
    porosity_flux: bool = False
    exchange: bool = False
    top: str = "no-slip"
    bottom: str = "no-slip"
    periodic: tuple = (True, True, False)

    def __post_init__(self):
        def bad(key, value, allowed):
            raise ValueError(f"FluidTerms.{key} = {value!r} is not allowed; allowed: {allowed}")

        if not self.density > 0:
            bad("density", self.density, "> 0 kg/m^3")
        if not self.viscosity > 0:
            bad("viscosity", self.viscosity, "> 0 Pa s")
        if self.model not in MODELS:
            bad("model", self.model, MODELS)
        if self.bdf_order not in BDF:
            bad("bdf_order", self.bdf_order, tuple(BDF))
        if self.convection not in CONVECTION:
            bad("convection", self.convection, CONVECTION)
        if self.convection in ("oseen", "explicit") and not self.inertia:
            bad("convection", self.convection, "'picard' or 'none' for a steady problem (inertia = False)")
        if self.porosity_source and not self.porosity:
            bad("porosity_source", self.porosity_source, "True only with porosity = True")
        if self.porosity_flux and not self.porosity_source:
            bad("porosity_flux", self.porosity_flux, "True only with porosity_source = True")
        if self.top not in TOPS:
            bad("top", self.top, TOPS)
        if self.bottom not in BOTTOMS:
            bad("bottom", self.bottom, BOTTOMS)
        if (self.bottom == "inlet") != (self.top == "outlet"):
            bad("top" if self.bottom == "inlet" else "bottom", self.top if self.bottom == "inlet" else self.bottom,
                "an inlet at the bottom comes with an outlet at the top, and only so")
        if self.open and self.periodic[2]:
            bad("periodic", self.periodic, "z not periodic with an inlet and an outlet")
        if self.periodic[2] and not (self.inertia or self.exchange):
            bad("periodic", self.periodic, "periodic z only with inertia = True (the mass term fixes the velocity) "
                "or exchange = True (a bed's drag does)")
        if not self.picard_iterations >= 1:
            bad("picard_iterations", self.picard_iterations, ">= 1")

    @property
    def open(self):
        """Fluid flows in at the bottom and out at the top."""
        return self.bottom == "inlet"


@dataclasses.dataclass(frozen=True)
class StepInfo:
    """What one solve cost: Krylov iterations (summed over Picard sweeps), Picard sweeps,
    assembly and solve wall time [s], and how many times the preconditioner was set up
    (:data:`PC_REUSE`; 0 where the last one was kept)."""

    iterations: int
    picard: int
    assemble_s: float
    solve_s: float
    setups: int = 0


def _mpi_land():
    from mpi4py import MPI

    return MPI.LAND


class VANSSolver:
    """Volume-averaged NS on one column mesh; see the module docstring for the equations.

    Fields the caller fills, in ``coupling_space`` ("P1", or "DG0": one value per cell, the
    cell-volume porosity scheme of fesed/coupling/cells.py): :attr:`eps` (porosity, 1 by
    default), :attr:`beta` [kg/(m^3 s)], :attr:`particle_momentum` [N/m^3] (a vector field,
    beta u_p; or :meth:`set_particle_velocity`). With a discontinuous eps the divergence terms
    are taken by parts, -int q div(eps u) dx = int eps u . grad q dx (u.n = 0 on the walls,
    periodic sides cancel): the same discrete equations for a continuous eps, and the right
    ones across eps's jumps, which UFL's cell-wise div would drop. Results: :attr:`u` (P2),
    :attr:`p` (P1), after :meth:`solve` or :meth:`step`.
    ``gravity`` [m/s^2] (3 numbers) adds eps rho g; ``source`` a UFL vector [N/m^3];
    ``mass_source`` a UFL scalar g [1/s] in continuity. UFL inputs may hold ``fem.Constant``
    values the caller updates between steps (the forms are compiled once); ``source_degree``
    caps the quadrature degree of those two (UFL's estimate for a trigonometric manufactured
    forcing is ~20, hundreds of points per cell). :attr:`keep_operator` True makes the next
    solves reuse the assembled operator (a caller that solves one operator for several
    right-hand sides, fesed/coupling/disturbance.py).
    """

    def __init__(self, mesh, facets, box, terms, gravity=None, source=None, mass_source=None,
                 solver="iterative", petsc_options=None, options_prefix="fesed_fluid_", coupling_space="P1",
                 source_degree=None, mean_pressure_gradient=None):
        import ufl
        from dolfinx import fem
        import dolfinx.fem.petsc  # noqa: F401  (registers fem.petsc)
        import dolfinx_mpc
        from petsc4py import PETSc

        if solver not in SOLVERS:                   # on every rank, before any collective
            raise ValueError(f"solver = {solver!r} is not allowed; allowed: {SOLVERS}")
        self.terms, self.box, self.mesh, self.facets = terms, tuple(box), mesh, facets
        self.comm = comm = mesh.comm
        self.petsc_options = dict(petsc_options or {})
        self.keep_operator = False      # True: the next solves reuse the assembled operator
        W = self.W = taylor_hood_space(mesh)
        V, v_map = W.sub(0).collapse()
        Q, q_map = W.sub(1).collapse()
        self._v_map, self._q_map = np.asarray(v_map), np.asarray(q_map)
        self.V, self.Q = V, Q
        self.bcs = self._wall_conditions(facets)
        self.mpc = periodic_constraint(W, box, terms.periodic, self.bcs)

        if coupling_space not in COUPLING_SPACES:
            raise ValueError(f"coupling_space = {coupling_space!r} is not allowed; allowed: {tuple(COUPLING_SPACES)}")
        family, degree = COUPLING_SPACES[coupling_space]
        self.coupling_space = coupling_space
        S = scalar_space(mesh, degree, family)
        self.eps, self.eps_n, self.eps_nn = (fem.Function(S, name="porosity") for _ in range(3))
        for e in (self.eps, self.eps_n, self.eps_nn):
            e.x.array[:] = 1.0
        self.beta = fem.Function(scalar_space(mesh, degree, family), name="beta")
        self.particle_momentum = fem.Function(vector_space(mesh, degree, family), name="particle_momentum")
        self.solid_flux = fem.Function(vector_space(mesh, degree, family), name="solid_flux") \
            if terms.porosity_flux else None
        same = np.array_equal(self.beta.function_space.tabulate_dof_coordinates(),
                              self.particle_momentum.function_space.tabulate_dof_coordinates())
        if not comm.allreduce(same, op=_mpi_land()):     # m = beta u_p node by node needs one numbering
            raise RuntimeError("scalar and vector P1 spaces number their dofs differently")
        self.u, self.u_n, self.u_nn, self._u_adv = (fem.Function(V, name="velocity") for _ in range(4))
        self.p = fem.Function(Q, name="pressure")
        self.t, self.steps = 0.0, 0

        c = self._c = [fem.Constant(mesh, PETSc.ScalarType(v)) for v in BDF[1]]
        self._inv_dt = fem.Constant(mesh, PETSc.ScalarType(0.0))
        self._source_mean = fem.Constant(mesh, PETSc.ScalarType(0.0))
        rho = fem.Constant(mesh, PETSc.ScalarType(terms.density))
        mu = fem.Constant(mesh, PETSc.ScalarType(terms.viscosity))

        u, p = ufl.TrialFunctions(W)
        v, q = ufl.TestFunctions(W)
        eps = self.eps if terms.porosity else 1.0
        jumps = terms.porosity and coupling_space == "DG0"

        ends = ()
        if terms.open:                  # the inlet and outlet facets: by-parts terms live there
            ds = ufl.Measure("ds", domain=mesh, subdomain_data=facets)
            ends = (ds(FACETS["bottom"]), ds(FACETS["top"]))
        normal = ufl.FacetNormal(mesh)

        def minus_div(w, r, through=ends):   # -int r div(eps w) dx (by parts when eps jumps)
            if not jumps:
                return -r * ufl.div(eps * w) * ufl.dx
            form = eps * ufl.inner(w, ufl.grad(r)) * ufl.dx
            for d in through:                # the flux through an open end
                form -= r * eps * ufl.inner(w, normal) * d
            return form

        a = eps * mu * ufl.inner(ufl.grad(u), ufl.grad(v)) * ufl.dx + minus_div(u, q)
        a += minus_div(v, p, ends[1:]) if terms.model == "A" else -p * ufl.div(v) * ufl.dx
        rhs = []
        if terms.inertia:
            a += rho * eps * self._inv_dt * c[0] * ufl.inner(u, v) * ufl.dx
            history = c[1] * self.u_n + c[2] * self.u_nn
            rhs.append(-rho * eps * self._inv_dt * ufl.inner(history, v) * ufl.dx)
        if terms.convection in ("oseen", "picard"):
            a += rho * eps * ufl.inner(ufl.dot(ufl.grad(u), self._u_adv), v) * ufl.dx
        elif terms.convection == "explicit":
            rhs.append(-rho * eps * ufl.inner(ufl.dot(ufl.grad(self._u_adv), self._u_adv), v) * ufl.dx)
        if terms.exchange:
            scale = 1.0 if terms.model == "A" else 1.0 / eps
            a += scale * self.beta * ufl.inner(u, v) * ufl.dx
            rhs.append(scale * ufl.inner(self.particle_momentum, v) * ufl.dx)
        if gravity is not None:
            g = fem.Constant(mesh, np.asarray(gravity, dtype=PETSc.ScalarType))
            rhs.append(eps * rho * ufl.inner(g, v) * ufl.dx)
        self.mean_pressure_gradient = None if mean_pressure_gradient is None else np.asarray(mean_pressure_gradient, float)
        self._G, self._flux_target, self._flux_forms = None, None, None
        self._plain = None                  # the operator without Dirichlet rows (end_friction)
        if mean_pressure_gradient is not None:
            G = self._G = fem.Constant(mesh, np.asarray(mean_pressure_gradient, dtype=PETSc.ScalarType))
            rhs.append(-(eps if terms.model == "A" else 1.0) * ufl.inner(G, v) * ufl.dx)
        dxs = ufl.dx if source_degree is None else ufl.dx(degree=source_degree)
        if source is not None:
            rhs.append(ufl.inner(source, v) * dxs)
        continuity = 0                      # -div(eps u) = d(eps)/dt - g, tested with q
        if terms.porosity_source and not terms.porosity_flux:
            continuity = self._inv_dt * (c[0] * self.eps + c[1] * self.eps_n + c[2] * self.eps_nn)
        if mass_source is not None:
            continuity = continuity - mass_source
        pending = {}                        # UFL forms, compiled together below
        if not isinstance(continuity, int):          # closed: the source's mean must vanish
            volume = comm.allreduce(fem.assemble_scalar(fem.form(1.0 * ufl.dx(domain=mesh))))
            pending["continuity"] = None if terms.open else continuity / volume * dxs
            rhs.append(q * (continuity - self._source_mean) * dxs)
        # int q d(eps)/dt = int q div J = -int J . grad q (J.n = 0 on walls)
        if terms.porosity_flux:
            flux = -ufl.inner(self.solid_flux, ufl.grad(q)) * ufl.dx
            rhs.append(flux)
            pending["flux_source"] = flux
        if not rhs:
            rhs.append(ufl.inner(fem.Constant(mesh, np.zeros(3, dtype=PETSc.ScalarType)), v) * ufl.dx)
        L = sum(rhs[1:], rhs[0])
        # the discrete continuity residual of a solution: int q (div(eps u) + d(eps)/dt - g - mean)
        pending["divergence"] = -minus_div(self.u, q)
        pending["mass_source"] = None if isinstance(continuity, int) else q * (continuity - self._source_mean) * dxs
        if terms.open:
            pending["inlet_porosity"] = eps * ends[0] if terms.porosity else None
            pending["end_inlet"], pending["end_outlet"] = self.p * ends[0], self.p * ends[1]
        self.forms = {"a": a, "L": L}                       # the UFL, to see which terms are in
        pending["a"], pending["L"] = a, L
        base = None
        if terms.convection in ("none", "explicit") and (terms.porosity or terms.exchange):
            one, zero = (fem.Constant(mesh, PETSc.ScalarType(v)) for v in (1.0, 0.0))
            fields = {self.eps: one} if terms.porosity else {}
            fields[self.beta] = zero
            pending["base"] = base = ufl.replace(a, fields)
        made = forms(comm, pending)                         # compiled side by side on the ranks
        self._a, self._L, self._divergence = made["a"], made["L"], made["divergence"]
        self._continuity, self._flux_source = made.get("continuity"), made.get("flux_source")
        self._mass_source = made["mass_source"]
        if terms.open:
            self._inlet_porosity = made["inlet_porosity"]
            self._end_pressures = (made["end_inlet"], made["end_outlet"])
        self._increment = None
        if base is not None:
            self._increment = {"base_form": made["base"], "delta_ufl": a - base, "key": None, "cells": None}

        full = dolfinx_mpc.assemble_matrix(self._a, self.mpc, bcs=self.bcs)
        self._diagval = 1.0
        if self.inlet is not None:          # Dirichlet rows on the scale of the others (see _row_scale)
            self._diagval = self._row_scale(full)
            dolfinx_mpc.assemble_matrix(self._a, self.mpc, bcs=self.bcs, diagval=self._diagval, A=full)
        # the operator's own assembler (fem/assembly.py) where it applies; dolfinx_mpc's otherwise
        labels = self._field_labels()
        self._fast = PatternAssembler.build(self._a, self.mpc, self.bcs, full, labels, COMPONENTS_KEPT)
        self.A = self._component_pattern(full, labels)
        self.b = dolfinx_mpc.assemble_vector(self._L, self.mpc)
        self._w = fem.Function(self.mpc.function_space)
        mode = fem.Function(self.mpc.function_space)
        mode.x.array[self._q_map] = 1.0
        mode.x.array[self.mpc.slaves] = 0.0
        mode.x.scatter_forward()
        self._mode = petsc_vector(mode).copy()
        self._mode.normalize()
        self.nullspace = None if terms.open else PETSc.NullSpace().create(vectors=[self._mode], comm=comm)
        if self.nullspace is not None:
            self.A.setNullSpace(self.nullspace)
        self.ksp = self._make_ksp(solver, options_prefix, petsc_options or {})
        # see PC_REUSE; max_it: the KSP's own limit (ITERATIVE, or the caller's), which a kept one lowers
        self._pc = dict(key=None, age=0, iterations=0, last=0, fresh=True, max_it=self.ksp.getTolerances()[3])
        self.dofs = W.dofmap.index_map.size_global * W.dofmap.index_map_bs

    # ------------------------------------------------------------------ set-up helpers
    def _field_labels(self):
        """Per local dof of the constrained space (owned and ghost): 0, 1, 2 for the velocity
        components, 3 for the pressure (ghosts from their owners)."""
        from dolfinx import fem

        W = self.W
        labels = fem.Function(self.mpc.function_space)
        for k in range(3):
            labels.x.array[np.asarray(W.sub(0).sub(k).collapse()[1])] = k
        labels.x.array[self._q_map] = 3
        labels.x.scatter_forward()
        return np.rint(labels.x.array).astype(np.int64)

    def _component_pattern(self, A, labels=None):
        r"""The operator ``A`` (assembled once) without the couplings between different
        velocity components, which no term of the equations has (viscous
        :math:`\varepsilon\mu\nabla u:\nabla v`, mass, convection :math:`(\nabla u)\,u_{adv}\cdot v`
        and drag act on each component alone): dolfinx's cell-wise sparsity couples every pair of
        dofs of a cell, so two thirds of the velocity block's entries are structural zeros
        that every assembly inserts and every smoother sweep and product reads. The copy keeps
        A's local-to-global map and ignores later insertions outside its pattern (PETSc
        MAT_NEW_NONZERO_LOCATIONS). Refuses (RuntimeError) if a dropped entry is not zero.
        ``labels``: :meth:`_field_labels`, if the caller has them. Collective."""
        from mpi4py import MPI
        from petsc4py import PETSc

        imap = self.mpc.function_space.dofmap.index_map
        labels = self._field_labels() if labels is None else labels
        n_local = imap.size_local + imap.num_ghosts
        glob = np.asarray(imap.local_to_global(np.arange(n_local, dtype=np.int32)), dtype=np.int64)
        order = np.argsort(glob)
        indptr, cols, vals = A.getValuesCSR()
        pos = np.searchsorted(glob[order], cols)
        col_label = labels[order[np.minimum(pos, n_local - 1)]]
        known = glob[order[np.minimum(pos, n_local - 1)]] == cols
        rows = np.repeat(np.arange(len(indptr) - 1), np.diff(indptr))
        row_label = labels[rows]
        rstart = A.getOwnershipRange()[0]
        keep = ~known | COMPONENTS_KEPT[row_label, col_label] | (cols == rows + rstart)
        dropped = self.comm.allreduce(float(np.abs(vals[~keep]).max(initial=0.0)), op=MPI.MAX)
        if dropped > 0.0:
            scale = self.comm.allreduce(float(np.abs(vals).max(initial=0.0)), op=MPI.MAX)
            raise RuntimeError(f"the fluid operator couples velocity components (an entry of {dropped:.3g} "
                               f"against {scale:.3g}): the component pattern does not apply")
        counts = np.add.reduceat(keep.astype(np.int64), indptr[:-1]) if len(rows) else np.zeros(0, np.int64)
        counts[np.diff(indptr) == 0] = 0
        new_ptr = np.concatenate([[0], np.cumsum(counts)]).astype(PETSc.IntType)
        B = PETSc.Mat().createAIJ(A.getSizes(), csr=(new_ptr, cols[keep].astype(PETSc.IntType), vals[keep]),
                                  comm=self.comm)
        B.setLGMap(*A.getLGMap())
        B.setOption(PETSc.Mat.Option.NEW_NONZERO_LOCATIONS, False)
        B.assemble()
        self.pattern_nonzeros = (self.comm.allreduce(int(len(vals))), self.comm.allreduce(int(keep.sum())))
        A.destroy()
        return B

    def _wall_conditions(self, facets):
        from dolfinx import fem

        W, V = self.W, self.V
        walls = {"no-slip": [], "free-slip": [], "inlet": [], "outlet": []}
        for side in ("bottom", "top") if not self.terms.periodic[2] else ():
            walls[getattr(self.terms, side)].append(facets.find(FACETS[side]))
        bcs = []
        self.inlet = None
        if walls["inlet"]:                       # u = (0, 0, U/eps_in), set by set_inlet
            self.inlet = fem.Function(V, name="inlet_velocity")
            dofs = fem.locate_dofs_topological((W.sub(0), V), 2, walls["inlet"][0])
            bcs.append(fem.dirichletbc(self.inlet, dofs, W.sub(0)))
            self._inlet_area = self.box[0] * self.box[1]
            self._inlet_dofs = fem.locate_dofs_topological(V, 2, walls["inlet"][0])
        if walls["no-slip"]:
            dofs = fem.locate_dofs_topological((W.sub(0), V), 2, np.concatenate(walls["no-slip"]))
            bcs.append(fem.dirichletbc(fem.Function(V), dofs, W.sub(0)))
        if walls["free-slip"]:
            Vz, _ = W.sub(0).sub(2).collapse()
            dofs = fem.locate_dofs_topological((W.sub(0).sub(2), Vz), 2, np.concatenate(walls["free-slip"]))
            bcs.append(fem.dirichletbc(fem.Function(Vz), dofs, W.sub(0).sub(2)))
        return bcs

    def _row_scale(self, A):
        """The mean |diagonal| of the rows that are not Dirichlet rows (those hold 1).

        With a non-zero inlet velocity the Dirichlet rows (1 x U ~ 1e-2 in SI) would dominate
        the right-hand side's norm, against ~1e-9 of the equations' rows, and a relative
        tolerance would then stop the Krylov solver long before the equations are solved
        (measured: a packed bed's pressure drop 2-7 % off at rtol 1e-8). Collective."""
        d = np.abs(A.getDiagonal().array)
        keep = d != 1.0
        total, count = self.comm.allreduce(float(d[keep].sum())), self.comm.allreduce(int(keep.sum()))
        return total / max(count, 1)

    def _make_ksp(self, solver, prefix, options):
        """The KSP, configured through the options table under its own prefix. The table is
        global, so every key this solver sets is deleted again after its first solve (when
        the fieldsplit blocks have read theirs); options given on the command line stay."""
        from petsc4py import PETSc

        ksp = PETSc.KSP().create(self.comm)
        ksp.setOperators(self.A)
        ksp.setOptionsPrefix(prefix)
        if solver == "mumps":
            base = {"ksp_type": "preonly", "pc_type": "lu", "pc_factor_mat_solver_type": "mumps",
                    "mat_mumps_icntl_24": 1, "mat_mumps_icntl_25": 0}  # null pivots: the constant pressure
        else:
            base = {**ITERATIVE, **(TIME_STEP_VELOCITY_PC if self.terms.inertia else {})}
            ksp.setInitialGuessNonzero(True)             # the last solution (see ITERATIVE)
            fs = ksp.getPC()
            fs.setType("fieldsplit")
            fs.setFieldSplitIS(("u", self._owned_is(self._v_map)), ("p", self._owned_is(self._q_map)))
        merged = {**base, **options}
        opts = PETSc.Options()
        for key, value in merged.items():
            opts[prefix + key] = value
        ksp.setFromOptions()
        self._set_options = [prefix + key for key in merged]
        self.solver, self.prefix = solver, prefix
        return ksp

    def _owned_is(self, sub_map):
        """Global indices of the owned dofs of one field (for PCFIELDSPLIT)."""
        from petsc4py import PETSc

        imap = self.mpc.function_space.dofmap.index_map
        local = sub_map[sub_map < imap.size_local].astype(np.int32)
        return PETSc.IS().createGeneral(np.sort(imap.local_to_global(local)).astype(PETSc.IntType),
                                        comm=self.comm)

    # ------------------------------------------------------------------ solving
    def solve(self):
        """Steady solve (``inertia`` False); Picard sweeps when convection is "picard"."""
        if self.terms.inertia:
            raise RuntimeError("solve() is the steady solve; this solver has inertia: call step(dt)")
        self._u_adv.x.array[:] = self.u.x.array
        return self._nonlinear_solve()

    def set_inlet(self, superficial):
        """The inlet's velocity for the superficial velocity ``superficial`` [m/s, along +z]:
        u = (0, 0, U/eps_in), eps_in the mean porosity over the inlet, so that exactly
        U x area flows in. Collective; call before each step (after eps is set)."""
        if self.inlet is None:
            raise RuntimeError("set_inlet: this column has no inlet (FluidTerms.bottom = 'inlet')")
        from dolfinx import fem

        eps_in = 1.0
        if self.terms.porosity:
            eps_in = self.comm.allreduce(fem.assemble_scalar(self._inlet_porosity)) / self._inlet_area
        self.inlet.x.array[:] = 0.0
        self.inlet.x.array[3 * self._inlet_dofs + 2] = superficial / eps_in
        self.inlet_superficial = float(superficial)
        return eps_in

    def hold_flux(self, superficial):
        r"""Hold the mean superficial velocity :math:`\frac{1}{V}\int \varepsilon u_z\,dx` at
        ``superficial`` [m/s] from the next solve on, by the z component of the mean pressure
        gradient G: a column periodic in z driven through a bed. Each solve is linear in G, so
        a second solve with the same operator (the response to a unit G_z) makes the flux exact
        at every step; :attr:`mean_pressure_gradient` follows. Collective."""
        if self._G is None or not self.terms.periodic[2]:
            raise RuntimeError("hold_flux: needs a column periodic in z with a mean_pressure_gradient")
        if self._flux_forms is None:
            import ufl

            v, _ = ufl.TestFunctions(self.W)
            eps = self.eps if self.terms.porosity else 1.0
            unit = -(eps if self.terms.model == "A" else 1.0) * v[2] * ufl.dx       # the rhs of G = e_z
            flux = eps * v[2] / float(np.prod(self.box)) * ufl.dx                 # x -> mean eps u_z
            made = forms(self.comm, {"unit": unit, "flux": flux})
            self._flux_forms = (made["unit"], made["flux"])
            self._b1, self._c1, self._x1 = self.b.duplicate(), self.b.duplicate(), self.b.duplicate()
            self._x1.set(0.0)
        self._flux_target = float(superficial)

    def _hold_flux(self, x):
        """Add the multiple of the unit-G_z response to the solution ``x`` (condensed, before
        back-substitution) that gives the held flux; returns the extra Krylov iterations."""
        import dolfinx_mpc
        from dolfinx import fem
        from petsc4py import PETSc

        for vec, form in zip((self._b1, self._c1), self._flux_forms):
            with vec.localForm() as local:
                local.set(0.0)
            dolfinx_mpc.assemble_vector(form, self.mpc, b=vec)
            vec.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        fem.petsc.set_bc(self._b1, self.bcs, None, 0.0)
        if self.nullspace is not None:
            self.nullspace.remove(self._b1)
        self.ksp.solve(self._b1, self._x1)
        self._check_converged()
        response = self._c1.dot(self._x1)
        change = (self._flux_target - self._c1.dot(x)) / response
        x.axpy(change, self._x1)
        gradient = np.array(self._G.value, dtype=float)
        gradient[2] += change
        self._G.value = gradient
        self.mean_pressure_gradient = gradient
        return self.ksp.getIterationNumber()

    def superficial_velocity(self):
        """[m/s] the mean superficial velocity (1/V) int eps u dx (3 numbers). Collective."""
        return self.mean_velocity(superficial=True)

    def mean_velocity(self, superficial=False):
        """[m/s] the fluid's mean interstitial velocity, int eps u dx / int eps dx (3 numbers):
        the fluid's volume flux over its volume; ``superficial``: over the box's volume,
        int eps u dx / V. Collective."""
        import ufl
        from dolfinx import fem

        if getattr(self, "_mean_forms", None) is None:
            eps = self.eps if self.terms.porosity else fem.Constant(self.mesh, 1.0)
            made = forms(self.comm, {k: (eps * self.u[k] if k < 3 else eps) * ufl.dx for k in range(4)})
            self._mean_forms = ([made[k] for k in range(3)], made[3])
        flux, volume = self._mean_forms
        total = float(np.prod(self.box)) if superficial else self.comm.allreduce(fem.assemble_scalar(volume))
        return np.array([self.comm.allreduce(fem.assemble_scalar(f)) for f in flux]) / total

    def end_pressures(self):
        """(mean p over the inlet, mean p over the outlet) [Pa] of the current solution. Collective."""
        from dolfinx import fem

        return tuple(self.comm.allreduce(fem.assemble_scalar(f)) / self._inlet_area for f in self._end_pressures)

    def end_friction(self):
        r"""[Pa] the fluid's own stress on its ends over the area, :math:`(R_{in} + \bar p_{out} A)/A`,
        that closes an inlet column's momentum balance
        :math:`(\bar p_{in} - \bar p_{out}) A + (R_{in} + \bar p_{out} A) = F_{particles}` (no
        gravity): :math:`R_{in}` is the inlet's consistent reaction, the z residual of the
        momentum equations at the inlet's velocity dofs (Hughes et al. 2000: the Galerkin
        residual is the boundary flux the discrete solution carries), i.e. the viscous stress the
        inlet exerts, large where a bed rests on it; :math:`\bar p_{out}` the outlet's mean
        pressure, its viscous normal stress by the natural condition. Costs one matrix assembly.
        Collective."""
        import dolfinx_mpc
        from dolfinx import fem
        from petsc4py import PETSc

        if self._plain is None:
            self._plain = dolfinx_mpc.assemble_matrix(self._a, self.mpc, bcs=[])
            bs = self.W.dofmap.index_map_bs
            owned = self.mpc.function_space.dofmap.index_map.size_local * bs
            rows = self._v_map[3 * self._inlet_dofs + 2]
            self._inlet_rows = rows[rows < owned]
        else:
            self._plain.zeroEntries()
            dolfinx_mpc.assemble_matrix(self._a, self.mpc, bcs=[], A=self._plain)
        b = dolfinx_mpc.assemble_vector(self._L, self.mpc)
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        r = b.duplicate()
        self._plain.mult(petsc_vector(self._w), r)
        r.axpy(-1.0, b)
        reaction = self.comm.allreduce(float(r.array[self._inlet_rows].sum()))
        b.destroy()
        r.destroy()
        p_out = self.comm.allreduce(fem.assemble_scalar(self._end_pressures[1])) / self._inlet_area
        return reaction / self._inlet_area + p_out

    def set_particle_velocity(self, velocity):
        """m = beta u_p at the nodes, from 3 numbers or a vector P1 array [m/s] (set beta first)."""
        up = np.broadcast_to(np.asarray(velocity, dtype=float).reshape(-1, 3), (len(self.beta.x.array), 3))
        self.particle_momentum.x.array[:] = (self.beta.x.array[:, None] * up).ravel()

    def step(self, dt, residual=False):
        """Advance by ``dt`` [s]: BDF1 on the first step, then ``terms.bdf_order``.

        Set :attr:`eps` (and beta, m) to their values at the new time before calling;
        eps at the old times is kept here. Without inertia (a quasi-steady Stokes fluid) a
        step is allowed when the porosity moves (``porosity_source``). ``residual``: also
        measure :meth:`continuity_residual` of the new solution (into :attr:`last_residual`).
        """
        if not (self.terms.inertia or self.terms.porosity_source):
            raise RuntimeError("step(dt) needs inertia or porosity_source; use solve() for a steady problem")
        if not dt > 0:
            raise ValueError(f"dt = {dt!r} must be > 0 s")
        order = 1 if self.steps == 0 else self.terms.bdf_order
        for const, value in zip(self._c, BDF[order]):
            const.value = value
        self._inv_dt.value = 1.0 / dt
        if order == 2:                                      # extrapolated advecting velocity
            self._u_adv.x.array[:] = 2.0 * self.u_n.x.array - self.u_nn.x.array
        else:
            self._u_adv.x.array[:] = self.u_n.x.array
        info = self._nonlinear_solve()
        if residual:
            self.last_residual = self.continuity_residual()
        self.u_nn.x.array[:] = self.u_n.x.array
        self.u_n.x.array[:] = self.u.x.array
        self.eps_nn.x.array[:] = self.eps_n.x.array
        self.eps_n.x.array[:] = self.eps.x.array
        self.t += dt
        self.steps += 1
        return info

    def continuity_residual(self):
        r"""(absolute [m^3/s], relative) discrete continuity residual of the current solution:
        the largest entry of :math:`\int q\,(\nabla\cdot(\varepsilon u) + \partial_t\varepsilon - g)`
        over the pressure test functions (periodic images summed, as the solver sees them),
        relative to the flux of the largest velocity through one cell face,
        :math:`|u|_{max} h^2` (h the mean cell edge, from the cell volume). Collective; call
        it before the time levels shift (``step`` does, with ``residual=True``)."""
        import dolfinx_mpc
        from mpi4py import MPI
        from petsc4py import PETSc

        def vector(form):
            b = dolfinx_mpc.assemble_vector(form, self.mpc)
            b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
            values = b.array.copy()
            b.destroy()
            return values

        div = vector(self._divergence)
        if self._mass_source is not None:
            div += vector(self._mass_source)
        if self._flux_source is not None:
            div += vector(self._flux_source)
        q_owned = self._q_map[self._q_map < len(div)]
        resid = self.comm.allreduce(float(np.abs(div[q_owned]).max(initial=0.0)), op=MPI.MAX)
        n_owned = self.V.dofmap.index_map.size_local * self.V.dofmap.index_map_bs
        umax = self.comm.allreduce(float(np.abs(self.u.x.array[:n_owned]).max(initial=0.0)), op=MPI.MAX)
        scale = umax * self.cell_edge**2
        return resid, resid / scale if scale > 0 else (0.0 if resid == 0 else math.inf)

    @property
    def cell_edge(self):
        """[m] the edge of a regular tetrahedron of the mean cell volume."""
        cells = self.mesh.topology.index_map(self.mesh.topology.dim).size_global
        volume = float(np.prod(self.box))
        return (6.0 * math.sqrt(2.0) * volume / cells) ** (1.0 / 3.0)

    def pressure_disturbance(self, density, g, top):
        """max |p - p_h| [Pa] over the pressure dofs, p_h = rho g (top - z), both made
        mean-free (the closed column fixes p up to a constant). Collective."""
        from mpi4py import MPI

        n = self.Q.dofmap.index_map.size_local
        if getattr(self, "_p_height", None) is None:          # the owned pressure dofs' z, once
            self._p_height = self.Q.tabulate_dof_coordinates()[:n, 2].copy()
        dev = self.p.x.array[:n] - density * g * (top - self._p_height)
        total, count = self.comm.allreduce(float(dev.sum())), self.comm.allreduce(n)
        return self.comm.allreduce(float(np.abs(dev - total / count).max(initial=0.0)), op=MPI.MAX)

    def start_porosity(self):
        """Make the current :attr:`eps` the porosity of the past time levels (call once,
        after filling eps for t = 0, so the first step sees no spurious d(eps)/dt)."""
        self.eps_n.x.array[:] = self.eps.x.array
        self.eps_nn.x.array[:] = self.eps.x.array

    def _nonlinear_solve(self):
        from mpi4py import MPI

        sweeps = self.terms.picard_iterations if self.terms.convection == "picard" else 1
        total = dict(iterations=0, picard=0, assemble_s=0.0, solve_s=0.0, setups=0)
        for sweep in range(sweeps):
            its, t_as, t_so, setups = self._linear_solve()
            total["iterations"] += its
            total["setups"] += setups
            total["assemble_s"] += t_as
            total["solve_s"] += t_so
            total["picard"] = sweep + 1
            if sweeps == 1:
                break
            change = np.abs(self.u.x.array - self._u_adv.x.array).max(initial=0.0)
            size = np.abs(self.u.x.array).max(initial=0.0)
            change, size = (self.comm.allreduce(v, op=MPI.MAX) for v in (change, size))
            self._u_adv.x.array[:] = self.u.x.array
            if change <= self.terms.picard_tol * max(size, 1e-300):
                break
        else:                                                # only Picard gets here
            from fesed.errors import SolverDiverged

            raise SolverDiverged(f"Picard iterations did not converge in {sweeps} sweeps "
                               f"(last relative change {change / max(size, 1e-300):.2e} > "
                               f"picard_tol = {self.terms.picard_tol:g})")
        return StepInfo(**total)

    def _linear_solve(self):
        from dolfinx import fem
        import dolfinx.fem.petsc  # noqa: F401
        import dolfinx_mpc
        from petsc4py import PETSc

        t0 = time.perf_counter()
        if self._continuity is not None:
            self._source_mean.value = self.comm.allreduce(fem.assemble_scalar(self._continuity))
        if not self.keep_operator:
            self._assemble_operator()
        dolfinx_mpc.assemble_vector(self._L, self.mpc, b=self.b)
        dolfinx_mpc.apply_lifting(self.b, [self._a], [self.bcs], self.mpc)
        self.b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        fem.petsc.set_bc(self.b, self.bcs, None, self._diagval)     # b = diagval x g on the Dirichlet rows
        if self.nullspace is not None:
            self.nullspace.remove(self.b)
        t1 = time.perf_counter()
        self.ksp.setOperators(self.A)
        self._w.x.array[self.mpc.slaves] = 0.0       # the condensed system's guess: 0 on the slaves
        guess = self._w.x.array.copy()
        x = petsc_vector(self._w)
        rebuilt = setups = int(self._reuse_preconditioner())
        self.ksp.solve(self.b, x)
        if self._set_options:
            opts = PETSc.Options()
            for key in self._set_options:
                opts.delValue(key)
            self._set_options = []
        wasted = 0
        if self.ksp.getConvergedReason() < 0 and not rebuilt:      # the kept one was too old: once more
            wasted = self.ksp.getIterationNumber()
            self._w.x.array[:] = guess
            self._pc["fresh"] = True
            rebuilt = self._reuse_preconditioner()
            setups += 1
            self.ksp.solve(self.b, x)
        self._check_converged()
        its = self._pc["last"] = self.ksp.getIterationNumber()
        if rebuilt:
            self._pc["iterations"] = its
        its += wasted
        self.ksp.setTolerances(max_it=self._pc["max_it"])
        if self._flux_target is not None:
            its += self._hold_flux(x)
        self._w.x.scatter_forward()
        self.mpc.backsubstitution(x)
        self._w.x.scatter_forward()
        # the constrained space numbers like W (plus ghosts): copy out through W's collapse maps
        self.u.x.array[:] = self._w.x.array[self._v_map]
        self.p.x.array[:] = self._w.x.array[self._q_map]
        self.u.x.scatter_forward()
        self.p.x.scatter_forward()
        return its, t1 - t0, time.perf_counter() - t1, setups

    def _reuse_preconditioner(self):
        """Decide by :data:`PC_REUSE` whether the next solve sets the preconditioner up again
        (True) or keeps the last one; the same on every rank (iteration counts are global)."""
        pc = self._pc
        if self.solver != "iterative":
            return True
        key = tuple(float(c.value) for c in self._c) + (float(self._inv_dt.value),)
        rebuild = (pc["fresh"] or key != pc["key"] or pc["age"] >= PC_REUSE["age"]
                   or pc["last"] > PC_REUSE["growth"] * pc["iterations"])
        self.ksp.getPC().setReusePreconditioner(not rebuild)
        limit = pc["max_it"] if rebuild else min(pc["max_it"], int(PC_REUSE["limit"] * pc["iterations"]) + 5)
        self.ksp.setTolerances(max_it=limit)
        if rebuild:
            pc.update(key=key, age=0, fresh=False)
        pc["age"] += 1
        return rebuild

    #: Largest share of the cells over which the operator is assembled as base + increment.
    INCREMENT_SHARE = 0.5

    def _active_cells(self):
        """Local cells (owned and ghost) where eps differs from 1 or beta from 0 at any dof."""
        dofs = cell_dofs(self.beta.function_space)
        live = self.beta.x.array != 0.0
        if self.terms.porosity:
            live |= self.eps.x.array != 1.0
        return np.flatnonzero(live[dofs].any(axis=1)).astype(np.int32)

    def _assemble_operator(self):
        r"""The operator at the current coefficients. With convection "explicit" or "none" it is
        affine in eps and beta: the base :math:`a(1, 0)` (assembled when dt or the BDF order
        changes) plus the increment :math:`a(\varepsilon, \beta) - a(1, 0)` assembled over the
        cells where eps or beta differ from 1 and 0 only (a particle's kernel: a tenth of the
        main job's column); where those are more than INCREMENT_SHARE of the cells, all of it.
        Collective."""
        import dolfinx_mpc
        from dolfinx import fem, mesh as dmesh
        from mpi4py import MPI
        from petsc4py import PETSc

        inc = self._increment
        if inc is not None:
            cells = self._active_cells()
            n_cells = self.mesh.topology.index_map(3).size_global
            owned = int(np.sum(cells < self.mesh.topology.index_map(3).size_local))
            if self.comm.allreduce(owned) > self.INCREMENT_SHARE * n_cells:
                inc = None
        if inc is None:
            if self._fast is not None:
                self._fast.assemble(self.A)
            else:
                dolfinx_mpc.assemble_matrix(self._a, self.mpc, bcs=self.bcs, diagval=self._diagval, A=self.A)
            return
        same = PETSc.Mat.Structure.SAME_NONZERO_PATTERN
        key = tuple(float(c.value) for c in self._c) + (float(self._inv_dt.value),)
        if inc["key"] != key:
            if "base" not in inc:
                inc["base"], inc["delta"] = self.A.duplicate(), self.A.duplicate()
                for m in (inc["base"], inc["delta"]):
                    m.setOption(PETSc.Mat.Option.NEW_NONZERO_LOCATIONS, False)
            dolfinx_mpc.assemble_matrix(inc["base_form"], self.mpc, bcs=self.bcs, diagval=self._diagval,
                                        A=inc["base"])
            inc["key"] = key
        changed = inc["cells"] is None or not np.array_equal(cells, inc["cells"])
        if self.comm.allreduce(int(changed), op=MPI.MAX):
            tags = dmesh.meshtags(self.mesh, 3, cells, np.ones(len(cells), dtype=np.int32))
            delta = ufl_restrict_cells(inc["delta_ufl"], tags)
            inc["delta_form"], inc["cells"] = fem.form(delta), cells
        dolfinx_mpc.assemble_matrix(inc["delta_form"], self.mpc, bcs=self.bcs, diagval=0.0, A=inc["delta"])
        inc["base"].copy(self.A, structure=same)
        self.A.axpy(1.0, inc["delta"], structure=same)

    def _check_converged(self):
        from petsc4py import PETSc

        reason = self.ksp.getConvergedReason()
        if reason < 0:                                   # the same on every rank
            from fesed.errors import SolverDiverged

            names = {v: k for k, v in vars(PETSc.KSP.ConvergedReason).items() if isinstance(v, int)}
            raise SolverDiverged(f"the fluid's linear solver diverged after {self.ksp.getIterationNumber()} "
                                 f"iterations (PETSc {names.get(reason, reason)}); a smaller numerics.dt, "
                                 f"or numerics.petsc options (prefix '{self.prefix}', e.g. ksp_max_it), "
                                 f"or numerics.fluid_solver = 'mumps' may help")

    #: The fields a step carries to the next (time levels, exchange, the Krylov initial guess).
    STATE = ("u", "u_n", "u_nn", "_u_adv", "p", "eps", "eps_n", "eps_nn", "beta", "particle_momentum", "_w")

    def checkpoint_state(self):
        """This rank's dof values (ghosts included) of :attr:`STATE`, time and step count,
        and the rank's dof coordinates, so a restart can check it has the same partition."""
        self._pc["fresh"] = True          # a run resumed here sets it up again: so does this one
        out = {name: getattr(self, name).x.array.copy() for name in self.STATE}
        out.update(t=self.t, steps=self.steps, dof_coordinates=self._dof_fingerprint())
        if self._G is not None:
            out["mean_pressure_gradient"] = np.array(self._G.value, dtype=float)
        return out

    def restore_state(self, data):
        """Take back :meth:`checkpoint_state` (same mesh, same rank count)."""
        if not np.array_equal(data["dof_coordinates"], self._dof_fingerprint()):
            raise RuntimeError("the checkpoint's fluid dofs are not this run's (another mesh or partition)")
        for name in self.STATE:
            getattr(self, name).x.array[:] = data[name]
        self.t, self.steps = float(data["t"]), int(data["steps"])
        self._pc["fresh"] = True
        if self._G is not None and "mean_pressure_gradient" in data:
            self._G.value = np.asarray(data["mean_pressure_gradient"], dtype=float)
            self.mean_pressure_gradient = np.array(self._G.value, dtype=float)

    def _dof_fingerprint(self):
        return self.p.function_space.tabulate_dof_coordinates()

    def write(self, xdmf, time_value):
        """Velocity (as P1), pressure and porosity into a :class:`fesed.output.xdmf.FieldXDMF`."""
        xdmf.write(time_value, velocity=self.u, pressure=self.p, porosity=self.eps)

    def destroy(self):
        held = (self._b1, self._c1, self._x1) if self._flux_forms is not None else ()
        inc = self._increment or {}
        for obj in (self.ksp, self.A, self.b, self._mode, self.nullspace, self._plain, *held,
                    inc.get("base"), inc.get("delta")):
            if obj is not None:
                obj.destroy()
