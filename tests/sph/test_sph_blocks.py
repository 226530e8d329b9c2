"""Constant-porosity blocks by SPH-DEM (slow): the seed's blocks (eps = 0.6-0.9, 4 mm tall, d =
0.1 mm) in a 1 x 1 mm column (periodic in x and y, so the same 1-D flow as the seed's 4 x 4 mm),
with the defaults of a block (SPH spacing 4 mm / 30, 2h/H = 0.1; sound speed; background
pressure; seed eq 5, at eps 0.9 the mixture continuity): the run's terminal velocity (the mean
over the last acoustic period) and the mean velocity after 3 ms within 3 % of seed eq 20.
Measured on 1 rank, mean after 3 ms: -0.2 / -1.4 / -1.5 / +0.44 % (eps 0.9 under seed eq 5:
-1.7 %; at the seed's 0.25 mm: +10.7 / +4.3 / +3.5 / +0.6 %)."""

import numpy as np
import pytest

from fesed.output.results import series_columns
from fesed.parallel import load_case_collective
from fesed.runs.case import run_case

from tests.conftest import CASES

COLUMN = ["numerics.method=sph-dem", "domain.size=[1e-3, 1e-3, 6e-3]",
          "particles.arrangement.center=[0.5e-3, 0.5e-3, 3e-3]", "particles.arrangement.extent=[1e-3, 1e-3, 4e-3]",
          "numerics.t_end=6e-3", "output.xdmf=false",
          "output.progress_interval=0"]


def settle_block(comm, shared_tmp, name, sets):
    """Run the block case ``name`` with ``sets``: (case, diagnostics, t [s], downward v [m/s])."""
    out = shared_tmp(name)
    case = load_case_collective(CASES / f"{name}.toml", sets, comm)
    d = run_case(case, comm, out=str(out), log=lambda *a, **k: None)["diagnostics"]
    s = series_columns((out / "timeseries.csv").read_text())
    return case, d, s["t [s]"], -s["v_mean_z [m/s]"]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["cpb_060", "cpb_070", "cpb_080", "cpb_090"])
def test_block_settles_within_3_percent_of_eq_20(comm, shared_tmp, name):
    _, d, t, v = settle_block(comm, shared_tmp, name, COLUMN)
    assert np.all(np.isfinite(v)) and d["momentum_exchange_imbalance"] <= 1e-10
    ref = d["terminal_velocity_reference"]
    assert d["sph_spacing"] == pytest.approx(4e-3 / 30, rel=1e-12)
    assert abs(v[t > 3e-3].mean() / ref - 1.0) <= 0.03
    assert d["terminal_velocity_error"] <= 0.03
