"""The two-point versions of the studies on 2 ranks: they run from the case files,
write their tables and plots, resume without rerunning, and their errors fall where the
physics says they must:

- DEM-CFD: the terminal-velocity error is the bias of the particle's own disturbance of the
  kernel-averaged fluid velocity; it falls as the kernel radius R widens (README, "Two-way
  coupling").
- SPH-DEM: the same bias falls as the smoothing length widens (h/dx at fixed dx).
- FEM fluid alone: the manufactured-solution errors fall with the mesh size at the
  Taylor-Hood orders.
"""

import pathlib

import numpy as np
import pytest

import fesed.study.sweep as sweep
from fesed.study import main as study


def silent(*args, **kwargs):
    pass


@pytest.fixture(scope="module")
def study_dir(shared_tmp):
    return pathlib.Path(str(shared_tmp("study")))


@pytest.mark.slow   # 25 s; the study tools are tested on synthetic points
def test_quick_accuracy_cost_study(comm, study_dir, monkeypatch):
    out, docs = study_dir / "runs", study_dir / "docs"
    records = study.accuracy_cost(comm, out, docs, quick=True, log=silent)
    dem = [r for r in records if r["method"] == "dem-cfd"]
    sph = [r for r in records if r["method"] == "sph-dem"]
    assert [r["kernel_radius"] for r in dem] == [1e-3, 2e-3] and [r["smoothing_factor"] for r in sph] == [1.2, 1.9]
    assert dem[1]["error"] < dem[0]["error"] <= 0.01          # water-glycerol target of issues 5 and 6: 1 %
    assert sph[1]["error"] < sph[0]["error"]
    assert sph[1]["error"] <= 0.01                             # h = 0.76 mm; at h = 0.48 mm (h/dx 1.2) it is 1.5 %
    assert all(r["on_plateau"] for r in dem + sph[1:])         # the narrow SPH kernel's v(t) still drifts
    for r in records:
        assert r["wall_s"] > 0 and r["core_s"] == pytest.approx(r["wall_s"] * comm.Get_size())
        assert r["peak_mb_total"] > 0
    if comm.Get_rank() == 0:
        for name in ("accuracy_cost.md", "accuracy_cost.csv", "accuracy_cost.png"):
            assert (docs / name).stat().st_size > 0
        assert (docs / "accuracy_cost.csv").read_text().count("\n") == 1 + len(records)
    # a second call finds every point in the journal and runs nothing
    monkeypatch.setattr(sweep, "run_point", lambda *a, **k: pytest.fail("a finished point was rerun"))
    assert study.accuracy_cost(comm, out, docs, quick=True, log=silent) == records


@pytest.mark.slow   # 14-20 s; its properties are held by test_vans.py (orders) and test_two_way.py (eq 18)
def test_quick_mesh_resolution_study(comm, study_dir):
    res = study.mesh_resolution(comm, study_dir / "runs", study_dir / "docs", quick=True, log=silent)
    mms = res["manufactured"]
    for key in ("u", "h1", "p"):
        assert mms[1][key] < mms[0][key]
    # h = 1 and 0.8 mm are pre-asymptotic: the order between them depends on the mesher (gmsh 4.8:
    # 2.16, 1.25, 2.31; gmsh 4.13: 1.87 for u), so only its presence is checked here; the orders
    # themselves are asserted on finer meshes by tests/fem/test_vans.py (2.8, 1.8, 1.8)
    orders = res["manufactured_orders"]
    assert all(np.isfinite(orders[key][0]) and orders[key][0] > 0 for key in ("u", "h1", "p"))
    coupled = res["coupled"]
    assert [r["cell_size"] for r in coupled] == [1.414e-3, 1e-3]
    # at a fixed kernel radius the coupled case is mesh-converged to within the 1 % target
    ref = coupled[0]["reference"]
    assert all(r["error"] <= 0.01 for r in coupled)
    assert abs(coupled[0]["terminal_velocity"] - coupled[1]["terminal_velocity"]) <= 0.01 * ref
    if comm.Get_rank() == 0:
        assert "Coupled" in (study_dir / "docs" / "mesh_resolution.md").read_text()


def test_quick_bed_study(comm, study_dir):
    """The driven packed bed's first level by SPH-DEM at h = 0.7 d and 2.1 d: the kernel porosity
    is grainy below h = 2 d (Robinson et al. 2014), so the error against Ergun falls as h widens,
    to within the 5 % the two methods must agree to; the bed study's files are written."""
    out, docs = study_dir / "runs", study_dir / "docs"
    records = study.bed_study(comm, out, docs, quick=True, log=silent)
    coarse, fine = sorted(records, key=lambda r: r["sph_spacing"], reverse=True)
    assert fine["error"] > coarse["error"] and coarse["error"] < 0.05
    if comm.Get_rank() == 0:
        for name in ("beds.md", "beds.csv", "beds.png"):
            assert (docs / name).stat().st_size > 0
