"""A column periodic in z driven by its mean pressure gradient (fesed.fem.vans ``hold_flux``):
the held superficial velocity is met exactly, a uniform Darcy bed gives G = -beta U/eps^2, and
the gradient the controller finds is the one that, imposed, gives that flux."""

import numpy as np
import pytest

from fesed.fem.compat import evaluate
from fesed.fem.mesh import column_mesh, column_mesh_file
from fesed.fem.vans import FluidTerms, VANSSolver

BOX = (1.0e-3, 1.0e-3, 2.0e-3)
RHO, MU, U = 1000.0, 1.0e-3, 2.0e-3
PERIODIC = (True, True, True)


@pytest.fixture(scope="module")
def column(comm, shared_tmp):
    path = column_mesh_file(BOX, 5e-4, PERIODIC, comm, directory=str(shared_tmp("driven_meshes")),
                            planes_z=(0.8e-3, 1.4e-3), kind="structured")
    return column_mesh(comm, BOX, 5e-4, path=path)


def solver(column, model="A", space="P1", gradient=(0.0, 0.0, 0.0)):
    mesh, _, facets = column
    terms = FluidTerms(density=RHO, viscosity=MU, model=model, porosity=True, exchange=True, periodic=PERIODIC)
    return VANSSolver(mesh, facets, BOX, terms, solver="mumps", coupling_space=space,
                      mean_pressure_gradient=np.asarray(gradient, float))


@pytest.mark.parametrize("model", ["A", "B"])
def test_uniform_darcy_bed_is_driven_at_the_held_flux_by_beta_u_over_eps_squared(comm, column, model):
    """Uniform eps and beta: u = U/eps everywhere, and eps G = -beta u (A; B: G = -beta u/eps)."""
    eps, beta = 0.6, 2.0e5
    fluid = solver(column, model)
    fluid.eps.x.array[:] = eps
    fluid.beta.x.array[:] = beta
    fluid.hold_flux(U)
    fluid.solve()
    points = np.array([[2e-4, 3e-4, z] for z in (1e-4, 0.7e-3, 1.5e-3, 1.9e-3)])
    np.testing.assert_allclose(evaluate(fluid.u, points, comm), np.tile([0.0, 0.0, U / eps], (4, 1)),
                               atol=1e-8 * U / eps)
    assert fluid.superficial_velocity()[2] == pytest.approx(U, rel=1e-10)
    assert fluid.mean_pressure_gradient[2] == pytest.approx(-beta * U / eps**2, rel=1e-8)
    fluid.destroy()


def test_the_held_flux_is_exact_and_its_gradient_imposed_gives_it_back(comm, column):
    """A layered bed (DG0 porosity and drag jumping at two mesh planes): the controller's flux is
    exact to round-off, and the same problem with its G fixed (no controller) carries that flux."""
    def layered(fluid):
        fluid.eps.interpolate(lambda X: np.where((X[2] > 0.8e-3) & (X[2] < 1.4e-3), 0.55, 0.9))
        fluid.beta.interpolate(lambda X: np.where((X[2] > 0.8e-3) & (X[2] < 1.4e-3), 3.0e5, 1.0e4))

    held = solver(column, space="DG0")
    layered(held)
    held.hold_flux(U)
    held.solve()
    assert held.superficial_velocity()[2] == pytest.approx(U, rel=1e-10)
    assert abs(held.superficial_velocity()[0]) < 1e-12 * U
    G = held.mean_pressure_gradient.copy()
    imposed = solver(column, space="DG0", gradient=G)
    layered(imposed)
    imposed.solve()
    assert imposed.superficial_velocity()[2] == pytest.approx(U, rel=1e-9)
    du = comm.allreduce(float(np.abs(imposed.u.x.array - held.u.x.array).max()), op=_max())
    assert du < 1e-8 * U
    # the layers' 1-D mean field, G = -sum L_i beta_i U/eps_i^2 / Lz (measured 0.93 % apart: the
    # continuous P2 velocity cannot jump with U/eps at the two planes and smooths it over a cell)
    one_d = -(0.6e-3 * 3.0e5 / 0.55**2 + 1.4e-3 * 1.0e4 / 0.9**2) * U / BOX[2]
    assert G[2] == pytest.approx(one_d, rel=0.02)
    for f in (held, imposed):
        f.destroy()


def test_hold_flux_needs_a_driven_column(comm, column):
    mesh, _, facets = column
    terms = FluidTerms(density=RHO, viscosity=MU, porosity=True, exchange=True, periodic=PERIODIC)
    fluid = VANSSolver(mesh, facets, BOX, terms, solver="mumps")
    with pytest.raises(RuntimeError, match="mean_pressure_gradient"):
        fluid.hold_flux(U)
    fluid.destroy()


def _max():
    from mpi4py import MPI

    return MPI.MAX
