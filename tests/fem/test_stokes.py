"""Taylor-Hood Stokes in the periodic column: exact parabola, periodicity, hydrostatics, ranks."""

import numpy as np
import pytest
from mpi4py import MPI

from fesed.fem.compat import evaluate, integrals, scalar_space
from fesed.fem.mesh import column_mesh, column_mesh_file
from fesed.fem.stokes import solve_stokes

BOX = (4e-3, 4e-3, 6e-3)
MU = 8.9e-4


@pytest.fixture(scope="module")
def mesh_path(shared_tmp):
    comm = MPI.COMM_WORLD
    d = str(shared_tmp("stokes_mesh"))
    return column_mesh_file(BOX, 1e-3, (True, True, False), comm, directory=d)


def relative_l2(comm, error, exact, degree=None):
    """||error|| / ||exact|| in L2 over the mesh."""
    import ufl

    err, ref = integrals(comm, [ufl.inner(error, error), ufl.inner(exact, exact)], degree)
    return np.sqrt(err / ref)


def channel(comm, path, force=10.0):
    mesh, _, facets = column_mesh(comm, BOX, 1e-3, path=path)
    return mesh, solve_stokes(mesh, facets, BOX, MU, (force, 0.0, 0.0))


def test_body_force_channel_flow_is_exact_in_p2(comm, mesh_path):
    from dolfinx import fem

    mesh, sol = channel(comm, mesh_path)
    exact = fem.Function(sol.velocity.function_space)
    exact.interpolate(lambda x: np.vstack([10.0 / (2 * MU) * x[2] * (BOX[2] - x[2]), 0 * x[0], 0 * x[0]]))
    assert relative_l2(comm, sol.velocity - exact, exact) <= 1e-8


def test_velocity_is_periodic(comm, mesh_path):
    mesh, sol = channel(comm, mesh_path)
    rng = np.random.default_rng(0)
    y, z = rng.uniform(0, BOX[1], 20), rng.uniform(0, BOX[2], 20)
    lo = evaluate(sol.velocity, np.c_[np.zeros(20), y, z], comm)
    hi = evaluate(sol.velocity, np.c_[np.full(20, BOX[0]), y, z], comm)
    scale = np.abs(lo).max()
    assert scale > 0 and np.abs(lo - hi).max() <= 1e-10 * scale
    lo = evaluate(sol.velocity, np.c_[y * 0 + 1.1e-3, np.zeros(20), z], comm)
    hi = evaluate(sol.velocity, np.c_[y * 0 + 1.1e-3, np.full(20, BOX[1]), z], comm)
    assert np.abs(lo - hi).max() <= 1e-10 * scale


def test_hydrostatics(comm, mesh_path):
    rho_g = 1000.0 * 9.81
    mesh, _, facets = column_mesh(comm, BOX, 1e-3, path=mesh_path)
    sol = solve_stokes(mesh, facets, BOX, MU, (0.0, 0.0, -rho_g))
    assert comm.allreduce(np.abs(sol.velocity.x.array).max(initial=0.0), op=MPI.MAX) <= 1e-10
    pts = np.array([[1e-3, 2e-3, 1e-3], [1e-3, 2e-3, 5e-3], [3e-3, 0.5e-3, 5e-3]])
    p = evaluate(sol.pressure, pts, comm)[:, 0]
    assert (p[0] - p[1]) / (4e-3) == pytest.approx(rho_g, rel=1e-8)     # dp/dz = -rho g
    assert p[1] == pytest.approx(p[2], rel=1e-8, abs=1e-8 * rho_g * 6e-3)


def test_two_ranks_equal_one_rank(comm, mesh_path):
    pts = np.random.default_rng(1).uniform(0, 1, (30, 3)) * np.asarray(BOX)
    _, par = channel(comm, mesh_path)
    _, ser = channel(MPI.COMM_SELF, mesh_path)
    a, b = evaluate(par.velocity, pts, comm), evaluate(ser.velocity, pts, MPI.COMM_SELF)
    assert np.abs(a - b).max() <= 1e-8 * np.abs(b).max()


@pytest.mark.parametrize("box, kind", [pytest.param((2e-3, 2e-3, 6e-3), "structured", id="section"),
                                       pytest.param(BOX, "unstructured", id="column", marks=pytest.mark.slow)])
def test_brinkman_channel_converges_at_third_order(comm, shared_tmp, box, kind):
    """Constant eps and beta: u = f/beta (1 - cosh(k(z - H/2))/cosh(kH/2)), k^2 = beta/(eps mu).

    The flow depends on z alone. The default run solves a 2 x 2 mm section on structured meshes
    (round(L/h) layers, the same from every gmsh version) and fits the order against the layers
    in z (measured 2.89, 2.95 between successive meshes; the same errors as the whole column's
    structured meshes give); the slow twin solves the whole column on unstructured meshes, its
    order against dofs^(1/3) (3.04, 3.62)."""
    import ufl

    eps, H, force = 0.6, box[2], 10.0
    k = 6.0 / H                                             # boundary layers of H/6
    beta = k**2 * eps * MU
    d = str(shared_tmp(f"brinkman_{kind}"))
    errors, sizes = [], []
    for h in (1.0e-3, 7.0e-4, 5.0e-4):
        path = column_mesh_file(box, h, (True, True, False), comm, directory=d, kind=kind)
        mesh, _, facets = column_mesh(comm, box, h, path=path, kind=kind)
        sol = solve_stokes(mesh, facets, box, MU, (force, 0.0, 0.0), porosity=eps, beta=beta)
        x = ufl.SpatialCoordinate(mesh)
        exact = ufl.as_vector([force / beta * (1 - ufl.cosh(k * (x[2] - H / 2)) / np.cosh(k * H / 2)), 0, 0])
        errors.append(relative_l2(comm, sol.velocity - exact, exact, degree=8))
        sizes.append(round(H / h) if kind == "structured" else sol.dofs ** (1.0 / 3.0))   # ~ 1/h
    orders = [np.log(errors[i] / errors[i + 1]) / np.log(sizes[i + 1] / sizes[i]) for i in range(2)]
    if comm.Get_rank() == 0:
        print(f"\nBrinkman channel ({kind}): 1/h ~ {sizes}, L2 errors {['%.3e' % e for e in errors]}, orders {orders}")
    assert errors[-1] < 1e-3
    assert min(orders) >= 2.8, orders


def test_hydrostatics_with_variable_porosity(comm, mesh_path):
    """Model A: eps grad p = eps rho g holds with p hydrostatic for any porosity field.

    The porosity is a P1 field (as the particle projection will make it), so every integrand
    is a polynomial and the discrete balance is exact; an analytic (non-polynomial) eps
    would leave a quadrature imbalance (5.6e-8 m/s here).
    """
    import ufl
    from dolfinx import fem

    rho_g = 1000.0 * 9.81
    mesh, _, facets = column_mesh(comm, BOX, 1e-3, path=mesh_path)
    eps = fem.Function(scalar_space(mesh, 1))
    eps.interpolate(lambda x: 0.7 + 0.2 * np.sin(2 * np.pi * x[0] / BOX[0]) * np.cos(2 * np.pi * x[1] / BOX[1])
                    * x[2] / BOX[2])
    weight = eps * ufl.as_vector([0.0, 0.0, -rho_g])
    sol = solve_stokes(mesh, facets, BOX, MU, weight, porosity=eps)
    assert comm.allreduce(np.abs(sol.velocity.x.array).max(initial=0.0), op=MPI.MAX) <= 1e-10
    pts = np.array([[1e-3, 2e-3, 1e-3], [1e-3, 2e-3, 5e-3], [2.5e-3, 0.3e-3, 3e-3], [2.5e-3, 0.3e-3, 4e-3]])
    p = evaluate(sol.pressure, pts, comm)[:, 0]
    assert (p[0] - p[1]) / 4e-3 == pytest.approx(rho_g, rel=1e-8)
    assert (p[2] - p[3]) / 1e-3 == pytest.approx(rho_g, rel=1e-8)


def test_iterative_solver_agrees_with_mumps(comm, mesh_path):
    mesh, _, facets = column_mesh(comm, BOX, 1e-3, path=mesh_path)
    kw = dict(porosity=0.8, beta=300.0)
    direct = solve_stokes(mesh, facets, BOX, MU, (10.0, 0.0, -9810.0), **kw)
    krylov = solve_stokes(mesh, facets, BOX, MU, (10.0, 0.0, -9810.0), solver="iterative",
                          options_prefix="test_iter_", petsc_options={"ksp_rtol": 1e-12}, **kw)
    du = comm.allreduce(np.abs(direct.velocity.x.array - krylov.velocity.x.array).max(initial=0), op=MPI.MAX)
    scale = comm.allreduce(np.abs(direct.velocity.x.array).max(initial=0), op=MPI.MAX)
    assert du <= 1e-7 * scale
    if comm.Get_rank() == 0:
        print(f"\niterative: {krylov.iterations} iterations, max |du|/|u| = {du / scale:.2e}")


@pytest.mark.slow   # 18 s: 70 Stokes solves; test_vans.py's BDF2 test (convection, moving porosity) is the fast twin
def test_bdf2_is_second_order_in_time(comm, mesh_path):
    """u = A sin(t/tau) z (H - z) is exact in P2, so only the time error is left."""
    import ufl
    from dolfinx import fem

    from fesed.fem.time_stepping import integrate

    rho, A, tau, H, t_end = 1000.0, 1.0, 0.1, BOX[2], 0.2
    mesh, _, facets = column_mesh(comm, BOX, 1e-3, path=mesh_path)
    x = ufl.SpatialCoordinate(mesh)
    prof = x[2] * (H - x[2])
    cos_t, sin_t = fem.Constant(mesh, 0.0), fem.Constant(mesh, 0.0)
    expr = ufl.as_vector([rho * A * cos_t / tau * prof + 2 * MU * A * sin_t, 0, 0])

    def force(t):
        cos_t.value, sin_t.value = np.cos(t / tau), np.sin(t / tau)
        return expr

    errors = {}
    for order in (1, 2):
        errs = []
        for n in (5, 10, 20):
            sol = integrate(mesh, facets, BOX, rho, MU, force, t_end / n, n, order=order)
            mid = evaluate(sol.velocity, np.array([[1e-3, 1e-3, H / 2]]), comm)[0, 0]
            errs.append(abs(mid - A * np.sin(t_end / tau) * H * H / 4))
        errors[order] = errs
    rate = {o: [np.log2(e[i] / e[i + 1]) for i in range(2)] for o, e in errors.items()}
    if comm.Get_rank() == 0:
        print(f"\nBDF errors {errors}, orders {rate}")
    assert min(rate[2]) >= 1.8
    assert 0.8 <= min(rate[1]) and max(rate[1]) <= 1.3


def test_field_xdmf_from_two_ranks_opens_in_paraview(comm, mesh_path, shared_tmp):
    import shutil
    import subprocess

    from fesed.output.xdmf import FieldXDMF
    from tests.test_cli import clean_env

    out = str(shared_tmp("fields"))
    from dolfinx import fem

    from fesed.fem.vans import FluidTerms, VANSSolver

    mesh, _, facets = column_mesh(comm, BOX, 1e-3, path=mesh_path)
    s = VANSSolver(mesh, facets, BOX, FluidTerms(density=1.0, viscosity=MU, porosity=True),
                   source=fem.Constant(mesh, np.array([10.0 * 0.5, 0.0, 0.0])), solver="mumps")
    s.eps.x.array[:] = 0.5                                  # the same parabola as eps = 1
    s.solve()
    w = FieldXDMF(out, mesh)
    for t in (0.0, 1.0):
        s.write(w, t)
    w.close()
    s.destroy()
    comm.Barrier()
    n_vertices = mesh.topology.index_map(0).size_global
    if comm.Get_rank() != 0 or shutil.which("pvpython") is None:
        return
    script = """
from paraview import servermanager
from paraview.simple import XDMFReader
r = XDMFReader(FileNames=['OUT/fluid.xdmf'])
t = list(r.TimestepValues)
r.UpdatePipeline(t[-1])
m = servermanager.Fetch(r)
names, n, umax = set(), 0, None
it = m.NewIterator()
it.InitTraversal()
while not it.IsDoneWithTraversal():
    d = it.GetCurrentDataObject()
    pd = d.GetPointData()
    names |= {pd.GetArrayName(i) for i in range(pd.GetNumberOfArrays())}
    u = pd.GetArray('velocity')
    if u is not None:
        n = d.GetNumberOfPoints()
        umax = max(u.GetTuple3(i)[0] for i in range(u.GetNumberOfTuples()))
    it.GoToNextItem()
print('PV', len(t), n, sorted(names), umax)
""".replace("OUT", out)
    p = subprocess.run(["pvpython", "-c", script], capture_output=True, text=True, env=clean_env(), timeout=180)
    line = [ln for ln in p.stdout.splitlines() if ln.startswith("PV ")]
    assert line, p.stdout + p.stderr
    parts = line[0].split(" ", 3)
    assert int(parts[1]) == 2 and int(parts[2]) == n_vertices
    assert "'pressure'" in parts[3] and "'velocity'" in parts[3] and "'porosity'" in parts[3]
    umax = float(parts[3].rsplit(" ", 1)[1])
    assert umax == pytest.approx(10.0 / (2 * MU) * (BOX[2] / 2) ** 2, rel=0.1)   # vertices near mid-height


def test_momentum_exchange_drags_the_fluid_towards_the_particles(comm, shared_tmp):
    """beta (u - u_p) with a uniform u_p: u = (f/beta + U)(1 - cosh(k(z - H/2))/cosh(kH/2))."""
    import ufl

    eps, H, force, U = 0.7, BOX[2], 5.0, -2e-3
    k = 6.0 / H
    beta = k**2 * eps * MU
    d = str(shared_tmp("exchange"))
    path = column_mesh_file(BOX, 5e-4, (True, True, False), comm, directory=d)
    mesh, _, facets = column_mesh(comm, BOX, 5e-4, path=path)
    sol = solve_stokes(mesh, facets, BOX, MU, (force, 0.0, 0.0), porosity=eps, beta=beta,
                       particle_velocity=(U, 0.0, 0.0))
    x = ufl.SpatialCoordinate(mesh)
    amp = force / beta + U
    exact = ufl.as_vector([amp * (1 - ufl.cosh(k * (x[2] - H / 2)) / np.cosh(k * H / 2)), 0, 0])
    # same mesh as the finest Brinkman level: the same relative error, 5.5e-4
    assert relative_l2(comm, sol.velocity - exact, exact, degree=8) < 1e-3
    with pytest.raises(ValueError, match="needs beta"):
        solve_stokes(mesh, facets, BOX, MU, (force, 0.0, 0.0), particle_velocity=(U, 0.0, 0.0))
