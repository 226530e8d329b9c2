r"""One steady volume-averaged Stokes (Brinkman) solve in the periodic column.

.. math:: -\nabla\cdot(\varepsilon\mu\nabla u) + \varepsilon\nabla p + \beta(u - u_p) = f,
          \qquad \nabla\cdot(\varepsilon u) = 0

(model A of the seed's eq 2 without inertia; with :math:`\varepsilon = 1`, :math:`\beta = 0`
plain Stokes). A convenience over :class:`fesed.fem.vans.VANSSolver` for a single solve: the
porosity and momentum-exchange terms are in the form only when given.
"""

import dataclasses

import numpy as np

from fesed.fem.vans import ITERATIVE, FluidTerms, VANSSolver  # noqa: F401  (ITERATIVE re-exported)


@dataclasses.dataclass(frozen=True)
class StokesSolution:
    velocity: object     # Function on the collapsed P2 space
    pressure: object     # Function on the collapsed P1 space
    dofs: int
    iterations: int      # Krylov iterations (1 for the direct solver)


def solve_stokes(mesh, facets, box, viscosity, body_force, periodic=(True, True, False),
                 porosity=None, beta=None, particle_velocity=None, solver="mumps",
                 options_prefix="fesed_stokes_", petsc_options=None, top="no-slip", model="A"):
    """Solve once; ``body_force`` [N/m^3] (3 numbers or a UFL vector such as eps*rho*g) is
    written inside the form, which keeps hydrostatic balance exact (docs/platform.md).

    ``porosity`` (a number or a P1 Function) and ``beta`` [kg/(m^3 s)] (a number) add the
    volume-averaged terms; with ``particle_velocity`` (3 numbers, [m/s]) the exchange is
    :math:`\beta(u - u_p)`, implicit in u.
    """
    import ufl
    from dolfinx import fem
    from petsc4py import PETSc

    if particle_velocity is not None and beta is None:
        raise ValueError("particle_velocity needs beta")     # on every rank, before any collective
    terms = FluidTerms(density=1.0, viscosity=viscosity, porosity=porosity is not None,
                       exchange=beta is not None, periodic=tuple(periodic), top=top, model=model)
    if isinstance(body_force, ufl.core.expr.Expr):
        source = body_force
    else:
        source = fem.Constant(mesh, np.asarray(body_force, dtype=PETSc.ScalarType))
    s = VANSSolver(mesh, facets, box, terms, source=source, solver=solver,
                   options_prefix=options_prefix, petsc_options=petsc_options)
    if porosity is not None:
        if np.isscalar(porosity):
            s.eps.x.array[:] = porosity
        else:
            s.eps.interpolate(porosity)
    if beta is not None:
        s.beta.x.array[:] = beta
    if particle_velocity is not None:
        s.set_particle_velocity(particle_velocity)
    info = s.solve()
    sol = StokesSolution(s.u, s.p, s.dofs, info.iterations)
    s.destroy()
    return sol
