"""Particle <-> mesh kernel exchange (fesed.coupling): weights against brute force, conservation of
solid volume and drag coefficient, exact momentum balance between the phases, consistency
(a uniform field is read back exactly), and 2 ranks against 1."""

import itertools

import numpy as np
import pytest
from mpi4py import MPI

from fesed.coupling import kernel
from fesed.coupling.mesh import MeshCoupling
from fesed.fem.compat import integrals
from fesed.fem.mesh import column_mesh_file
from fesed.fem.vans import FluidTerms, VANSSolver

BOX = (4e-3, 4e-3, 6e-3)
PERIODIC = (True, True, False)
D = 1e-4
RADIUS = 1.2e-3


@pytest.fixture(scope="module")
def mesh_dir(shared_tmp):
    return str(shared_tmp("coupling_meshes"))


def particles(n=150, seed=3):
    """Random particles, some hugging the walls and the periodic faces."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, 1, (n, 3)) * BOX
    x[:10, 2] = rng.uniform(0.5 * D, 2 * D, 10)                     # near the bottom wall
    x[10:20, 2] = BOX[2] - rng.uniform(0.5 * D, 2 * D, 10)          # near the top wall
    x[20:30, 0] = rng.uniform(0, 1e-5, 10)                          # on the periodic faces
    x[30:40, 1] = BOX[1] - rng.uniform(0, 1e-5, 10)
    x[40, :] = (0.0, 0.0, 0.5 * D)                                  # a corner
    v = rng.normal(0, 1e-3, (n, 3))
    gamma = 3 * np.pi * 8.9e-4 * D * rng.uniform(0.5, 2.0, n)
    return x, v, gamma, np.full(n, np.pi / 6 * D**3)


def brute_weights(nodes, x, radius):
    w = np.zeros((len(x), len(nodes)))
    for j, xj in enumerate(x):
        for shift in itertools.product(range(3), repeat=3):
            img = xj.copy()
            for k, s in enumerate(shift):
                if s == 0:
                    continue
                if PERIODIC[k]:
                    img[k] = xj[k] - BOX[k] if s == 1 else xj[k] + BOX[k]
                else:
                    img[k] = -xj[k] if s == 1 else 2 * BOX[k] - xj[k]
            q = np.linalg.norm(nodes - img, axis=1) / radius
            w[j] += np.where(q < 1, (1 - q) ** 4 * (1 + 4 * q), 0.0)
    return w


def test_kernel_pairs_equal_brute_force_with_periodic_and_mirror_images():
    rng = np.random.default_rng(0)
    nodes = rng.uniform(0, 1, (800, 3)) * BOX
    nodes[:50, 0] = 0.0
    nodes[50:100, 2] = 0.0
    x, *_ = particles(60)
    counts, start, order = kernel.node_search(nodes, BOX, RADIUS)
    s, node, w = kernel.kernel_pairs(nodes, counts, start, order, np.array(BOX), np.array(PERIODIC), RADIUS, x)
    got = np.zeros((len(x), len(nodes)))
    for j in range(len(x)):
        np.add.at(got[j], node[s[j]:s[j + 1]], w[s[j]:s[j + 1]])
    assert np.abs(got - brute_weights(nodes, x, RADIUS)).max() < 1e-14


def coupled(comm, directory, h=1e-3):
    from fesed.fem.compat import read_gmsh

    path = column_mesh_file(BOX, h, PERIODIC, MPI.COMM_WORLD, directory=directory)
    mesh, _, facets = read_gmsh(path, comm)
    terms = FluidTerms(density=1000.0, viscosity=8.9e-4, porosity=True, exchange=True)
    fluid = VANSSolver(mesh, facets, BOX, terms, solver="mumps", options_prefix="coupling_test_")
    return fluid, MeshCoupling(fluid, BOX, PERIODIC, RADIUS)


def smooth_fields(fluid):
    k = 2 * np.pi / BOX[0]
    fluid.u.interpolate(lambda X: np.vstack([1e-3 * np.sin(k * X[0]) * X[2] / BOX[2],
                                             2e-3 * np.cos(k * X[1]),
                                             -1e-3 * np.sin(np.pi * X[2] / BOX[2])]))
    fluid.p.interpolate(lambda X: 9810.0 * (BOX[2] - X[2]) + 5.0 * np.sin(k * X[0]))


def exchange(comm, directory):
    fluid, c = coupled(comm, directory)
    out = measure(fluid, c, *particles())
    fluid.destroy()
    return out


def share(comm, n):
    """This rank's particles of n: every P-th, a split aligned with neither the DEM's slabs nor
    the mesh's, so that the routing carries most of them to another rank."""
    return np.arange(n) % comm.Get_size() == comm.Get_rank()


def in_order(comm, mine, values):
    """Per-particle values of every rank's share, back in the order of all n particles."""
    index = np.concatenate(comm.allgather(np.flatnonzero(mine)))
    out = np.concatenate(comm.allgather(np.asarray(values)))
    return out[np.argsort(index)]


def measure(fluid, c, x, v, gamma, vol):
    """Deposit the particles (each rank its share), then read smooth, uniform and linear fields
    back: the sums and forces the conservation and balance tests compare (shared with the cell
    scheme's tests)."""
    comm = fluid.comm
    sums = (vol.sum(), gamma.sum(), gamma @ v)
    mine = share(comm, len(x))
    x, v, gamma, vol = x[mine], v[mine], gamma[mine], vol[mine]
    c.locate(x)
    deposited = c.project(vol, gamma, v)
    smooth_fields(fluid)
    u_bar, eps_bar, gradp = c.sample()
    total = lambda a: comm.allreduce(np.asarray(a))          # noqa: E731
    solid, beta, *rest = integrals(comm, [1.0 - fluid.eps, fluid.beta, *(fluid.particle_momentum[k] for k in range(3)),
                                          *((1.0 - fluid.eps) * fluid.p.dx(k) for k in range(3))])
    out = dict(solid=solid, deposited=deposited, beta=beta, momentum=np.array(rest[:3]),
               drag_particles=total(np.sum(gamma[:, None] * (u_bar - v), axis=0)), drag_fluid=c.fluid_exchange(),
               pressure_particles=total(np.sum(vol[:, None] * gradp, axis=0)),
               pressure_fluid=np.array(rest[3:]),
               u_bar=in_order(comm, mine, u_bar), eps_bar=in_order(comm, mine, eps_bar),
               gradp=in_order(comm, mine, gradp), sums=sums, records=c.router.records)
    fluid.u.x.array[:] = np.tile([1e-3, -2e-3, 3e-3], len(fluid.u.x.array) // 3)
    fluid.p.interpolate(lambda X: 9810.0 * (BOX[2] - X[2]) + 7.0 * X[0])
    u_uniform, _, gradp_linear = c.sample()
    out["u_uniform"], out["gradp_linear"] = in_order(comm, mine, u_uniform), in_order(comm, mine, gradp_linear)
    return out


@pytest.fixture(scope="module")
def world(comm, mesh_dir):
    return exchange(comm, mesh_dir)


def assert_conserved(world):
    """Solid volume, sum gamma and sum gamma v on the mesh equal the particles' (1e-10)."""
    vol, gam, mom = world["sums"]
    assert abs(world["solid"] - vol) <= 1e-10 * vol
    assert abs(world["deposited"] - vol) <= 1e-10 * vol
    assert abs(world["beta"] - gam) <= 1e-10 * gam
    assert np.abs(world["momentum"] - mom).max() <= 1e-10 * np.abs(mom).max()


def assert_balanced(world):
    """Drag on particles = -drag on fluid; pressure forces partition -int grad p (1e-10)."""
    scale = np.abs(world["drag_particles"]).max()
    assert np.abs(world["drag_particles"] + world["drag_fluid"]).max() <= 1e-10 * scale
    scale = np.abs(world["pressure_particles"]).max()
    assert np.abs(world["pressure_particles"] - world["pressure_fluid"]).max() <= 1e-10 * scale


def assert_exact_read_back(world):
    """A uniform velocity and a linear pressure come back exactly."""
    assert np.abs(world["u_uniform"] - [1e-3, -2e-3, 3e-3]).max() <= 1e-12 * 3e-3
    assert np.abs(world["gradp_linear"] - [7.0, 0.0, -9810.0]).max() <= 1e-10 * 9810.0


def assert_same_exchange(world, alone):
    """The read-back of 2 ranks equals 1 rank's to 1e-12."""
    for key in ("u_bar", "gradp", "eps_bar", "drag_fluid"):
        a, b = np.asarray(world[key]), np.asarray(alone[key])
        assert np.abs(a - b).max() <= 1e-12 * max(np.abs(b).max(), 1e-300), key


def test_deposit_conserves_solid_volume_drag_coefficient_and_momentum(world):
    assert_conserved(world)


def test_drag_on_particles_is_minus_drag_on_fluid_and_pressure_forces_partition(world):
    assert_balanced(world)


def test_uniform_velocity_and_linear_pressure_are_read_back_exactly(world):
    assert_exact_read_back(world)
    assert np.all(world["eps_bar"] < 1.0) and np.all(world["eps_bar"] > 0.99)


def test_two_ranks_equal_one_rank(comm, mesh_dir, world):
    if comm.Get_size() == 1:
        pytest.skip("needs 2 ranks")
    assert_same_exchange(world, exchange(MPI.COMM_SELF, mesh_dir))


def test_a_kernel_that_reaches_no_node_is_an_error(comm, mesh_dir):
    fluid, _ = coupled(comm, mesh_dir)
    c = MeshCoupling(fluid, BOX, PERIODIC, 1e-5)
    with pytest.raises(ValueError, match="reaches no mesh node"):
        c.locate(np.array([[1.234e-3, 2.345e-3, 3.456e-3]]))
    fluid.destroy()


def test_router_sends_a_particle_only_to_the_ranks_it_reaches(comm):
    """Slabs along z: a rank holds exactly the particles within the reach of its slab (counted
    by brute force over every rank's particles), and sums come back to their owners."""
    from fesed.coupling.routing import Router

    p, r = comm.Get_size(), comm.Get_rank()
    reach = np.array([1e-4, 1e-4, 3e-4])
    lo, hi = np.array([0.0, 0.0, r * BOX[2] / p]), np.array([BOX[0], BOX[1], (r + 1) * BOX[2] / p])
    router = Router(comm, lo, hi, reach, BOX, PERIODIC)
    x = np.random.default_rng(11 + r).uniform(0, 1, (400, 3)) * BOX
    records = router.route(x)
    everyone = np.concatenate(comm.allgather(x))
    near = (everyone[:, 2] >= lo[2] - reach[2]) & (everyone[:, 2] <= hi[2] + reach[2])
    assert len(records) == router.records == int(near.sum())
    assert np.array_equal(np.sort(records[:, 2]), np.sort(everyone[near, 2]))
    reached = router.backward(np.ones(len(records)))
    want = sum(((x[:, 2] >= q * BOX[2] / p - reach[2]) & (x[:, 2] <= (q + 1) * BOX[2] / p + reach[2])).astype(float)
               for q in range(p))
    assert np.array_equal(reached, want)
    assert np.array_equal(router.backward(router.forward(x)), x * want[:, None])
