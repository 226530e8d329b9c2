"""Cell-list neighbour search against brute force with periodic images."""

import numpy as np
import pytest

from fesed.sph.neighbours import neighbour_lists, sort_lists


def brute(query, points, box, periodic, cut):
    d = query[:, None, :] - points[None, :, :]
    for k in range(3):
        if periodic[k]:
            d[..., k] -= box[k] * np.rint(d[..., k] / box[k])
    return (d**2).sum(-1) < cut * cut


@pytest.mark.parametrize("periodic, cut", [((True, True, False), 1.2e-3), ((True, True, True), 1.9e-3),
                                           ((False, True, False), 0.7e-3)])
def test_lists_equal_brute_force(periodic, cut):
    rng = np.random.default_rng(3)
    box = np.array([4e-3, 4e-3, 6e-3])
    points = rng.random((2500, 3)) * box
    walled = [k for k in range(3) if not periodic[k]]
    for k in walled:                         # wall particles outside the box along walled axes
        points[:200, k] -= 1e-3
    query = rng.random((400, 3)) * box
    start, index = neighbour_lists(query, points, box, periodic, cut, 100, 400)
    ref = brute(query[100:400], points, box, periodic, cut)
    assert start[-1] == len(index) == ref.sum()
    for i in range(300):
        got = index[start[i]:start[i + 1]]
        assert len(set(got)) == len(got)
        assert set(got) == set(np.nonzero(ref[i])[0])


def test_fewer_than_three_cells_and_too_long_cut():
    rng = np.random.default_rng(4)
    box = np.array([1e-3, 1e-3, 1e-3])
    p = rng.random((300, 3)) * box
    start, index = neighbour_lists(p, p, box, (True, True, True), 0.45e-3)   # 2 cells per axis
    ref = brute(p, p, box, (True, True, True), 0.45e-3)
    assert start[-1] == ref.sum()
    with pytest.raises(ValueError, match="half the periodic length"):
        neighbour_lists(p, p, box, (True, True, True), 0.5e-3)


def test_sorted_lists_hold_the_same_neighbours_in_id_order():
    """sort_lists (fesed/sph/slabs.py relies on it): each list in the order of the points' ids,
    with the same members as before."""
    rng = np.random.default_rng(3)
    box = np.array([1e-3, 1e-3, 2e-3])
    p = rng.random((300, 3)) * box
    ids = rng.permutation(300) + 1000
    start, index = neighbour_lists(p, p, box, (True, True, False), 0.3e-3)
    before = index.copy()
    sort_lists((start, index), ids)
    for i in range(300):
        seg = index[start[i]:start[i + 1]]
        assert sorted(seg) == sorted(before[start[i]:start[i + 1]])
        assert np.all(np.diff(ids[seg]) > 0)

