"""Neighbour lists against brute force, periodic images included, on every rank count."""

import numpy as np
import pytest

from fesed.dem.neighbours import verlet_list

from tests.dem.helpers import D, RHO, make_sim


def brute_force_pairs(x, radius, box, periodic, skin):
    L = np.asarray(box, float)
    dx = x[:, None, :] - x[None, :, :]
    for k in range(3):
        if periodic[k]:
            dx[..., k] -= L[k] * np.round(dx[..., k] / L[k])
    r = np.sqrt((dx**2).sum(-1))
    reach = radius[:, None] + radius[None, :] + skin
    i, j = np.nonzero(np.triu(r < reach, 1))
    return {(int(a), int(b)) for a, b in zip(i, j)}


@pytest.mark.parametrize("periodic", [(True, True, False), (True, True, True), (False, True, False)])
@pytest.mark.parametrize("seed", [0, 1])
def test_verlet_list_equals_brute_force(comm, periodic, seed):
    rng = np.random.default_rng(seed)
    box = (1.5e-3, 1.0e-3, 1.2e-3)
    n = 400
    x = rng.uniform(0, 1, (n, 3)) * np.asarray(box)
    for k in range(3):
        if not periodic[k]:
            x[:, k] = np.clip(x[:, k], D, box[k] - D)
    diam = rng.uniform(0.6, 1.4, n) * D                   # polydisperse
    sim = make_sim(comm, box, periodic)
    sim.add_particles(x, diam, RHO)
    sim.setup()
    s = sim.state
    start, lst = sim._nbr[:2]
    mine = set()
    for i in range(s.n_real):
        for m in range(start[i], start[i + 1]):
            a, b = int(s.pid[i]), int(s.pid[lst[m]])
            mine.add((min(a, b), max(a, b)))
    found = set().union(*comm.allgather(mine))
    expect = brute_force_pairs(x, 0.5 * diam, box, periodic, sim._skin)
    assert found == expect
    assert sim.count() == n


def test_real_real_pairs_are_listed_once():
    rng = np.random.default_rng(5)
    x = rng.uniform(0, 5e-4, (300, 3))
    r = np.full(300, 0.5 * D)
    start, lst, npairs = verlet_list(x, r, 300, 300, 0.2 * D)
    pairs = [(i, int(lst[m])) for i in range(300) for m in range(start[i], start[i + 1])]
    assert len(pairs) == npairs == len({tuple(sorted(p)) for p in pairs})
    assert all(j > i for i, j in pairs)


def test_list_grows_when_its_buffer_is_short():
    rng = np.random.default_rng(2)
    x = rng.uniform(0, 3e-4, (200, 3))                   # dense: many pairs
    r = np.full(200, 0.5 * D)
    start, lst, npairs = verlet_list(x, r, 200, 200, 0.2 * D, nbr_list=np.empty(4, np.uint32))   # the dtype verlet_list makes
    start2, lst2, npairs2 = verlet_list(x, r, 200, 200, 0.2 * D)
    assert npairs == npairs2 > 4
    np.testing.assert_array_equal(lst[:npairs], lst2[:npairs2])
