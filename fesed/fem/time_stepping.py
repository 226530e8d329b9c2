r"""BDF time stepping of the volume-averaged Stokes equations with a time-dependent body force.

.. math:: \rho\varepsilon\frac{c_0 u^{n+1} + c_1 u^n + c_2 u^{n-1}}{\Delta t}
          - \nabla\cdot(\varepsilon\mu\nabla u^{n+1}) + \varepsilon\nabla p^{n+1} + \beta u^{n+1}
          = f(t^{n+1})

BDF1: c = (1, -1, 0); BDF2: c = (3/2, -2, 1/2), started with one BDF1 step (which keeps the
method second order overall). One :class:`fesed.fem.vans.VANSSolver`, assembled into the same
matrix every step.
"""


from fesed.fem.stokes import StokesSolution
from fesed.fem.vans import BDF, FluidTerms, VANSSolver


def integrate(mesh, facets, box, density, viscosity, force, dt, n_steps, order=2, porosity=None,
              beta=None, solver="mumps", options_prefix="fesed_bdf_", **terms):
    """March ``n_steps`` of ``dt`` from rest; returns the final :class:`StokesSolution`.

    ``force(t)`` gives the body force (a UFL vector [N/m^3]) at time t: let it update
    ``fem.Constant`` values of one expression, so the forms are compiled once.
    """
    if order not in BDF:
        raise ValueError(f"BDF order must be 1 or 2, not {order}")
    spec = FluidTerms(density=density, viscosity=viscosity, inertia=True, bdf_order=order,
                      porosity=porosity is not None, exchange=beta is not None, **terms)
    s = VANSSolver(mesh, facets, box, spec, source=force(0.0), solver=solver, options_prefix=options_prefix)
    if porosity is not None:
        s.eps.x.array[:] = porosity
        s.start_porosity()
    if beta is not None:
        s.beta.x.array[:] = beta
    iterations = 0
    for n in range(n_steps):
        force((n + 1) * dt)
        iterations += s.step(dt).iterations
    sol = StokesSolution(s.u, s.p, s.dofs, iterations)
    s.destroy()
    return sol


