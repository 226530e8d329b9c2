"""Particle XDMF: the index and the HDF5 data agree, for runs on 1 and 2 ranks."""

import pathlib
import shutil
import subprocess
import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest

from fesed.parallel import load_case_collective
from fesed.runs.case import run_case
from fesed.output.xdmf import ParticleXDMF

from tests.conftest import CASES
from tests.test_cli import clean_env


def read_xdmf(path):
    root = ET.parse(path).getroot()
    steps = []
    for grid in root.iter("Grid"):
        if grid.get("GridType") != "Uniform":
            continue
        t = float(grid.find("Time").get("Value"))
        items = {}
        for el in grid:
            for item in el.iter("DataItem"):
                name = el.get("Name") or el.tag
                file, dset = item.text.strip().split(":")
                items[name] = (file, dset, tuple(int(v) for v in item.get("Dimensions").split()))
        steps.append((t, grid.find("Topology").get("TopologyType"), items))
    return steps


def test_writer_round_trip(tmp_path, comm):
    if comm.Get_rank() != 0:
        return
    w = ParticleXDMF(tmp_path)
    x = np.random.default_rng(0).uniform(size=(5, 3))
    for k in range(3):
        w.write(0.1 * k, x + k, {"velocity": np.ones((5, 3)) * k, "id": np.arange(5)})
    w.close()
    steps = read_xdmf(tmp_path / "particles.xdmf")
    assert [s[0] for s in steps] == [0.0, 0.1, 0.2]
    with h5py.File(tmp_path / "particles.h5") as f:
        for k, (t, topo, items) in enumerate(steps):
            assert topo == "Polyvertex" and "Topology" in items         # explicit connectivity
            for name, (file, dset, dims) in items.items():
                assert f[dset].shape == dims
            np.testing.assert_array_equal(f[items["Geometry"][1]][...], x + k)


def test_run_output_is_complete_on_any_rank_count(comm, shared_tmp):
    out = str(shared_tmp("xdmf"))
    case = load_case_collective(CASES / "sps_water.toml", ["numerics.t_end=1e-3"], comm, one_way=True)
    run_case(case, comm, out=out, log=lambda *a, **k: None)
    comm.Barrier()
    if comm.Get_rank() != 0:
        return
    steps = read_xdmf(f"{out}/particles.xdmf")
    assert len(steps) == 8                                       # t = 0 + 7 fluid steps
    with h5py.File(f"{out}/particles.h5") as f:
        last = steps[-1][2]
        assert set(last) == {"Topology", "Geometry", "velocity", "diameter", "id", "force"}
        assert f[last["id"][1]][...].tolist() == [0]
        assert f[last["diameter"][1]][0] == 1e-4
        assert f[last["velocity"][1]][0, 2] < 0                  # settling


PV_SCRIPT = """
import sys
from paraview import servermanager
from paraview.simple import XDMFReader
r = XDMFReader(FileNames=[sys.argv[1]])
times = list(r.TimestepValues)
r.UpdatePipeline(times[-1])
d = servermanager.Fetch(r)
pd = d.GetPointData()
names = sorted(pd.GetArrayName(i) for i in range(pd.GetNumberOfArrays()))
print("PV", len(times), d.GetNumberOfPoints(), d.GetNumberOfCells(), ",".join(names))
"""


@pytest.mark.skipif(shutil.which("pvpython") is None, reason="ParaView (python3-paraview) not installed")
def test_paraview_opens_a_two_rank_run(comm, shared_tmp):
    out = str(shared_tmp("pv"))
    case = load_case_collective(CASES / "pour_bed.toml", ["particles.arrangement.count=500",
                                                          "output.sample_interval=1.6e-6"], comm)
    run_case(case, comm, out=out, max_steps=30, log=lambda *a, **k: None)
    comm.Barrier()
    if comm.Get_rank() != 0:
        return
    script = pathlib.Path(out) / "read.py"
    script.write_text(PV_SCRIPT)
    p = subprocess.run(["pvpython", str(script), f"{out}/particles.xdmf"], capture_output=True, text=True,
                       env=clean_env(), timeout=180)
    line = [ln for ln in p.stdout.splitlines() if ln.startswith("PV ")]
    assert line, p.stdout + p.stderr
    _, n_times, n_points, n_cells, names = line[0].split()
    assert (int(n_times), int(n_points), int(n_cells)) == (4, 500, 500)    # t = 0 + 3 outputs
    assert names.split(",") == ["diameter", "force", "id", "velocity"]


PV_BOTH = """
import sys
from paraview import servermanager
from paraview.simple import XDMFReader
for path in sys.argv[1:]:
    r = XDMFReader(FileNames=[path])
    times = list(r.TimestepValues)
    r.UpdatePipeline(times[-1])
    d = servermanager.Fetch(r)
    blocks = []
    if d.IsA("vtkCompositeDataSet"):           # dolfinx writes one grid per function
        it = d.NewIterator()
        it.InitTraversal()
        while not it.IsDoneWithTraversal():
            blocks.append(it.GetCurrentDataObject())
            it.GoToNextItem()
    else:
        blocks = [d]
    names = sorted({b.GetPointData().GetArrayName(i) for b in blocks for i in range(b.GetPointData().GetNumberOfArrays())})
    print("PV", ",".join("%.6e" % t for t in times), max(b.GetNumberOfPoints() for b in blocks), ",".join(names))
"""


@pytest.mark.skipif(shutil.which("pvpython") is None, reason="ParaView (python3-paraview) not installed")
def test_paraview_opens_fluid_and_particles_of_a_two_way_run_at_the_same_times(comm, shared_tmp):
    out = str(shared_tmp("pv2"))
    case = load_case_collective(CASES / "sps_water_glycerol.toml", ["numerics.cell_size=1e-3",
                                                                    "output.sample_interval=3.12e-5"], comm)
    run_case(case, comm, out=out, max_steps=4, log=lambda *a, **k: None)
    comm.Barrier()
    if comm.Get_rank() != 0:
        return
    script = pathlib.Path(out) / "read.py"
    script.write_text(PV_BOTH)
    p = subprocess.run(["pvpython", str(script), f"{out}/fluid.xdmf", f"{out}/particles.xdmf"], capture_output=True,
                       text=True, env=clean_env(), timeout=180)
    lines = [ln.split() for ln in p.stdout.splitlines() if ln.startswith("PV ")]
    assert len(lines) == 2, p.stdout + p.stderr
    (_, fluid_times, fluid_points, fluid_names), (_, particle_times, particle_points, particle_names) = lines
    assert fluid_times == particle_times and len(fluid_times.split(",")) == 3      # t = 0, 2 dt, 4 dt
    assert fluid_names.split(",") == ["porosity", "pressure", "velocity"] and int(fluid_points) > 100
    assert int(particle_points) == 1 and "velocity" in particle_names.split(",")
