"""Each particle's own disturbance (fesed.coupling.disturbance): the decomposition it rests on,
checked by brute force, and what a settling sphere reads with it.

With the porosity held fixed and no convection the fluid step is linear, so the solved fluid is
exactly the sum of every particle's own disturbance (the background, still fluid, is zero);
a particle then reads only the others' disturbances. A single sphere reads still fluid, so it
settles as if one-way coupled, less the kernel's own porosity share of its drag.
"""

import numpy as np
import pytest
from mpi4py import MPI

from fesed.coupling.disturbance import MAX_PARTICLES, OwnDisturbance
from fesed.coupling.mesh import MeshCoupling
from fesed.parallel import load_case_collective
from fesed.runs.dem_cfd import fluid_solver

from tests.conftest import CASES
from tests.test_two_way import run

#: Held porosity, linear fluid, no gravity (a right-hand side that gravity dominates would set
#: the Krylov test's scale, not the particles' forcing), Krylov tolerance near round-off.
LINEAR = ("numerics.cell_size=1e-3", "effects.gravity=false", "effects.fluid_inertia.convection='none'",
          "numerics.self_disturbance='subtract'", "numerics.petsc={ksp_rtol='1e-13'}")


def owned_velocity(fluid, array):
    n = fluid.V.dofmap.index_map.size_local * fluid.V.dofmap.index_map_bs
    return array[:n]


def test_the_fluid_is_the_sum_of_the_particles_own_disturbances(comm):
    case = load_case_collective(CASES / "sps_water.toml", LINEAR, comm)
    fluid, _ = fluid_solver(case, comm)
    coupling = MeshCoupling(fluid, case.domain.size, case.domain.periodic, case.kernel_radius)
    x = np.array([[2.0e-3, 2.0e-3, 3.0e-3], [3.1e-3, 1.2e-3, 2.2e-3]])     # 1.6 mm apart: kernels overlap
    v = np.array([[0.0, 0.0, -9e-3], [1e-3, 0.0, -5e-3]])
    gamma = 3 * np.pi * case.fluid.viscosity * 1e-4 * np.array([1.0, 1.3])
    mine = slice(0, 2) if comm.Get_rank() == 0 else slice(0, 0)           # rank 0 owns both particles
    ids = np.arange(2)[mine]
    own = OwnDisturbance(fluid, coupling, 2)
    coupling.locate(x[mine])
    read = np.zeros((2, 3))[mine]
    for step in range(4):
        moving = v[mine] + read
        coupling.project(np.full(len(ids), np.pi / 6 * 1e-12), gamma[mine], moving)
        if step == 0:
            fluid.start_porosity()
        own.deposit(ids, gamma[mine], moving)
        fluid.step(case.numerics.dt)
        read = own.step(case.numerics.dt, ids)
        total = sum(own.history["u"][j] for j in range(2))
        u = owned_velocity(fluid, fluid.u.x.array)
        scale = comm.allreduce(float(np.abs(u).max(initial=0.0)), op=MPI.MAX)
        gap = comm.allreduce(float(np.abs(u - owned_velocity(fluid, total)).max(initial=0.0)), op=MPI.MAX)
        assert scale > 0 and gap <= 1e-8 * scale, (step, gap / scale)
    # a particle reads the fluid less its own disturbance: the other's, read at it
    u_bar = coupling.sample()[0]
    one = own.history["u"][1].copy()
    fluid.u.x.array[:] = one
    other = coupling.sample()[0]
    if len(ids):                                    # particle 0: its own is the larger part
        assert np.abs((u_bar[0] - read[0]) - other[0]).max() <= 1e-8 * np.abs(u_bar[0]).max()
        assert np.abs(read[0]).max() > 10 * np.abs(other[0]).max()
    own.destroy()
    fluid.destroy()


def test_too_many_particles_are_refused_by_name(comm):
    case = load_case_collective(CASES / "sps_water.toml", LINEAR, comm)
    fluid, _ = fluid_solver(case, comm)
    coupling = MeshCoupling(fluid, case.domain.size, case.domain.periodic, case.kernel_radius)
    with pytest.raises(ValueError, match=f"self_disturbance.*{MAX_PARTICLES + 1} particles.*at most {MAX_PARTICLES}"):
        OwnDisturbance(fluid, coupling, MAX_PARTICLES + 1)
    fluid.destroy()


@pytest.fixture(scope="module")
def settling(comm, tmp_path_factory):
    """The water sphere on the coarse column for 80 fluid steps (8 tau_p): one-way, two-way
    as solved, and two-way less its own disturbance."""
    sets = ["numerics.t_end=1.248e-2"]
    return {name: run(comm, tmp_path_factory, "sps_water", sets + extra, one_way=name == "one-way", tag=name)
            for name, extra in (("one-way", []), ("solved", ["numerics.self_disturbance='none'"]),
                                ("subtract", ["numerics.self_disturbance='subtract'"]))}


def test_a_sphere_less_its_own_disturbance_settles_as_if_one_way(settling):
    _, t, v_one = settling["one-way"]
    summary, t2, v_sub = settling["subtract"]
    _, _, v_solved = settling["solved"]
    assert np.allclose(t, t2, rtol=0, atol=1e-15)
    d = summary["diagnostics"]
    sub, solved = v_sub[1:] / v_one[1:] - 1, v_solved[1:] / v_one[1:] - 1
    # what stays is the drag's eps factor at the kernel's own solid share, below V W(0) (2 mm kernel),
    # and it is constant: a plateau, where the fluid as solved keeps feeding the sphere its own wake
    share = np.pi / 6 * 1e-12 * 21.0 / (2.0 * np.pi * 2e-3**3)
    last = t[1:] >= 0.75 * t[-1]
    assert np.abs(sub[t[1:] >= 0.5 * t[-1]]).max() <= share, sub
    assert np.ptp(sub[last]) <= 1e-5 < 0.2 * np.ptp(solved[last]), (np.ptp(sub[last]), np.ptp(solved[last]))
    assert solved[-1] > 5 * sub[-1] > 0
    # the fluid is pushed by the drag the particle feels: the exchange balances to round-off
    assert d["own_disturbance_max"] > 0 and d["momentum_exchange_imbalance"] <= 1e-10


def test_two_ranks_agree_with_one_rank_less_the_own_disturbance(comm, tmp_path_factory):
    if comm.Get_size() == 1:
        pytest.skip("needs 2 ranks")
    sets = ["numerics.t_end=1.56e-3", "numerics.petsc={ksp_rtol='1e-13'}", "numerics.self_disturbance='subtract'"]
    _, t1, v1 = run(MPI.COMM_SELF, tmp_path_factory, "sps_water", sets, tag="own_alone", max_steps=5)
    _, t2, v2 = run(comm, tmp_path_factory, "sps_water", sets, tag="own_together", max_steps=5)
    assert len(v1) == len(v2) >= 4 and np.abs(v1 - v2).max() <= 1e-9 * np.abs(v2).max()
