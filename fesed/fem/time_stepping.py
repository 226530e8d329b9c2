r"""BDF time stepping of the volume-averaged Stokes equations.

.. math:: \rho\varepsilon\frac{c_0 u^{n+1} + \sum_k c_k u^{n-k}}{\Delta t}
          - \nabla\cdot(\varepsilon\mu\nabla u^{n+1}) + \varepsilon\nabla p^{n+1} + \beta u^{n+1}
          = f(t^{n+1})

BDF1: :math:`c = (1, -1)`; BDF2: :math:`c = (3/2, -2, 1/2)`, started with one BDF1 step
(which keeps the method second order overall). Each step is one call of the steady solver
with the mass term as a reaction and the history as a source.
"""

BDF = {1: (1.0, (-1.0,)), 2: (1.5, (-2.0, 0.5))}


def integrate(mesh, facets, box, density, viscosity, force, dt, n_steps, order=2, porosity=None,
              beta=None, u0=None, **solver_kw):
    """March ``n_steps`` of ``dt`` from ``u0`` (zero by default); returns the final solution.

    ``force(t)`` gives the body-force vector (3 numbers or UFL) at time t; let it update
    ``fem.Constant`` values rather than build new expressions, so that the forms are
    compiled once.
    """
    import ufl
    from dolfinx import fem

    from fesed.fem.stokes import solve_stokes

    if order not in BDF:
        raise ValueError(f"BDF order must be 1 or 2, not {order}")
    eps = 1.0 if porosity is None else porosity
    history = []
    sol = None
    for n in range(n_steps):
        k = min(order, n + 1)
        c0, cs = BDF[k]
        if sol is None:
            previous = [u0]
        else:
            older = history[-2] if len(history) > 1 else u0          # u^{n-1}; None means zero
            previous = [history[-1], older] if k == 2 else [history[-1]]
        past = 0
        for c, u in zip(cs, previous):
            if u is not None:
                past = past + c * u
        extra = None if isinstance(past, int) else -density * eps * past / dt
        sol = solve_stokes(mesh, facets, box, viscosity, force((n + 1) * dt), porosity=porosity, beta=beta,
                           reaction=fem.Constant(mesh, density * c0 / dt), extra_rhs=extra, **solver_kw)
        u_copy = fem.Function(sol.velocity.function_space)
        u_copy.x.array[:] = sol.velocity.x.array
        history.append(u_copy)
        history = history[-2:]
    return sol
