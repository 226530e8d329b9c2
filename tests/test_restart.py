"""Checkpoint and restart (fesed/output/checkpoint.py): a run stopped after a checkpoint and resumed
with ``--restart`` gives the uninterrupted run's results (to 1e-12: the same arithmetic on the
same ranks), and a run killed with SIGKILL leaves valid CSV and XDMF up to its last completed
output, which ParaView opens."""

import json
import pathlib
import shutil
import signal
import subprocess
import time
import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest

from fesed.config import CaseError
from fesed.parallel import load_case_collective
from fesed.runs.case import run_case

from tests.conftest import CASES, REPO
from tests.test_cli import clean_env, fesed, fesed_command
from tests.test_xdmf import PV_BOTH

QUIET = ["output.progress_interval=0"]
#: DEM-CFD on the coarse column, 30 fluid steps, a checkpoint every 6.
DEM_CFD = ["numerics.cell_size=1e-3", "numerics.t_end=4.68e-3", "output.checkpoint_interval=9.36e-4"]
#: SPH-DEM in water at the default resolution, 5 checkpoints over the run.
SPH_DEM = ["numerics.method=sph-dem", "numerics.t_end=1e-3", "output.sample_interval=5e-5",
           "output.checkpoint_interval=2e-4"]
#: 250 spheres poured into a 1 x 1 mm column (soft contacts, so dt_dem = 1.6 us), the lowest
#: touching the wall, all with random velocities of 2 cm/s: wall and pair contacts, with
#: tangential springs, are in the checkpointed state (the test counts them).
POUR = ["domain.size=[1e-3, 1e-3, 2e-3]", "particles.arrangement.count=250",
        "particles.arrangement.region_min=[0.0, 0.0, 5e-5]", "particles.arrangement.region_max=[1e-3, 1e-3, 1.2e-3]",
        "particles.arrangement.velocity_spread=0.02",
        "effects.contacts.stiffness=1.0", "numerics.dt_dem=1.6e-6", "numerics.t_end=4e-3",
        "output.sample_interval=1e-4", "output.checkpoint_interval=1e-3"]


def folder(comm, shared_tmp, tag):
    return str(shared_tmp(tag))


def csv_rows(path):
    lines = pathlib.Path(path).read_text().splitlines()
    return lines[0], np.array([[float(v) for v in line.split(",")] for line in lines[1:]])


def xdmf_times(path):
    root = ET.parse(path).getroot()
    return [float(t.get("Value")) for t in root.iter("Time")]


def particle_arrays(directory, name="particles"):
    """{output index: {dataset: array}} of a particle XDMF file, through its index."""
    out = {}
    with h5py.File(pathlib.Path(directory) / f"{name}.h5") as f:
        for k, _ in enumerate(xdmf_times(pathlib.Path(directory) / f"{name}.xdmf")):
            out[k] = {key: f[f"step_{k}/{key}"][...] for key in f[f"step_{k}"]}
    return out


def fluid_arrays(directory):
    """Every dataset an XDMF fluid file references, by its HDF5 path."""
    path = pathlib.Path(directory) / "fluid.xdmf"
    refs = [item.text.strip() for item in ET.parse(path).getroot().iter("DataItem") if ":" in (item.text or "")]
    out = {}
    with h5py.File(pathlib.Path(directory) / "fluid.h5") as f:
        for ref in refs:
            inner = ref.split(":", 1)[1]
            if inner.startswith("/Function"):
                out[inner] = f[inner][...]
    return out


def close(a, b, rtol=1e-12):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a.shape == b.shape and np.abs(a - b).max(initial=0.0) <= rtol * max(np.abs(b).max(initial=0.0), 1e-300)


def stop_and_resume(comm, shared_tmp, name, sets, stop_fraction=0.6, inspect=None):
    """(uninterrupted summary, resumed summary, their folders): the second run is stopped at
    ``stop_fraction`` of its steps (after a checkpoint) and resumed with restart=True;
    ``inspect(folder)`` is called (every rank) on the stopped run's folder before the restart."""
    case = load_case_collective(CASES / f"{name}.toml", [*QUIET, *sets], comm)
    quiet = dict(log=lambda *a, **k: None)
    a, b = folder(comm, shared_tmp, f"{name}_whole"), folder(comm, shared_tmp, f"{name}_resumed")
    whole = run_case(case, comm, out=a, **quiet)
    d = whole["diagnostics"]
    n_steps = d.get("fluid_steps") or d["steps"]
    run_case(case, comm, out=b, max_steps=int(stop_fraction * n_steps), **quiet)
    comm.Barrier()
    if inspect is not None:
        inspect(b)
    resumed = run_case(case, comm, out=b, restart=True, **quiet)
    comm.Barrier()
    return whole, resumed, a, b


def assert_same_results(whole, resumed, a, b, fluid=False, cloud=None):
    dw, dr = whole["diagnostics"], resumed["diagnostics"]
    assert dw["checkpoints_written"] >= 2 and dr["restarted_from_step"] > 0
    for key in ("terminal_velocity", "final_velocity", "momentum_exchange_imbalance"):
        if key in dw:
            assert close(dr[key], dw[key]), (key, dr[key], dw[key])
    head_a, rows_a = csv_rows(f"{a}/timeseries.csv")
    head_b, rows_b = csv_rows(f"{b}/timeseries.csv")
    assert head_a == head_b and rows_a.shape == rows_b.shape
    assert close(rows_b, rows_a, rtol=1e-11)          # 12 printed digits
    for name in ("particles",) + ((cloud,) if cloud else ()):
        pa, pb = particle_arrays(a, name), particle_arrays(b, name)
        assert xdmf_times(f"{a}/{name}.xdmf") == xdmf_times(f"{b}/{name}.xdmf") and len(pa) == len(pb) > 2
        for k in pa:
            assert set(pa[k]) == set(pb[k])
            for key in ("x", "velocity"):
                assert close(pb[k][key], pa[k][key]), (name, k, key)
    if fluid:
        assert xdmf_times(f"{a}/fluid.xdmf") == xdmf_times(f"{b}/fluid.xdmf")
        fa, fb = fluid_arrays(a), fluid_arrays(b)
        assert set(fa) == set(fb) and len(fa) > 6
        for key in fa:
            assert close(fb[key], fa[key], rtol=1e-10), key


@pytest.mark.parametrize("own", ["none", "subtract"])
def test_dem_cfd_restart_equals_uninterrupted_run(comm, shared_tmp, own):
    whole, resumed, a, b = stop_and_resume(comm, shared_tmp, "sps_water", [*DEM_CFD, f"numerics.self_disturbance='{own}'"])
    assert whole["diagnostics"]["checkpoints_written"] == 4                 # steps 6, 12, 18, 24
    assert resumed["diagnostics"]["restarted_from_step"] == 12        # stopped at 18: the last is 12
    if comm.Get_rank() == 0:
        assert_same_results(whole, resumed, a, b, fluid=True)


@pytest.mark.parametrize("continuity", ["superficial", "mixture"])
def test_sph_dem_restart_equals_uninterrupted_run(comm, shared_tmp, continuity):
    """Both continuity forms (the mixture form carries the intrinsic density, and with
    conserve_volume the fluid volume it holds)."""
    mixture = ["numerics.sph.conserve_volume=true"] if continuity == "mixture" else []
    whole, resumed, a, b = stop_and_resume(comm, shared_tmp, "sps_water",
                                           SPH_DEM + [f"numerics.sph.continuity='{continuity}'", *mixture])
    if comm.Get_rank() == 0:
        assert_same_results(whole, resumed, a, b, cloud="sph")


def test_dem_contacts_restart_equals_uninterrupted_run(comm, shared_tmp):
    springs = {}

    def count_springs(b):                 # the checkpoint resumed from carries wall and pair springs
        for f in (pathlib.Path(b) / "checkpoint").glob(f"step*_rank{comm.Get_rank()}.npz"):
            with np.load(f) as data:
                springs["wall"] = int(np.count_nonzero(np.abs(data["dem/wall_xi"]).sum(axis=(1, 2))))
                springs["pair"] = int(np.count_nonzero(data["dem/hist_id"] >= 0))
        springs.update({k: comm.allreduce(v) for k, v in springs.items()})

    whole, resumed, a, b = stop_and_resume(comm, shared_tmp, "pour_bed", POUR, inspect=count_springs)
    assert springs["wall"] > 0 and springs["pair"] > 0, springs
    if comm.Get_rank() == 0:
        assert_same_results(whole, resumed, a, b)


def test_restart_refuses_another_case_or_no_checkpoint(comm, shared_tmp):
    out = folder(comm, shared_tmp, "refuse")
    case = load_case_collective(CASES / "sps_water.toml", [*QUIET, *DEM_CFD, "output.xdmf=false"], comm)
    with pytest.raises(CaseError, match="no checkpoint"):
        run_case(case, comm, out=out, restart=True, log=lambda *a, **k: None)
    run_case(case, comm, out=out, max_steps=7, log=lambda *a, **k: None)
    other = load_case_collective(CASES / "sps_water.toml", [*QUIET, *DEM_CFD, "output.xdmf=false",
                                                            "numerics.dem_substeps=5"], comm)
    with pytest.raises(CaseError, match="different case"):
        run_case(other, comm, out=out, restart=True, log=lambda *a, **k: None)
    # a checkpoint of the other dolfinx (Debian 12 <-> 13) is refused with one message
    mark = pathlib.Path(out) / "checkpoint" / "latest.json"
    if comm.Get_rank() == 0:
        saved = mark.read_text()
        meta = json.loads(saved)
        meta["stack"]["dolfinx"] = "0.9.0" if meta["stack"]["dolfinx"].startswith("0.5") else "0.5.2"
        mark.write_text(json.dumps(meta))
    comm.Barrier()
    with pytest.raises(CaseError, match=r"was written with dolfinx 0\.[59].*resumes only on the stack that wrote it"):
        run_case(case, comm, out=out, restart=True, log=lambda *a, **k: None)
    comm.Barrier()
    if comm.Get_rank() == 0:
        mark.write_text(saved)
    comm.Barrier()
    # output settings are not part of the case: a restart may change them
    again = load_case_collective(CASES / "sps_water.toml", [*QUIET, *DEM_CFD, "output.xdmf=false",
                                                            "output.progress_interval=5"], comm)
    s = run_case(again, comm, out=out, restart=True, log=lambda *a, **k: None)
    assert s["diagnostics"]["restarted_from_step"] == 6


def test_restart_refuses_another_rank_count(comm, shared_tmp):
    from mpi4py import MPI

    if comm.Get_size() == 1:
        pytest.skip("needs 2 ranks")
    out = folder(comm, shared_tmp, "ranks")
    sets = [*QUIET, *DEM_CFD, "output.xdmf=false"]
    if comm.Get_rank() == 0:                          # a checkpoint written on 1 rank ...
        case = load_case_collective(CASES / "sps_water.toml", sets, MPI.COMM_SELF)
        run_case(case, MPI.COMM_SELF, out=out, max_steps=7, log=lambda *a, **k: None)
    comm.Barrier()
    case = load_case_collective(CASES / "sps_water.toml", sets, comm)
    with pytest.raises(CaseError, match="written on 1 rank"):     # ... is refused on 2, by every rank
        run_case(case, comm, out=out, restart=True, log=lambda *a, **k: None)


def _wait_for_checkpoint(proc, directory, timeout=120):
    mark = pathlib.Path(directory) / "checkpoint" / "latest.json"
    start = time.monotonic()
    while time.monotonic() - start < timeout and proc.poll() is None:
        if mark.exists():
            return json.loads(mark.read_text())
        time.sleep(0.02)
    return None


@pytest.mark.slow   # 24 s; tests/test_errors.py reads output after a stop
def test_killed_run_leaves_valid_output_and_resumes(rank0_only, tmp_path):
    """SIGKILL after the first checkpoint: the CSV rows are whole, every time the XDMF index
    names has its HDF5 data (ParaView opens fluid and particles), and --restart completes the
    run to the same result as an uninterrupted one (both on 1 rank)."""
    from mpi4py import MPI

    overrides = [*QUIET, *DEM_CFD, "numerics.t_end=9.36e-3"]
    case = load_case_collective(CASES / "sps_water.toml", overrides, MPI.COMM_SELF)
    run_case(case, MPI.COMM_SELF, out=tmp_path / "whole", log=lambda *a, **k: None)   # the same on 1 rank
    sets = [a for s in overrides for a in ("--set", s)]
    args = fesed_command("run", CASES / "sps_water.toml", *sets)
    out = tmp_path / "killed"
    proc = subprocess.Popen([*args, "--out", str(out)], cwd=REPO, env=clean_env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    mark = _wait_for_checkpoint(proc, out)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert mark is not None and proc.returncode == -signal.SIGKILL, "the run ended before it could be killed"
    assert not (out / "summary.json").exists()
    head, rows = csv_rows(out / "timeseries.csv")              # every row whole
    assert rows.shape[1] == len(head.split(",")) and rows[-1, 0] >= mark["time"] - 1e-12
    assert np.allclose(xdmf_times(out / "particles.xdmf"), rows[:, 0], rtol=1e-11, atol=0)   # 12 printed digits
    particle_arrays(out), fluid_arrays(out)                    # every indexed dataset reads
    if shutil.which("pvpython"):
        script = tmp_path / "read.py"
        script.write_text(PV_BOTH)
        p = subprocess.run(["pvpython", str(script), str(out / "fluid.xdmf"), str(out / "particles.xdmf")],
                           capture_output=True, text=True, env=clean_env(), timeout=180)
        lines = [ln.split() for ln in p.stdout.splitlines() if ln.startswith("PV ")]
        assert len(lines) == 2 and lines[0][1] == lines[1][1], p.stdout + p.stderr
    resumed = subprocess.run([*args, "--out", str(out), "--restart"], cwd=REPO, env=clean_env(),
                             capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    assert "restart: from the checkpoint at step" in resumed.stdout
    sw = json.loads((tmp_path / "whole" / "summary.json").read_text())
    sr = json.loads((out / "summary.json").read_text())
    assert sr["diagnostics"]["restarted_from_step"] >= mark["step"]
    assert_same_results(sw, sr, tmp_path / "whole", out, fluid=True)


def test_cli_restart_without_checkpoint_is_one_clear_error(rank0_only, tmp_path):
    p = fesed("run", CASES / "sps_water.toml", "--restart", "--out", tmp_path / "none")
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert "--restart: no checkpoint" in p.stderr
    assert not (tmp_path / "none").exists()                    # refused before any output
