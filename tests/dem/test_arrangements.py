"""Initial arrangements: lattice blocks of exact porosity, random loose packings."""

import math

import numpy as np
import pytest

from fesed.config.schema import Block, RandomPacking
from fesed.dem.arrangements import lattice_block, lattice_spacing, random_positions

D = 1e-4
V = math.pi / 6 * D**3
BOX = (4e-3, 4e-3, 6e-3)


@pytest.mark.parametrize("eps", [0.6, 0.7, 0.8, 0.9])
def test_block_spanning_the_cross_section_has_the_exact_porosity(eps):
    block = Block(porosity=eps, center=(2e-3, 2e-3, 4e-3), extent=(4e-3, 4e-3, 1e-3))
    pos, spacing = lattice_block(block, D, BOX, (True, True, False))
    assert lattice_spacing(D, eps) == pytest.approx((V / (1 - eps)) ** (1 / 3), rel=1e-15)
    # the lattice tiles the period, and each cell holds one particle volume at porosity eps
    n_x, n_y = round(BOX[0] / spacing[0]), round(BOX[1] / spacing[1])
    assert n_x * spacing[0] == pytest.approx(BOX[0], rel=1e-14)
    assert 1 - V / np.prod(spacing) == pytest.approx(eps, rel=1e-14)
    # spacing differs from the seed's dr by less than half a cell over the period
    assert abs(spacing[0] - lattice_spacing(D, eps)) < 0.5 * lattice_spacing(D, eps) / n_x
    n_z = round(len(pos) / (n_x * n_y))
    assert len(pos) == n_x * n_y * n_z
    # porosity of the block box it occupies, counted directly
    height = n_z * spacing[2]
    assert 1 - len(pos) * V / (BOX[0] * BOX[1] * height) == pytest.approx(eps, rel=1e-12)
    # periodic images keep the spacing: nearest neighbour distance is min(spacing)
    x = np.sort(np.unique(np.round(pos[:, 0], 12)))
    gaps = np.diff(np.concatenate([x, [x[0] + BOX[0]]]))
    np.testing.assert_allclose(gaps, spacing[0], rtol=0, atol=2e-12)   # x was rounded to 1e-12 m
    assert abs(pos[:, 2].mean() - 4e-3) < 1e-12


def test_random_packing_does_not_overlap_and_fills_the_region():
    pk = RandomPacking(count=3000, region_min=(0, 0, 1e-4), region_max=(4e-3, 4e-3, 2e-3), seed=3)
    pos = random_positions(pk, D, BOX, (True, True, False))
    assert pos.shape == (3000, 3)
    assert np.all(pos >= np.asarray(pk.region_min)) and np.all(pos <= np.asarray(pk.region_max))
    L = np.array([4e-3, 4e-3, np.inf])
    for i in range(0, 3000, 500):
        d = pos[i:i + 500, None, :] - pos[None, :, :]
        d[..., :2] -= L[:2] * np.round(d[..., :2] / L[:2])
        r = np.sqrt((d**2).sum(-1))
        r[r == 0] = np.inf
        assert r.min() >= D * (1 - 1e-12)
    # deterministic: every rank builds the same set
    np.testing.assert_array_equal(pos, random_positions(pk, D, BOX, (True, True, False)))


def test_random_packing_that_cannot_fit_is_refused():
    pk = RandomPacking(count=2000, region_min=(0, 0, 1e-4), region_max=(1e-3, 1e-3, 1e-3), seed=0)
    with pytest.raises(ValueError, match="could place only"):
        random_positions(pk, D, BOX, (True, True, False))
