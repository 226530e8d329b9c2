"""The SPH slab geometry (fesed/sph/slabs.py) against brute force: owners and the distance to a
slab with and without a periodic x. (Migration, ghosts and their refresh are tested through
the fluid on 2 ranks, tests/sph/test_fluid.py.)"""

import numpy as np
import pytest

from fesed.sph.slabs import Slabs


class FakeComm:
    """Size and rank only: the geometry needs no messages."""

    def __init__(self, size, rank):
        self.size, self.rank = size, rank

    def Get_size(self):
        return self.size

    def Get_rank(self):
        return self.rank


@pytest.mark.parametrize("periodic", [True, False])
def test_owner_and_distance_equal_brute_force(periodic):
    L, size = 4e-3, 4
    x = np.random.default_rng(5).uniform(-0.2 * L, 1.2 * L, 2000) if not periodic else \
        np.random.default_rng(5).uniform(0.0, L, 2000)
    for rank in range(size):
        s = Slabs(FakeComm(size, rank), (L, 1e-3, 1e-3), (periodic, True, False))
        lo, hi = rank * L / size, (rank + 1) * L / size
        # distance: the nearest point of the slab (sampled finely), over the periodic images
        slab = np.linspace(lo, hi, 4001)
        images = (-L, 0.0, L) if periodic else (0.0,)
        brute = np.min([np.abs(x[:, None] + sh - slab[None, :]).min(axis=1) for sh in images], axis=0)
        assert np.abs(s.distance(x, rank) - brute).max() <= (hi - lo) / 4000
    owner = Slabs(FakeComm(size, 0), (L, 1e-3, 1e-3), (periodic, True, False)).owner(x)
    xc = np.mod(x, L) if periodic else np.clip(x, 0.0, L * (1 - 1e-12))
    assert np.array_equal(owner, np.minimum((xc // (L / size)).astype(int), size - 1))


def test_one_rank_has_no_ghosts():
    s = Slabs(FakeComm(1, 0), (1e-3, 1e-3, 1e-3), (True, True, True))
    plan = s.plan(np.linspace(0, 1e-3, 50), 4e-4)
    assert plan.n_ghosts == 0 and sum(len(p) for p in plan.send) == 0
