"""The fluid operator's own assembler (fesed.fem.assembly) against dolfinx_mpc's, entry by entry,
for every kind of wall, periodicity and term the column has, at random coefficient fields."""

import numpy as np
import pytest

from fesed.fem.mesh import column_mesh, column_mesh_file
from fesed.fem.vans import FluidTerms, VANSSolver

BOX = (1.0e-3, 1.0e-3, 1.5e-3)


@pytest.fixture(scope="module")
def meshes(comm, shared_tmp):
    out = {}
    for periodic in ((True, True, False), (True, True, True)):
        path = column_mesh_file(BOX, 3e-4, periodic, comm, directory=str(shared_tmp("assembly_meshes")))
        out[periodic] = column_mesh(comm, BOX, 3e-4, periodic=periodic, path=path)
    return out


def randomise(fluid, seed):
    """Random eps (0.4-1), beta, advecting velocity and particle velocity; the same field on
    any number of ranks (a function of the dof's position)."""
    def field(space, k):
        x = space.tabulate_dof_coordinates()
        return 0.5 + 0.5 * np.abs(np.sin(seed * 37.1 * x[:, 0] / BOX[0] + 13.3 * k * x[:, 1] / BOX[1]
                                         + 7.7 * x[:, 2] / BOX[2] + k))

    fluid.eps.x.array[:] = 0.4 + 0.6 * field(fluid.eps.function_space, 1)
    fluid.beta.x.array[:] = 1e5 * field(fluid.beta.function_space, 2)
    bs = fluid.u.function_space.dofmap.index_map_bs
    adv = np.repeat(field(fluid.u.function_space, 3), bs) - 1.0
    fluid._u_adv.x.array[:] = 1e-2 * adv
    fluid._inv_dt.value = 1e3


CASES = {
    "no-slip walls, Oseen": dict(terms=dict(inertia=True, convection="oseen", porosity=True, exchange=True),
                                 periodic=(True, True, False)),
    "free-slip top, model B": dict(terms=dict(inertia=True, model="B", porosity=True, exchange=True,
                                              top="free-slip"), periodic=(True, True, False)),
    "inlet and outlet": dict(terms=dict(porosity=True, exchange=True, bottom="inlet", top="outlet"),
                             periodic=(True, True, False)),
    "periodic in z": dict(terms=dict(inertia=True, convection="oseen", porosity=True, exchange=True,
                                     periodic=(True, True, True)), periodic=(True, True, True)),
}


@pytest.mark.parametrize("name", list(CASES))
def test_pattern_assembly_equals_dolfinx_mpc(comm, meshes, name):
    """Every entry of the operator equal to dolfinx_mpc's to rounding (1e-13 of the largest),
    on the slave, master, Dirichlet and ghost rows as elsewhere."""
    import dolfinx_mpc

    case = CASES[name]
    mesh, _, facets = meshes[case["periodic"]]
    extra = {"mean_pressure_gradient": (0.0, 0.0, 1.0)} if case["periodic"][2] else {}
    fluid = VANSSolver(mesh, facets, BOX, FluidTerms(density=1000.0, viscosity=1e-3, **case["terms"]),
                       solver="mumps", options_prefix=f"assembly_{abs(hash(name))}_", **extra)
    assert fluid._fast is not None
    for seed in (1, 2):
        randomise(fluid, seed)
        fluid._fast.assemble(fluid.A)
        fast = fluid.A.copy()
        dolfinx_mpc.assemble_matrix(fluid._a, fluid.mpc, bcs=fluid.bcs, diagval=fluid._diagval, A=fluid.A)
        scale = fluid.A.norm(3)                                       # the largest |entry|
        fast.axpy(-1.0, fluid.A)
        assert fast.norm(3) <= 1e-13 * scale
        fast.destroy()
    fluid.destroy()


def test_forms_with_facet_integrals_keep_dolfinx_mpc(comm, meshes):
    """A cell-wise (DG0) porosity with an open end has a facet integral: no fast path."""
    mesh, _, facets = meshes[(True, True, False)]
    fluid = VANSSolver(mesh, facets, BOX, FluidTerms(density=1000.0, viscosity=1e-3, porosity=True, exchange=True,
                                                      bottom="inlet", top="outlet"),
                       solver="mumps", coupling_space="DG0", options_prefix="assembly_dg0_")
    assert fluid._fast is None
    fluid.destroy()


def test_periodic_masters_drop_round_off_and_refuse_real_splits():
    """Each slave's master: the coefficient-1 one, a further one of 1.2e-13 (as dolfinx_mpc's
    point evaluation left on the seed's eps = 0.8 block mesh) dropped in either order; a slave
    split between two masters, one of coefficient 0.9 or one without a master: no fast path."""
    from fesed.fem.assembly import periodic_masters

    first, links = np.array([0, 1, 3, 5]), np.array([1, 2, 2, 1])
    c = np.array([1.0, 1.0, 1.2e-13, 1.2e-13, 1.0 - 1e-15, 1.0])
    assert periodic_masters(first, links, c).tolist() == [0, 1, 4, 5]
    assert periodic_masters(first, links, np.array([1.0, 0.5, 0.5, 1e-13, 1.0, 1.0])) is None
    assert periodic_masters(first, links, np.array([1.0, 1.0, 2e-10, 1e-13, 1.0, 1.0])) is None
    assert periodic_masters(first, links, np.array([1.0, 1.0, 0.0, 0.0, 1.0, 0.9])) is None
    assert periodic_masters(first, np.array([1, 2, 2, 0]), c) is None
    assert periodic_masters(np.array([], int), np.array([], int), np.array([])).tolist() == []


@pytest.mark.slow
def test_pattern_assembly_on_the_eps_080_block_mesh_equals_dolfinx_mpc(comm):
    """The seed's eps = 0.8 block (cases/cpb_080.toml, cell scheme): its mesh's periodic
    constraint has slaves with a round-off second master; the operator's own assembler applies
    and equals dolfinx_mpc's to 1e-12 of the largest entry (the dropped coefficients are 1.2e-13)."""
    import dolfinx_mpc

    from fesed.parallel import load_case_collective
    from fesed.runs.dem_cfd import cell_grid, fluid_solver
    from tests.conftest import CASES

    case = load_case_collective(CASES / "cpb_080.toml", (), comm)
    fluid, _ = fluid_solver(case, comm, cell_grid(case)[1])
    slaves = np.asarray(fluid.mpc.slaves)
    links = np.diff(np.asarray(fluid.mpc.masters.offsets))[slaves]
    assert comm.allreduce(int(np.sum(links > 1))) > 0          # the mesh still has them
    assert fluid._fast is not None
    randomise(fluid, 1)
    fluid._fast.assemble(fluid.A)
    fast = fluid.A.copy()
    dolfinx_mpc.assemble_matrix(fluid._a, fluid.mpc, bcs=fluid.bcs, diagval=fluid._diagval, A=fluid.A)
    scale = fluid.A.norm(3)
    fast.axpy(-1.0, fluid.A)
    assert fast.norm(3) <= 1e-12 * scale
    fast.destroy()
    fluid.destroy()
