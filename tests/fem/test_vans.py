"""Volume-averaged NS (fesed.fem.vans): manufactured solutions with variable porosity, models A
and B, the d(eps)/dt source, convection in time, free-slip top, solver behaviour, ranks."""

import numpy as np
import pytest
from mpi4py import MPI

from fesed.fem.compat import evaluate, integrals
from fesed.fem.mesh import column_mesh, column_mesh_file
from fesed.fem.vans import FluidTerms, VANSSolver

from fesed.verification.manufactured import BOX, KZ, MU, RHO, TIGHT, manufactured, porosity_field


@pytest.fixture(scope="module")
def mesh_dir(shared_tmp):
    return str(shared_tmp("vans_meshes"))


def load(comm, h, directory):
    path = column_mesh_file(BOX, h, (True, True, False), comm, directory=directory)
    return column_mesh(comm, BOX, h, path=path)


# model A with Picard convection takes 27 s on 2 ranks (3.58, 2.35, 2.40): slow; the
# default run keeps model B here and convection in the BDF2 test with moving porosity below
@pytest.mark.parametrize("model, convection", [pytest.param("A", "picard", marks=pytest.mark.slow), ("B", "none")])
def test_manufactured_solution_with_variable_porosity_converges_at_taylor_hood_orders(comm, mesh_dir, model,
                                                                                      convection):
    rows = []
    for h in (5e-4, 4e-4, 3.333e-4):          # structured: the same meshes from every gmsh version
        path = column_mesh_file(BOX, h, (True, True, False), comm, directory=mesh_dir, kind="structured")
        mesh, _, facets = column_mesh(comm, BOX, h, path=path, kind="structured")
        rows.append(manufactured(comm, mesh, facets, model, convection))
    # the order is the least-squares slope over the three meshes, err ~ dofs^(-k/3) (model B:
    # measured 3.49, 2.26, 2.45 at 22.7k-72.6k dofs; the unstructured meshes of 37k-135k dofs gave
    # 2.85, 1.86, 2.36 at twice the cost)
    log_dofs = np.log([r["dofs"] for r in rows])
    order = {key: -3 * np.polyfit(log_dofs, np.log([r[key] for r in rows]), 1)[0] for key in ("u", "h1", "p")}
    if comm.Get_rank() == 0:
        print(f"\nMMS model {model}, convection {convection}: dofs {[r['dofs'] for r in rows]}")
        for key in ("u", "h1", "p"):
            print(f"  {key}: errors {['%.3e' % r[key] for r in rows]}, fitted order {order[key]:.2f}")
        print(f"  Picard sweeps {[r['picard'] for r in rows]}, Krylov iterations {[r['iterations'] for r in rows]}")
    assert order["u"] >= 2.8                      # P2 velocity, L2: 3 asymptotically
    assert order["h1"] >= 1.8                     # P2 velocity, H1: 2
    assert order["p"] >= 1.8                      # P1 pressure, L2: 2


def test_direct_and_iterative_agree_on_the_manufactured_problem(comm, mesh_dir):
    mesh, _, facets = load(comm, 1e-3, mesh_dir)
    direct = manufactured(comm, mesh, facets, "A", "picard", solver="mumps")
    krylov = manufactured(comm, mesh, facets, "A", "picard", solver="iterative")
    for key in ("u", "h1", "p"):
        assert krylov[key] == pytest.approx(direct[key], rel=1e-6)


@pytest.mark.parametrize("model", ["A", "B"])
def test_hydrostatics_with_variable_porosity(comm, mesh_dir, model):
    """Model A with gravity: eps grad p = eps rho g, so grad p = rho g for any eps;
    model B with the mixture weight rho g written as a source: grad p = rho g."""
    from dolfinx import fem

    mesh, _, facets = load(comm, 1e-3, mesh_dir)
    rho_g = RHO * 9.81
    terms = FluidTerms(density=RHO, viscosity=MU, model=model, porosity=True)
    kw = dict(gravity=(0.0, 0.0, -9.81)) if model == "A" else dict(source=fem.Constant(mesh, np.array([0, 0, -rho_g])))
    s = VANSSolver(mesh, facets, BOX, terms, solver="mumps", **kw)
    s.eps.interpolate(porosity_field)
    s.solve()
    assert comm.allreduce(np.abs(s.u.x.array).max(initial=0.0), op=MPI.MAX) <= 1e-10
    pts = np.array([[1e-3, 2e-3, 1e-3], [1e-3, 2e-3, 5e-3], [2.5e-3, 0.3e-3, 3e-3], [2.5e-3, 0.3e-3, 4e-3]])
    p = evaluate(s.p, pts, comm)[:, 0]
    assert (p[0] - p[1]) / 4e-3 == pytest.approx(rho_g, rel=1e-8)
    assert (p[2] - p[3]) / 1e-3 == pytest.approx(rho_g, rel=1e-8)
    s.destroy()


def test_free_slip_top_gives_the_half_channel_parabola(comm, mesh_dir):
    """No-slip bottom, free-slip top: u = f z (2H - z) / (2 mu), in P2, so exact."""
    import ufl
    from dolfinx import fem

    mesh, _, facets = load(comm, 1e-3, mesh_dir)
    f, H = 10.0, BOX[2]
    terms = FluidTerms(density=RHO, viscosity=MU, top="free-slip")
    s = VANSSolver(mesh, facets, BOX, terms, source=fem.Constant(mesh, np.array([f, 0.0, 0.0])), solver="mumps")
    s.solve()
    x = ufl.SpatialCoordinate(mesh)
    exact = ufl.as_vector([f / (2 * MU) * x[2] * (2 * H - x[2]), 0, 0])
    err, ref = np.sqrt(integrals(comm, [ufl.inner(s.u - exact, s.u - exact), ufl.inner(exact, exact)], degree=8))
    assert err <= 1e-8 * ref
    s.destroy()


def test_uniform_porosity_change_is_made_solvable_by_the_mean_free_source(comm, mesh_dir):
    """eps falling uniformly in a closed box has no solution (the box cannot lose fluid
    volume); the mean-free source is zero and the fluid stays at rest, to round-off."""
    mesh, _, facets = load(comm, 1e-3, mesh_dir)
    terms = FluidTerms(density=RHO, viscosity=MU, inertia=True, porosity=True, porosity_source=True)
    s = VANSSolver(mesh, facets, BOX, terms, gravity=(0, 0, -9.81), solver="iterative", petsc_options=TIGHT)
    s.eps.x.array[:] = 0.8
    s.start_porosity()
    for k in range(3):
        s.eps.x.array[:] = 0.8 - 0.01 * (k + 1)
        s.step(1e-3)
    assert comm.allreduce(np.abs(s.u.x.array).max(initial=0.0), op=MPI.MAX) <= 1e-10       # the hydrostatic bound; the Krylov solver leaves 1.4e-11
    s.destroy()


def moving_layer(mesh, s, t, V, A=0.4, zc=3e-3, sigma=0.8e-3):
    """eps(z, t) = 1 - A exp(-((z - zc - V t)/sigma)^2): a porous layer moving at V [m/s]."""
    s.eps.interpolate(lambda X: 1 - A * np.exp(-(((X[2] - zc - V * t) / sigma) ** 2)))


@pytest.mark.slow   # 25 s; tests/coupling/test_cells.py moves a slab fast
def test_moving_porous_layer_displaces_the_fluid(comm, mesh_dir):
    """Continuity d(eps)/dt + d(eps w)/dz = 0 with eps(z - Vt): eps w = V (eps - 1), so the
    fluid rises through a settling layer at w = V (eps - 1)/eps (at its centre V A/(A - 1)).
    The porosity is a P1 field, so the error falls as h^2 (measured: 9.5 %, 5.2 %, 2.7 % of the
    peak at h = 0.5, 0.35, 0.25 mm; the time error is below 0.1 %)."""
    V, A, zc, dt, n = -1e-3, 0.4, 3e-3, 0.02, 5
    errors, w = [], {}
    for h in (5e-4, 3.5e-4):
        mesh, _, facets = load(comm, h, mesh_dir)
        terms = FluidTerms(density=RHO, viscosity=MU, inertia=True, porosity=True, porosity_source=True)
        s = VANSSolver(mesh, facets, BOX, terms, solver="iterative", petsc_options=TIGHT)
        moving_layer(mesh, s, 0.0, V, A, zc)
        s.start_porosity()
        for k in range(n):
            moving_layer(mesh, s, (k + 1) * dt, V, A, zc)
            s.step(dt)
        t = n * dt
        z = np.linspace(0.5e-3, 5.5e-3, 21)
        xy = np.random.default_rng(3).uniform(0.2e-3, 3.8e-3, (6, 2))
        pts = np.array([[x, y, zz] for zz in z for x, y in xy])
        w = evaluate(s.u, pts, comm)[:, 2].reshape(len(z), len(xy)).mean(axis=1)
        eps = 1 - A * np.exp(-(((z - zc - V * t) / 0.8e-3) ** 2))
        peak = V * A / (A - 1)
        errors.append(np.abs(w - V * (eps - 1) / eps).max() / peak)
        s.destroy()
    order = np.log(errors[0] / errors[1]) / np.log(5e-4 / 3.5e-4)
    if comm.Get_rank() == 0:
        print(f"\ndisplaced fluid: max error / peak {errors}, order {order:.2f}")
    assert order >= 1.5
    assert errors[1] <= 0.06


def test_bdf2_with_convection_and_moving_porosity_is_second_order(comm, mesh_dir):
    """Self-convergence in time on one mesh (the spatial error cancels; |u_n - u_2n| for n = 8, 16, 32): a settling porous layer
    (d(eps)/dt source, w varying in z, so (u . grad) u != 0) and an oscillating horizontal
    force; Oseen convection with the BDF2 extrapolation 2u^n - u^(n-1)."""
    import ufl
    from dolfinx import fem

    mesh, _, facets = load(comm, 1e-3, mesh_dir)
    T, V = 0.04, -1e-2                          # the layer moves 0.4 mm; w up to 0.7 cm/s, Re ~ 8
    amp = fem.Constant(mesh, 0.0)
    x = ufl.SpatialCoordinate(mesh)

    def run(n):
        terms = FluidTerms(density=RHO, viscosity=MU, inertia=True, bdf_order=2, convection="oseen",
                           porosity=True, porosity_source=True)
        force = amp * ufl.as_vector([200.0 * ufl.sin(KZ * x[2]), 0, 0])
        s = VANSSolver(mesh, facets, BOX, terms, source=force, solver="iterative", petsc_options=TIGHT)
        moving_layer(mesh, s, 0.0, V)
        s.start_porosity()
        for k in range(n):
            t = (k + 1) * T / n
            amp.value = np.sin(np.pi * t / T)
            moving_layer(mesh, s, t, V)
            s.step(T / n)
        u = fem.Function(s.V)
        u.x.array[:] = s.u.x.array
        s.destroy()
        return u

    runs = [run(n) for n in (8, 16, 32, 64)]
    scale, *diffs = np.sqrt(integrals(comm, [ufl.inner(runs[-1], runs[-1]),
                                             *(ufl.inner(a - b, a - b) for a, b in zip(runs, runs[1:]))], degree=8))
    errors = [d / scale for d in diffs]
    orders = [np.log2(errors[i] / errors[i + 1]) for i in range(2)]
    if comm.Get_rank() == 0:
        print(f"\nBDF2 + Oseen + d(eps)/dt: errors {['%.2e' % e for e in errors]}, orders {orders}")
    assert min(orders) >= 1.8


def test_iterations_stay_level_under_refinement(comm, mesh_dir):
    """FGMRES + Schur fieldsplit + BoomerAMG on a time step with every term: iteration count
    at 3.6k, 9.5k and 21k dofs."""
    its = []
    for h in (1e-3, 7e-4, 5e-4):
        mesh, _, facets = load(comm, h, mesh_dir)
        terms = FluidTerms(density=RHO, viscosity=MU, inertia=True, convection="oseen", porosity=True,
                           exchange=True)
        s = VANSSolver(mesh, facets, BOX, terms, gravity=(0, 0, -9.81), solver="iterative")
        s.eps.interpolate(porosity_field)
        s.beta.x.array[:] = 1e4
        s.start_porosity()
        s.set_particle_velocity((0.0, 0.0, -1e-3))
        s.step(1e-3)
        its.append(s.step(1e-3).iterations)
        s.destroy()
    if comm.Get_rank() == 0:
        print(f"\niterations per solve {its}")
    assert max(its) <= 1.3 * min(its) + 1


def kept_preconditioner_run(comm, mesh_dir, n, options=None, change=None):
    """(StepInfos, u, p) of n BDF2 + Oseen steps through a moving porous layer with exchange;
    ``change(s, k)`` may alter the solver before step k."""
    mesh, _, facets = load(comm, 1e-3, mesh_dir)
    terms = FluidTerms(density=RHO, viscosity=MU, inertia=True, bdf_order=2, convection="oseen",
                       porosity=True, exchange=True, porosity_source=True)
    s = VANSSolver(mesh, facets, BOX, terms, gravity=(0, 0, -9.81), solver="iterative",
                   petsc_options=options or TIGHT)
    moving_layer(mesh, s, 0.0, -1e-2)
    s.start_porosity()
    s.beta.x.array[:] = 1e4
    s.set_particle_velocity((0.0, 0.0, -1e-3))
    infos = []
    for k in range(n):
        if change is not None:
            change(s, k)
        moving_layer(mesh, s, (k + 1) * 2e-3, -1e-2)
        infos.append(s.step(2e-3))
    out = infos, s.u.x.array.copy(), s.p.x.array.copy()
    s.destroy()
    return out


def test_a_kept_preconditioner_gives_the_solution_of_a_fresh_one(comm, mesh_dir, monkeypatch):
    """PC_REUSE: the steps that keep the last preconditioner converge to the same tolerance, so
    the run equals one that sets it up at every solve (both at rtol 1e-12: 1e-9 apart)."""
    from fesed.fem import vans

    kept, u, p = kept_preconditioner_run(comm, mesh_dir, 12)
    monkeypatch.setitem(vans.PC_REUSE, "age", 0)
    fresh, u0, p0 = kept_preconditioner_run(comm, mesh_dir, 12)
    setups = [i.setups for i in kept]
    if comm.Get_rank() == 0:
        print(f"\nset-ups per step {setups}, iterations kept {[i.iterations for i in kept]}, "
              f"fresh {[i.iterations for i in fresh]}")
    assert [i.setups for i in fresh] == [1] * 12
    assert setups[:2] == [1, 1] and sum(setups) <= 4          # BDF1, BDF2, then at most age 10
    scale = comm.allreduce(np.abs(u0).max(), op=MPI.MAX)
    assert comm.allreduce(np.abs(u - u0).max(), op=MPI.MAX) <= 1e-9 * scale
    dp, dp0 = p - p.mean(), p0 - p0.mean()
    assert comm.allreduce(np.abs(dp - dp0).max(), op=MPI.MAX) <= 1e-9 * comm.allreduce(np.abs(dp0).max(), op=MPI.MAX)


def test_the_preconditioner_is_set_up_after_a_checkpoint_and_when_a_kept_one_fails(comm, mesh_dir):
    """A checkpoint makes the next solve set it up (as a resumed run does); a kept one that does
    not converge within PC_REUSE's limit is set up again and the solve repeated."""
    from fesed.fem.vans import PC_REUSE

    def change(s, k):
        if k == 4:
            s.checkpoint_state()
        if k == 7:                          # the drag 1000x: the kept one took 437 iterations
            s.beta.x.array[:] = 1e7
    infos, _, _ = kept_preconditioner_run(comm, mesh_dir, 9, {"ksp_rtol": 1e-10}, change)
    setups, its = [i.setups for i in infos], [i.iterations for i in infos]
    if comm.Get_rank() == 0:
        print(f"\nset-ups per step {setups}, iterations {its}")
    assert setups[:7] == [1, 1, 0, 0, 1, 0, 0]
    tried = int(PC_REUSE["limit"] * its[4]) + 5         # the kept one's try, counted in the step's
    assert setups[7] == 1 and setups[8] == 0 and its[7] > tried
    assert its[7] - tried <= 2 * its[6]                  # then a fresh set-up solves as usual


def test_vans_two_ranks_equal_one_rank(comm, mesh_dir):
    def solve(c):
        mesh, _, facets = load(c, 1e-3, mesh_dir)
        terms = FluidTerms(density=RHO, viscosity=MU, inertia=True, convection="picard", porosity=True,
                           exchange=True, porosity_source=True)
        s = VANSSolver(mesh, facets, BOX, terms, gravity=(0, 0, -9.81), solver="mumps",
                       options_prefix=f"ranks{c.Get_size()}_")
        moving_layer(mesh, s, 0.0, -1e-2)
        s.start_porosity()
        s.beta.x.array[:] = 1e3
        s.set_particle_velocity((1e-3, 0.0, -1e-3))
        for k in range(2):
            moving_layer(mesh, s, (k + 1) * 1e-2, -1e-2)
            s.step(1e-2)
        pts = np.random.default_rng(5).uniform(0, 1, (40, 3)) * np.asarray(BOX)
        vals = evaluate(s.u, pts, c), evaluate(s.p, pts, c)
        s.destroy()
        return vals

    (up, pp), (us, ps) = solve(comm), solve(MPI.COMM_SELF)
    assert np.abs(up - us).max() <= 1e-8 * np.abs(us).max()
    dp = (pp - pp.mean()) - (ps - ps.mean())
    assert np.abs(dp).max() <= 1e-8 * np.abs(ps - ps.mean()).max()


@pytest.mark.parametrize("key, value, match", [
    ("model", "C", "model"), ("convection", "upwind", "convection"), ("bdf_order", 3, "bdf_order"),
    ("top", "open", "top"), ("density", 0.0, "density"), ("viscosity", -1.0, "viscosity"),
])
def test_fluid_terms_reject_bad_values_by_name(key, value, match):
    with pytest.raises(ValueError, match=f"FluidTerms.{match} = "):
        FluidTerms(**{"density": RHO, "viscosity": MU, key: value})


def test_terms_that_need_others_say_so():
    with pytest.raises(ValueError, match="inertia"):
        FluidTerms(density=RHO, viscosity=MU, convection="oseen")
    with pytest.raises(ValueError, match="porosity_source"):
        FluidTerms(density=RHO, viscosity=MU, inertia=True, porosity_source=True)


def test_fully_periodic_shear_wave_and_the_mean_pressure_gradient(comm, mesh_dir):
    """Periodic in x, y and z (no walls): one BDF1 step from rest with the body force
    f = F sin(k z) x gives u_x = F sin(k z) / (rho/dt + mu k^2) exactly in the continuum; the
    P2 velocity converges at order 3 in L2 (measured 3.0e-3, 9.6e-4, 4.2e-4 relative at
    h = 0.5, 0.35, 0.25 mm: order 3.2, then 2.4 on the last, unstructured, pair), and is
    periodic in z to round-off. Gravity is carried by the mean pressure gradient G = rho g:
    without G the wall-less fluid falls freely, w = -g dt after the step, exactly (a uniform
    field is in P2), on top of the same wave."""
    import ufl

    box, F, dt = (2e-3, 2e-3, 4e-3), 50.0, 0.05
    k = 2 * np.pi / box[2]
    amp = F / (RHO / dt + MU * k**2)
    errors, w = [], {}
    for h in (5e-4, 3.5e-4):
        path = column_mesh_file(box, h, (True, True, True), comm, directory=mesh_dir)
        mesh, _, facets = column_mesh(comm, box, h, (True, True, True), path=path)
        x = ufl.SpatialCoordinate(mesh)
        terms = FluidTerms(density=RHO, viscosity=MU, inertia=True, bdf_order=1, periodic=(True, True, True))
        for G in ((0, 0, 0), (0, 0, -RHO * 9.81)) if h == 5e-4 else ((0, 0, -RHO * 9.81),):
            s = VANSSolver(mesh, facets, box, terms, solver="mumps", options_prefix="periodic_z_",
                           source=ufl.as_vector([F * ufl.sin(k * x[2]), 0, 0]), gravity=(0, 0, -9.81),
                           mean_pressure_gradient=G)
            s.step(dt)
            w[G[2]] = s.u.x.array.reshape(-1, 3)[:, 2].copy()
            if G[2] == 0:
                s.destroy()
        exact = ufl.as_vector([amp * ufl.sin(k * x[2]), 0, 0])
        err, ref = np.sqrt(integrals(comm, [ufl.inner(s.u - exact, s.u - exact), ufl.inner(exact, exact)], degree=8))
        errors.append(err / ref)
        pts = np.array([[0.3e-3, 1.1e-3, 0.0], [1.7e-3, 0.4e-3, 0.0]])
        bottom, top = evaluate(s.u, pts, comm), evaluate(s.u, pts + [0, 0, box[2]], comm)
        assert np.abs(bottom - top).max() <= 1e-10 * amp
        if h == 5e-4:
            assert np.abs(w[0.0] - w[-RHO * 9.81] + 9.81 * dt).max() <= 1e-8 * 9.81 * dt
        s.destroy()
    assert np.log(errors[0] / errors[1]) / np.log(5e-4 / 3.5e-4) >= 2.8
    assert errors[1] <= 1.5e-3


def action_mismatch(comm, s):
    """|A x - A_full x| / |A_full x| for a random x: the solver's operator against a fresh assembly
    of its whole form with dolfinx's full cell-wise pattern."""
    import dolfinx_mpc

    full = dolfinx_mpc.assemble_matrix(s._a, s.mpc, bcs=s.bcs, diagval=s._diagval)
    x = full.createVecRight()
    x.setArray(np.random.default_rng(comm.Get_rank()).uniform(-1, 1, x.getLocalSize()))
    y_full, y = full.createVecLeft(), s.A.createVecLeft()
    full.mult(x, y_full)
    s.A.mult(x, y)
    y.axpy(-1.0, y_full)
    ratio = y.norm() / y_full.norm()
    for m in (full, x, y, y_full):
        m.destroy()
    return ratio


def test_the_operator_keeps_only_the_couplings_the_equations_have(comm, mesh_dir):
    """The assembled operator drops the couplings between different velocity components
    (VANSSolver._component_pattern): after steps with a moving porosity, drag and Oseen
    convection it acts on random vectors as the operator with dolfinx's full cell-wise pattern
    (to 1e-13), with under half its non-zeros; a term that couples components (the transposed
    gradient) is refused by name."""
    import dolfinx_mpc
    import ufl
    from dolfinx import fem

    mesh, _, facets = load(comm, 1e-3, mesh_dir)
    terms = FluidTerms(density=RHO, viscosity=MU, inertia=True, convection="oseen", porosity=True,
                       exchange=True, porosity_source=True)
    s = VANSSolver(mesh, facets, BOX, terms, gravity=(0, 0, -9.81), options_prefix="pattern_")
    s.beta.x.array[:] = 1e3
    s.set_particle_velocity((1e-3, 0.0, -1e-3))
    for k in range(2):
        moving_layer(mesh, s, (k + 1) * 1e-2, -1e-2)
        s.step(1e-2)
    total, kept = s.pattern_nonzeros
    assert kept < 0.5 * total
    assert action_mismatch(comm, s) <= 1e-13
    u, v = ufl.TrialFunctions(s.W)[0], ufl.TestFunctions(s.W)[0]
    coupled = dolfinx_mpc.assemble_matrix(fem.form(ufl.inner(ufl.grad(u).T, ufl.grad(v)) * ufl.dx), s.mpc, bcs=s.bcs)
    with pytest.raises(RuntimeError, match="couples velocity components"):
        s._component_pattern(coupled)
    s.destroy()


def test_explicit_convection_assembles_the_operator_where_the_particles_are(comm, mesh_dir):
    """convection = "explicit": the operator is the base a(1, 0) plus the increment over the
    cells where eps or beta differ from 1 and 0 (a compact porous blob with drag here, 38 % of
    the cells); after two steps (BDF1, then BDF2, so the base is reassembled) it acts on random
    vectors as the full assembly does (to 1e-13), and the step's solution matches the Oseen
    solver's within the time error of convection (the flows here are slow)."""
    mesh, _, facets = load(comm, 1e-3, mesh_dir)

    def blob(X):
        r = np.sqrt((X[0] - 2e-3) ** 2 + (X[1] - 2e-3) ** 2 + (X[2] - 3e-3) ** 2)
        return 0.4 * np.maximum(0.0, 1.0 - r / 1.5e-3)

    solvers = {}
    for convection in ("explicit", "oseen"):
        terms = FluidTerms(density=RHO, viscosity=MU, inertia=True, convection=convection, porosity=True,
                           exchange=True, porosity_source=True)
        s = VANSSolver(mesh, facets, BOX, terms, gravity=(0, 0, -9.81), options_prefix=f"inc_{convection}_")
        s.eps.interpolate(lambda X: 1.0 - blob(X))
        s.start_porosity()
        s.beta.interpolate(lambda X: 1e4 * blob(X))
        s.set_particle_velocity((0.0, 0.0, -1e-3))
        for k in range(2):
            s.step(1e-3)
        solvers[convection] = s
    s = solvers["explicit"]
    cells = comm.allreduce(int(np.sum(s._increment["cells"] < mesh.topology.index_map(3).size_local)))
    assert 0 < cells < s.INCREMENT_SHARE * mesh.topology.index_map(3).size_global
    assert action_mismatch(comm, s) <= 1e-13
    du = np.abs(s.u.x.array - solvers["oseen"].u.x.array).max() / np.abs(solvers["oseen"].u.x.array).max()
    assert comm.allreduce(du, op=MPI.MAX) < 1e-3
    for solver in solvers.values():
        solver.destroy()
