"""The command line, serial and under mpirun -n 2: runs, results files, clean refusals."""

import csv
import json
import os
import subprocess
import sys

import pytest

from fesed.output.results import versions
from tests.conftest import CASES, REPO

PY = sys.executable


def clean_env():
    """Environment for a nested run: no inherited Open MPI state."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("OMPI_", "PMIX_", "PRTE_", "OPAL_"))}
    env.update(OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
               OMPI_MCA_rmaps_base_oversubscribe="1")
    return env


def fesed_command(*args, ranks=None):
    """The command line of ``fesed args`` (under ``mpirun -n ranks`` where ranks is given)."""
    cmd = [PY, "-m", "fesed", *map(str, args)]
    return ["mpirun", "-n", str(ranks), *cmd] if ranks else cmd


def fesed(*args, ranks=None, timeout=120):
    return subprocess.run(fesed_command(*args, ranks=ranks), cwd=REPO, env=clean_env(), capture_output=True,
                          text=True, timeout=timeout)


def side_by_side(commands, timeout=120):
    """Independent commands (argument lists) run at once, in a clean environment: a serial one
    leaves the second core idle. Their CompletedProcesses, in order."""
    running = [(cmd, subprocess.Popen(cmd, cwd=REPO, env=clean_env(), stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, text=True)) for cmd in commands]
    done = []
    for cmd, p in running:
        out, err = p.communicate(timeout=timeout)
        done.append(subprocess.CompletedProcess(cmd, p.returncode, out, err))
    return done


def fesed_side_by_side(*commands, ranks=None, timeout=120):
    """:func:`side_by_side` of ``fesed`` commands (tuples of arguments), command k on
    ``ranks[k]`` ranks (None: serial)."""
    return side_by_side([fesed_command(*args, ranks=n) for args, n in zip(commands, ranks or [None] * len(commands))],
                        timeout=timeout)


def test_run_writes_results(rank0_only, one_way_run):
    p, out = one_way_run
    assert p.returncode == 0, p.stderr
    assert "one-way" in p.stdout and "error" in p.stdout           # it says what it did
    summary = json.loads((out / "summary.json").read_text())
    assert summary["effects"] == ["gravity", "drag", "buoyancy"]
    assert summary["counters"]["fluid_solves"] == 0
    assert summary["ranks"] == 1 and summary["diagnostics"]["simulated"] is True
    assert summary["diagnostics"]["steps"] == 25
    assert summary["case"]["fluid"]["viscosity"] == 8.9e-4
    import dolfinx, gmsh  # noqa: F401,E401  (the one-way run loads neither: its versions are read, not imported)
    assert summary["versions"] == versions()
    vt = summary["diagnostics"]["reference"]["terminal_velocity"]
    assert vt == pytest.approx(1500 * 9.81 * 1e-8 / (18 * 8.9e-4), rel=1e-12)
    rows = list(csv.reader(open(out / "timeseries.csv")))
    # header + t = 0 + one row per fluid step (10 DEM steps): 10, 20, 25
    assert rows[0][:2] == ["t [s]", "v_mean_z [m/s]"] and len(rows) == 1 + 4


def test_override_reaches_the_run(rank0_only, tmp_path):
    p = fesed("run", CASES / "sps_water.toml", "--one-way", "--out", tmp_path, "--set", "effects.drag.law=di_felice",
              "--set", "fluid.name=air", "--max-steps", 1)
    assert p.returncode == 0, p.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["case"]["fluid"]["density"] == 1.1839
    assert summary["diagnostics"]["reference"]["drag_law"] == "di_felice"


@pytest.mark.parametrize("ranks", [None, 2])
def test_bad_case_is_one_clear_message(rank0_only, tmp_path, ranks):
    out = tmp_path / "never"
    p = fesed("run", CASES / "sps_water.toml", "--set", "fluid.viscosity=-1", "--out", out, ranks=ranks, timeout=60)
    assert p.returncode == 2
    lines = [ln for ln in p.stderr.splitlines() if ln.startswith("fesed:")]
    assert lines == ["fesed: cases/sps_water.toml: fluid.viscosity = -1 is not allowed: must be > 0 Pa s "
                     "(dynamic viscosity)"] or (len(lines) == 1 and "fluid.viscosity = -1" in lines[0]), p.stderr
    assert "Traceback" not in p.stderr + p.stdout
    assert not out.exists()                                      # nothing written


def test_missing_file_and_bad_flags(rank0_only, tmp_path):
    p, q = fesed_side_by_side(("run", tmp_path / "nope.toml"), ("run", CASES / "sps_water.toml", "--max-steps", -3),
                              ranks=[2, None], timeout=60)
    assert p.returncode == 2 and "no such file" in p.stderr and "Traceback" not in p.stderr
    assert q.returncode == 2 and "--max-steps = -3" in q.stderr


def test_two_ranks_run_and_agree(rank0_only, tmp_path):
    p = fesed("run", CASES / "sps_water_glycerol.toml", "--one-way", "--out", tmp_path, "--max-steps", 3, ranks=2)
    assert p.returncode == 0, p.stderr
    assert p.stdout.count("fesed 0.1.0: case") == 1                # rank 0 reports, once
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["ranks"] == 2


def test_list_names_effects_and_laws(rank0_only):
    p = fesed("list")
    assert p.returncode == 0 and "gravity" in p.stdout and "beetstra" in p.stdout


@pytest.mark.parametrize("verbose", [False, True])
def test_compiler_build_lines_show_only_when_verbose(rank0_only, verbose):
    """The form JIT's C compiler driver raises the root logger to INFO itself; its build lines
    must still stay hidden without --verbose."""
    code = ("import logging; from fesed.cli import configure_logging; configure_logging(%r); "
            "logging.root.setLevel(logging.INFO); logging.info('running build_ext'); "
            "logging.warning('a warning')" % verbose)
    err = subprocess.run([PY, "-c", code], capture_output=True, text=True, cwd=REPO, env=clean_env()).stderr
    assert ("running build_ext" in err) == verbose
    assert "a warning" in err
