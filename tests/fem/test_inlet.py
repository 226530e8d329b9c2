"""An inlet at the bottom and an outlet at the top (fesed.fem.vans): solutions the Taylor-Hood
space holds exactly (uniform upflow, linear pressure), so the discrete solution must equal them
to the solver's tolerance; the flux through a porosity jump; bad combinations refused."""

import numpy as np
import pytest

from fesed.fem.compat import evaluate
from fesed.fem.mesh import column_mesh, column_mesh_file
from fesed.fem.vans import FluidTerms, VANSSolver

BOX = (1.0e-3, 1.0e-3, 2.0e-3)
RHO, MU, U = 1000.0, 1.0e-3, 2.0e-3


@pytest.fixture(scope="module")
def column(comm, shared_tmp):
    path = column_mesh_file(BOX, 5e-4, (True, True, False), comm, directory=str(shared_tmp("inlet_meshes")),
                            planes_z=(0.8e-3, 1.4e-3), kind="structured")
    return column_mesh(comm, BOX, 5e-4, path=path)


def solver(column, porosity=False, space="P1", model="A", gravity=None):
    mesh, _, facets = column
    terms = FluidTerms(density=RHO, viscosity=MU, model=model, porosity=porosity, exchange=porosity,
                       bottom="inlet", top="outlet")
    return VANSSolver(mesh, facets, BOX, terms, gravity=gravity, solver="mumps", coupling_space=space)


def probe(comm, fluid, points):
    return evaluate(fluid.u, points, comm), evaluate(fluid.p, points, comm)[:, 0]


POINTS = np.array([[2e-4, 3e-4, z] for z in (1e-4, 0.5e-3, 1.0e-3, 1.5e-3, 1.9e-3)])


def test_empty_column_carries_uniform_upflow_and_hydrostatic_pressure(comm, column):
    fluid = solver(column, gravity=(0.0, 0.0, -9.81))
    fluid.set_inlet(U)
    fluid.solve()
    u, p = probe(comm, fluid, POINTS)
    np.testing.assert_allclose(u, np.tile([0.0, 0.0, U], (len(POINTS), 1)), atol=1e-9 * U)
    np.testing.assert_allclose(p, RHO * 9.81 * (BOX[2] - POINTS[:, 2]), rtol=1e-8, atol=1e-9)
    p_in, p_out = fluid.end_pressures()
    assert p_out == pytest.approx(0.0, abs=1e-9)        # zero traction: the outlet fixes the level
    assert p_in == pytest.approx(RHO * 9.81 * BOX[2], rel=1e-9)
    fluid.destroy()


@pytest.mark.parametrize("space, model", [("P1", "A"), ("DG0", "A"), ("DG0", "B")])
def test_darcy_bed_pressure_drop_is_beta_u_l_over_eps(comm, column, space, model):
    """Uniform eps and beta, particles at rest: eps grad p = -beta u (model A; model B
    grad p = -beta u/eps, the same here) with u = U/eps, so dp/dz = -beta U/eps^2 exactly."""
    eps, beta = 0.6, 2.0e5
    fluid = solver(column, porosity=True, space=space, model=model)
    fluid.eps.x.array[:] = eps
    fluid.beta.x.array[:] = beta
    assert fluid.set_inlet(U) == pytest.approx(eps, rel=1e-12)
    fluid.solve()
    u, p = probe(comm, fluid, POINTS)
    np.testing.assert_allclose(u[:, 2], U / eps, rtol=1e-8)
    np.testing.assert_allclose(p, beta * U / eps**2 * (BOX[2] - POINTS[:, 2]), rtol=1e-7)
    p_in, p_out = fluid.end_pressures()
    drag = beta * (U / eps) * np.prod(BOX)                 # int beta u dx: the force on the particles
    assert (p_in - p_out) * BOX[0] * BOX[1] * eps == pytest.approx(drag, rel=1e-8)
    fluid.destroy()


def test_flux_is_conserved_across_porosity_jumps(comm, column):
    """A cell-volume porosity 0.5 between the mesh planes z = 0.8 and 1.4 mm: the superficial
    flux eps u through every height equals U (the by-parts continuity with its inlet and
    outlet terms), although u itself jumps by 1/eps there."""
    import ufl
    from dolfinx import fem

    fluid = solver(column, porosity=True, space="DG0")
    mesh = fluid.mesh
    mid = fem.Function(fluid.eps.function_space)
    mid.interpolate(lambda x: np.where((x[2] > 0.8e-3) & (x[2] < 1.4e-3), 0.5, 1.0))
    fluid.eps.x.array[:] = mid.x.array
    fluid.beta.x.array[:] = 1.0e5 * (1.0 - fluid.eps.x.array) / 0.5
    fluid.set_inlet(U)
    fluid.solve()
    flux = comm.allreduce(fem.assemble_scalar(fem.form(fluid.eps * fluid.u[2] * ufl.dx))) / np.prod(BOX)
    assert flux == pytest.approx(U, rel=1e-6)
    _, facets = column[1], column[2]
    ds = ufl.Measure("ds", domain=mesh, subdomain_data=facets)
    out = comm.allreduce(fem.assemble_scalar(fem.form(fluid.u[2] * ds(2)))) / (BOX[0] * BOX[1])
    assert out == pytest.approx(U, rel=1e-8)
    fluid.destroy()


@pytest.mark.parametrize("bottom, top, periodic, match", [
    ("inlet", "no-slip", (True, True, False), "an inlet at the bottom comes with an outlet"),
    ("no-slip", "outlet", (True, True, False), "an inlet at the bottom comes with an outlet"),
    ("outlet", "inlet", (True, True, False), "top = .inlet. is not allowed"),
])
def test_bad_ends_are_refused(bottom, top, periodic, match):
    with pytest.raises(ValueError, match=match):
        FluidTerms(density=RHO, viscosity=MU, bottom=bottom, top=top, periodic=periodic)
