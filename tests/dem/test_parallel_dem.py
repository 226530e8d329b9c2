"""2 ranks reproduce 1 rank; particles and ids survive periodic and rank boundaries."""

import numpy as np
from mpi4py import MPI

from fesed.effects import GravityParams
from fesed.physics.body_forces import Gravity

from tests.dem.helpers import D, RHO, make_sim


def colliding_bed(comm, seed=4, n=600, skin=0.0):
    rng = np.random.default_rng(seed)
    box = (1.2e-3, 1.2e-3, 2.4e-3)
    a = 1.004 * D                                        # nearly touching: collisions from step 1
    nx = int(box[0] / a)
    grid = np.stack(np.meshgrid(np.arange(nx), np.arange(nx), np.arange(n // nx**2 + 1), indexing="ij"), -1)
    pos = ((grid.reshape(-1, 3)[:n] + 0.5) * a) + rng.uniform(-0.001, 0.001, (n, 3)) * D
    pos[:, 2] += 0.2 * D
    vel = rng.normal(0, 0.2, (n, 3))
    sim = make_sim(comm, box, (True, True, False), body_forces=[Gravity(GravityParams(), None)], skin=skin)
    sim.add_particles(pos, rng.uniform(0.9, 1.1, n) * D, RHO, velocities=vel)
    return sim


def test_two_ranks_equal_one_rank(comm):
    serial = colliding_bed(MPI.COMM_SELF)
    parallel = colliding_bed(comm)
    serial.step(100)
    parallel.step(100)
    a, b = serial.gather(), parallel.gather()
    np.testing.assert_array_equal(a["pid"], b["pid"])
    vmax = np.abs(a["v"]).max()
    assert np.max(np.abs(a["x"] - b["x"])) < 1e-9 * 1.2e-3
    assert np.max(np.abs(a["v"] - b["v"])) < 1e-9 * vmax
    assert np.abs(a["w"]).max() > 0                     # friction acted
    assert np.max(np.abs(a["w"] - b["w"])) < 1e-9 * np.abs(a["w"]).max()
    assert serial.counters["steps"] == parallel.counters["steps"] == 100


def test_ids_survive_boundaries_over_long_runs(comm):
    """Ids, and the fluid a coupling sampled at each particle, travel with it between ranks."""
    rng = np.random.default_rng(11)
    box = (1.0e-3, 1.0e-3, 1.0e-3)
    n = 60
    pos = rng.uniform(0, 1, (n, 3)) * np.asarray(box)
    pos[:, 2] = np.clip(pos[:, 2], D, box[2] - D)
    vel = rng.normal(0, 0.6, (n, 3))                     # fast: many crossings
    sim = make_sim(comm, box, (True, True, False))
    sim.add_particles(pos, D, RHO, velocities=vel, ids=np.arange(1000, 1000 + n))
    s = sim.state
    s.fluid_u[: s.n_real] = s.pid[: s.n_real, None] * np.array([1.0, 2.0, 3.0])   # a sampled fluid, by id
    s.fluid_eps[: s.n_real] = 1.0 / s.pid[: s.n_real]
    for _ in range(24):
        sim.step(1000)
        g = sim.gather(("pid", "fluid_u", "fluid_eps"))
        assert np.array_equal(g["pid"], np.arange(1000, 1000 + n))
        assert np.array_equal(g["fluid_u"], g["pid"][:, None] * np.array([1.0, 2.0, 3.0]))   # moved with them
        assert np.array_equal(g["fluid_eps"], 1.0 / g["pid"])
    migrated = comm.allreduce(sim.counters["migrated"])
    travelled = sim.time * np.abs(vel[:, 0]).mean()
    assert travelled > 1.5 * box[0]                       # particles crossed the period
    if comm.Get_size() > 1:
        assert migrated > n                               # and changed rank many times
    assert sim.count() == n


def test_contact_history_survives_rebuilds_and_migration(comm):
    """A thin skin rebuilds the list (and migrates) almost every step: same result."""
    rare = colliding_bed(comm)
    often = colliding_bed(comm, skin=0.002 * D)
    rare.step(150)
    often.step(150)
    assert comm.allreduce(often.counters["rebuilds"]) > 50 * comm.Get_size()
    a, b = rare.gather(), often.gather()
    assert np.max(np.abs(a["v"] - b["v"])) < 1e-9 * np.abs(a["v"]).max()
    assert np.max(np.abs(a["w"] - b["w"])) < 1e-9 * np.abs(a["w"]).max()
