"""Particle <-> mesh kernel exchange (fesed.coupling): weights against brute force, conservation of
solid volume and drag coefficient, exact momentum balance between the phases, consistency
(a uniform field is read back exactly), and 2 ranks against 1."""

import itertools

import numpy as np
import pytest
from mpi4py import MPI

from fesed.coupling import kernel
from fesed.coupling.mesh import MeshCoupling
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


def measure(fluid, c, x, v, gamma, vol):
    """Deposit the particles, then read smooth, uniform and linear fields back: the sums and
    forces the conservation and balance tests compare (shared with the cell scheme's tests)."""
    c.locate(x)
    deposited = c.project(vol, gamma, v)
    smooth_fields(fluid)
    u_bar, eps_bar, gradp = c.sample()
    out = dict(solid=c.integral(1.0 - fluid.eps), deposited=deposited, beta=c.integral(fluid.beta),
               momentum=np.array([c.integral(fluid.particle_momentum[k]) for k in range(3)]),
               drag_particles=np.sum(gamma[:, None] * (u_bar - v), axis=0), drag_fluid=c.fluid_exchange(),
               pressure_particles=np.sum(vol[:, None] * gradp, axis=0),
               pressure_fluid=np.array([c.integral((1.0 - fluid.eps) * fluid.p.dx(k)) for k in range(3)]),
               u_bar=u_bar, eps_bar=eps_bar, gradp=gradp, sums=(vol.sum(), gamma.sum(), gamma @ v))
    fluid.u.x.array[:] = np.tile([1e-3, -2e-3, 3e-3], len(fluid.u.x.array) // 3)
    fluid.p.interpolate(lambda X: 9810.0 * (BOX[2] - X[2]) + 7.0 * X[0])
    out["u_uniform"], _, out["gradp_linear"] = c.sample()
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
