r"""Steady volume-averaged Stokes (Brinkman) flow in the periodic column: Taylor-Hood, MUMPS.

.. math:: -\nabla\cdot(\varepsilon\mu\nabla u) + \varepsilon\nabla p + \beta u = f,
          \qquad \nabla\cdot(\varepsilon u) = 0,

(model A of the seed's eq 2 without inertia; with :math:`\varepsilon = 1`, :math:`\beta = 0`
plain Stokes). In weak form the pressure terms are :math:`-\int p\,\nabla\cdot(\varepsilon v)`
and :math:`-\int q\,\nabla\cdot(\varepsilon u)`, which keeps the system symmetric; the
porosity and momentum-exchange terms are in the form only when given.

no-slip at z = 0 and z = Lz, periodic in x and y. The column is closed, so the pressure is
fixed only up to a constant: the constant mode (1 on the non-slave pressure dofs of the
constrained system, 0 elsewhere) is attached to the matrix as its null space and removed
from the right-hand side, and MUMPS is told to expect it (ICNTL(24) = 1). This is the
building block that the volume-averaged solver of issue 4 extends.
"""

import dataclasses

import numpy as np

from fesed.fem.compat import petsc_vector, taylor_hood_space
from fesed.fem.mesh import FACETS
from fesed.fem.periodic import periodic_constraint


@dataclasses.dataclass(frozen=True)
class StokesSolution:
    velocity: object     # Function on the collapsed P2 space
    pressure: object     # Function on the collapsed P1 space
    dofs: int
    iterations: int      # Krylov iterations (1 for the direct solver)


#: FGMRES + full Schur fieldsplit (selfp) + one BoomerAMG V-cycle per block (shared/PLATFORM.md:
#: 10-11 iterations at 135k dofs, level under refinement). ksp_atol 0: SI residuals are ~1e-9.
ITERATIVE = {
    "ksp_type": "fgmres", "ksp_rtol": 1e-12, "ksp_atol": 0.0, "ksp_max_it": 500,
    "ksp_gmres_restart": 200,
    "pc_type": "fieldsplit", "pc_fieldsplit_type": "schur", "pc_fieldsplit_schur_fact_type": "full",
    "pc_fieldsplit_schur_precondition": "selfp",
    "fieldsplit_u_ksp_type": "preonly", "fieldsplit_u_pc_type": "hypre",
    "fieldsplit_u_pc_hypre_type": "boomeramg",
    "fieldsplit_p_ksp_type": "preonly", "fieldsplit_p_pc_type": "hypre",
    "fieldsplit_p_pc_hypre_type": "boomeramg",
}


def solve_stokes(mesh, facets, box, viscosity, body_force, periodic=(True, True, False),
                 porosity=None, beta=None, particle_velocity=None, reaction=None, extra_rhs=None,
                 solver="mumps",
                 options_prefix="fesed_stokes_", petsc_options=None):
    """Solve; ``body_force`` [N/m^3] (3 numbers or a UFL vector such as eps*rho*g) is written
    inside the form, which keeps hydrostatic balance exact (shared/PLATFORM.md).

    ``porosity`` (number or UFL expression) and ``beta`` [kg/(m^3 s)] add the volume-averaged
    terms; with ``particle_velocity`` (3 numbers or UFL, [m/s]) the exchange is
    :math:`\beta(u - u_p)`, implicit in u; ``reaction`` [kg/(m^3 s)] adds ``reaction * eps * u`` and ``extra_rhs`` a vector
    source (the time discretisation's mass term and history, :mod:`fesed.fem.time_stepping`).
    Terms left as None are not in the form at all.
    """
    import ufl
    from dolfinx import fem
    import dolfinx.fem.petsc  # noqa: F401  (registers fem.petsc)
    import dolfinx_mpc
    from petsc4py import PETSc

    if particle_velocity is not None and beta is None:
        raise ValueError("particle_velocity needs beta")     # on every rank, before any collective
    if solver not in ("mumps", "iterative"):
        raise ValueError(f"solver must be 'mumps' or 'iterative', not {solver!r}")
    comm = mesh.comm
    W = taylor_hood_space(mesh)
    V, v_map = W.sub(0).collapse()
    Q, q_map = W.sub(1).collapse()
    walls = np.concatenate([facets.find(FACETS["bottom"]), facets.find(FACETS["top"])])
    zero = fem.Function(V)
    bcs = [fem.dirichletbc(zero, fem.locate_dofs_topological((W.sub(0), V), 2, walls), W.sub(0))]
    mpc = periodic_constraint(W, box, periodic, bcs)

    u, p = ufl.TrialFunctions(W)
    v, q = ufl.TestFunctions(W)
    f = (fem.Constant(mesh, np.asarray(body_force, dtype=PETSc.ScalarType))
         if np.ndim(body_force) == 1 and not isinstance(body_force, ufl.core.expr.Expr) else body_force)
    mu = fem.Constant(mesh, PETSc.ScalarType(viscosity))
    eps = 1.0 if porosity is None else (fem.Constant(mesh, PETSc.ScalarType(porosity))
                                        if np.isscalar(porosity) else porosity)
    a = (eps * mu * ufl.inner(ufl.grad(u), ufl.grad(v)) * ufl.dx - p * ufl.div(eps * v) * ufl.dx
         - q * ufl.div(eps * u) * ufl.dx)
    if beta is not None:
        b_ = fem.Constant(mesh, PETSc.ScalarType(beta)) if np.isscalar(beta) else beta
        a += b_ * ufl.inner(u, v) * ufl.dx
    if reaction is not None:
        a += reaction * eps * ufl.inner(u, v) * ufl.dx
    a = fem.form(a)
    rhs = ufl.inner(f, v) * ufl.dx
    if particle_velocity is not None:
        up = (fem.Constant(mesh, np.asarray(particle_velocity, dtype=PETSc.ScalarType))
              if np.ndim(particle_velocity) == 1 and not isinstance(particle_velocity, ufl.core.expr.Expr)
              else particle_velocity)
        rhs += b_ * ufl.inner(up, v) * ufl.dx
    if extra_rhs is not None:
        rhs += ufl.inner(extra_rhs, v) * ufl.dx
    L = fem.form(rhs)
    A = dolfinx_mpc.assemble_matrix(a, mpc, bcs=bcs)
    A.assemble()
    b = dolfinx_mpc.assemble_vector(L, mpc)
    dolfinx_mpc.apply_lifting(b, [a], [bcs], mpc)
    b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    fem.petsc.set_bc(b, bcs)

    mode = fem.Function(mpc.function_space)
    mode.x.array[np.asarray(q_map)] = 1.0
    mode.x.array[mpc.slaves] = 0.0
    mode.x.scatter_forward()
    basis = petsc_vector(mode).copy()
    basis.normalize()
    nullspace = PETSc.NullSpace().create(vectors=[basis], comm=comm)
    A.setNullSpace(nullspace)
    nullspace.remove(b)

    ksp = PETSc.KSP().create(comm)
    ksp.setOperators(A)
    ksp.setOptionsPrefix(options_prefix)
    if solver == "mumps":
        ksp.setType("preonly")
        pc = ksp.getPC()
        pc.setType("lu")
        pc.setFactorSolverType("mumps")
        pc.setFactorSetUpSolverType()
        pc.getFactorMatrix().setMumpsIcntl(icntl=24, ival=1)
        pc.getFactorMatrix().setMumpsIcntl(icntl=25, ival=0)
    elif solver == "iterative":
        opts = PETSc.Options()
        for key, value in {**ITERATIVE, **(petsc_options or {})}.items():
            opts[options_prefix + key] = value
        fs = ksp.getPC()
        fs.setType("fieldsplit")
        fs.setFieldSplitIS(("u", _owned_is(mpc.function_space, v_map, comm)),
                           ("p", _owned_is(mpc.function_space, q_map, comm)))
    ksp.setFromOptions()
    w = fem.Function(mpc.function_space)
    ksp.solve(b, petsc_vector(w))
    if ksp.getConvergedReason() < 0:
        raise RuntimeError(f"{options_prefix} solver diverged (reason {ksp.getConvergedReason()})")
    iterations = ksp.getIterationNumber()
    w.x.scatter_forward()
    mpc.backsubstitution(petsc_vector(w))
    w.x.scatter_forward()
    # the constrained space numbers like W (plus ghosts): copy out through W's collapse maps
    uh, ph = fem.Function(V), fem.Function(Q)
    uh.x.array[:] = w.x.array[np.asarray(v_map)]
    ph.x.array[:] = w.x.array[np.asarray(q_map)]
    uh.x.scatter_forward()
    ph.x.scatter_forward()
    dofs = W.dofmap.index_map.size_global * W.dofmap.index_map_bs
    for obj in (ksp, A, b, basis, nullspace):
        obj.destroy()
    return StokesSolution(uh, ph, dofs, iterations)


def _owned_is(space, sub_map, comm):
    """Global indices of the owned dofs of one field (for PCFIELDSPLIT)."""
    from petsc4py import PETSc

    imap = space.dofmap.index_map
    local = np.asarray(sub_map, dtype=np.int32)
    local = local[local < imap.size_local]
    return PETSc.IS().createGeneral(np.sort(imap.local_to_global(local)).astype(PETSc.IntType), comm=comm)
