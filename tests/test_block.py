"""Two-way constant-porosity block (seed section 4.2) in a narrow periodic column, by kernel and by cell volume.

The block spans the periodic cross-section, so the flow is one-dimensional and a 1 x 1 mm
cross-section gives the same block velocity as the seed's 4 x 4 mm (the lattice tiles both;
measured 4.8 % and 5.1 % error at eps = 0.6). The kernel smooths the block's top and bottom
edges over about R, where particles see a higher porosity and less drag (Di Felice's
eps^-(1+xi), xi ~ 3.7), so the block settles faster than seed eq 20 by an amount that scales
with R/H: halving R must at least roughly halve the error.
"""

import numpy as np
import pytest

from fesed.parallel import load_case_collective
from fesed.runs.case import run_case

from tests.conftest import CASES

NARROW = ["domain.size=[1e-3, 1e-3, 6e-3]", "particles.arrangement.center=[5e-4, 5e-4, 3e-3]",
          "particles.arrangement.extent=[1e-3, 1e-3, 4e-3]", "numerics.t_end=3.12e-3",
          "output.xdmf=false", "output.progress_interval=0", "numerics.cell_size=2.5e-4"]
KERNEL = "numerics.porosity_scheme=kernel"


def block(comm, shared_tmp, radius):
    out = str(shared_tmp("block"))
    case = load_case_collective(CASES / "cpb_060.toml", [*NARROW, KERNEL, f"numerics.kernel_width={radius}"], comm)
    return run_case(case, comm, out=out, log=lambda *a, **k: None)["diagnostics"]


@pytest.fixture(scope="module")
def blocks(comm, shared_tmp):
    return {r: block(comm, shared_tmp, r) for r in (5e-4, 2.5e-4)}


@pytest.mark.slow   # shares the two kernel blocks; the cell block checks the same balances
def test_block_conserves_solid_and_exchange(blocks):
    for d in blocks.values():
        n, vol = d["particles"], np.pi / 6 * 1e-12
        assert abs(d["solid_volume_on_mesh"] - n * vol) <= 1e-10 * n * vol
        assert d["momentum_exchange_imbalance"] <= 1e-10 and d["porosity_floored_nodes"] == 0


@pytest.mark.slow   # two kernel blocks, 33 s; the cell block stays fast
def test_block_error_is_the_smoothed_edge_and_shrinks_with_the_kernel(blocks):
    wide, narrow = blocks[5e-4], blocks[2.5e-4]
    for d in (wide, narrow):                          # faster than eq 20: the edges see less drag
        assert d["terminal_velocity"] > d["terminal_velocity_reference"]
        assert d["plateau_spread"] < 0.01
    assert narrow["terminal_velocity_error"] < 0.7 * wide["terminal_velocity_error"]


@pytest.fixture(scope="module")
def cell_block(comm, shared_tmp):
    out = str(shared_tmp("block_cell"))
    case = load_case_collective(CASES / "cpb_060.toml", [*NARROW, "numerics.porosity_scheme=cell"], comm)
    return run_case(case, comm, out=out, log=lambda *a, **k: None)["diagnostics"]


def test_cell_porosity_block_settles_at_eq_20(cell_block):
    """The cell-volume scheme (the lattice's own cells, the block's faces on mesh faces) gives
    every particle the block's porosity, so the edge error is gone: what is left is the fluid's
    approximation of a porosity jump (measured 0.003 % here, 0.09 % in the seed's 4 x 4 mm
    column, against 4.7 % for the kernel at R = h). The 1 % bound is a third of the 3 % target."""
    d = cell_block
    n, vol = d["particles"], np.pi / 6 * 1e-12
    assert d["porosity_scheme"] == "cell" and d["pic_cells"] == [9, 9, 58]
    assert abs(d["solid_volume_on_mesh"] - n * vol) <= 1e-10 * n * vol and d["solid_volume_error_max"] <= 1e-10
    assert d["momentum_exchange_imbalance"] <= 1e-10 and d["porosity_floored_nodes"] == 0
    assert d["continuity_residual_max"] <= 1e-5
    assert d["terminal_velocity_error"] < 0.01
