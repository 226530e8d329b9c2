r"""A manufactured solution of the volume-averaged NS equations on the periodic column.

u_e, p_e smooth, periodic in x and y, u_e = 0 at z = 0 and H; the porosity eps a P1 field
(as the particle projection makes it), the exchange coefficient beta variable, the particle
velocity u_p uniform. The forcing f and the continuity source g = div(eps_h u_e) are computed
from eps_h itself: since eps_h is continuous the fluxes eps_h grad u_e . n are continuous,
so (u_e, p_e) is the exact solution of the discrete-coefficient problem and what is left is
the Taylor-Hood discretisation error alone (expected orders: velocity L2 3, H1 2, pressure
L2 2). Used by tests/fem/test_vans.py and the mesh-resolution study.
"""

import numpy as np

BOX = (4e-3, 4e-3, 6e-3)
MU, RHO = 8.9e-4, 1000.0                # water, seed Table 3
KX, KY, KZ = 2 * np.pi / BOX[0], 2 * np.pi / BOX[1], np.pi / BOX[2]
U = 5e-4                                # m/s; Re = rho U Lx / mu = 2.2: convection matters
TIGHT = {"ksp_rtol": 1e-12}


def porosity_field(X):
    return 0.7 + 0.2 * np.sin(KX * X[0]) * np.cos(KY * X[1]) * np.cos(KZ * X[2])


def load_mesh(comm, h, directory=None):
    """The periodic column (x, y periodic) of cell size ``h``: (mesh, cell tags, facet tags)."""
    from fesed.fem.mesh import column_mesh, column_mesh_file

    path = column_mesh_file(BOX, h, (True, True, False), comm, directory=directory)
    return column_mesh(comm, BOX, h, path=path)


def manufactured(comm, mesh, facets, model="A", convection="picard", solver="iterative"):
    """Solve the manufactured problem; relative errors ``u`` (L2), ``h1`` (H1 seminorm),
    ``p`` (L2, mean-free) with dofs, Picard sweeps and Krylov iterations."""
    import ufl
    from dolfinx import fem

    from fesed.fem.compat import integrals, scalar_space, vector_space
    from fesed.fem.vans import FluidTerms, VANSSolver

    x = ufl.SpatialCoordinate(mesh)
    sz = ufl.sin(KZ * x[2])
    ue = U * ufl.as_vector([ufl.sin(KX * x[0]) * ufl.cos(KY * x[1]) * sz,
                            ufl.cos(KX * x[0]) * ufl.sin(KY * x[1]) * sz,
                            ufl.sin(KX * x[0] + KY * x[1]) * sz])
    pe = 10 * MU * U * KX * ufl.cos(KX * x[0]) * ufl.sin(KY * x[1]) * ufl.cos(KZ * x[2])
    eps = fem.Function(scalar_space(mesh, 1))
    eps.interpolate(porosity_field)
    beta = fem.Function(scalar_space(mesh, 1))
    beta.interpolate(lambda X: 30 * MU * KX**2 * (1 + 0.5 * np.cos(KX * X[0])))
    up = fem.Function(vector_space(mesh, 1))
    up.interpolate(lambda X: np.vstack([0 * X[0], 0 * X[0], -U + 0 * X[0]]))
    k = beta if model == "A" else beta / eps
    f = -ufl.div(eps * MU * ufl.grad(ue)) + k * (ue - up) + (eps * ufl.grad(pe) if model == "A" else ufl.grad(pe))
    if convection != "none":
        f += RHO * eps * ufl.dot(ufl.grad(ue), ue)
    terms = FluidTerms(density=RHO, viscosity=MU, model=model, porosity=True, exchange=True,
                       convection=convection, picard_tol=1e-7)
    s = VANSSolver(mesh, facets, BOX, terms, source=f, mass_source=ufl.div(eps * ue), solver=solver,
                   petsc_options=TIGHT if solver == "iterative" else None, source_degree=6)
    s.eps.x.array[:] = eps.x.array
    s.beta.x.array[:] = beta.x.array
    s.set_particle_velocity(up.x.array)
    info = s.solve()
    vol = float(np.prod(BOX))
    mean_p, mean_pe = fem.Constant(mesh, 0.0), fem.Constant(mesh, 0.0)   # constants: one form for any mesh
    dp = s.p - mean_p - (pe - mean_pe)
    mean_p.value, mean_pe.value = integrals(comm, [s.p, pe], degree=8) / vol
    err_u, ref_u, err_h1, ref_h1, err_p, ref_p = integrals(comm, [
        ufl.inner(s.u - ue, s.u - ue), ufl.inner(ue, ue), ufl.inner(ufl.grad(s.u - ue), ufl.grad(s.u - ue)),
        ufl.inner(ufl.grad(ue), ufl.grad(ue)), dp * dp, (pe - mean_pe) ** 2], degree=8)
    eu, eh, ep = np.sqrt(err_u / ref_u), np.sqrt(err_h1 / ref_h1), np.sqrt(err_p / ref_p)
    result = dict(dofs=s.dofs, u=eu, h1=eh, p=ep, picard=info.picard, iterations=info.iterations)
    s.destroy()
    return result
