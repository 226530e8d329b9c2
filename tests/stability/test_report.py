"""scripts/stability_report.py ``--measure``: it measures a finished run only where the case the run
recorded is the hard case's as it is now."""

import dataclasses
import importlib.util
import json
import pathlib

import pytest

from fesed.parallel import load_case_collective
from fesed.verification.hard_cases import hard_case

from tests.conftest import CASES

SCRIPT = pathlib.Path(__file__).resolve().parents[2] / "scripts" / "stability_report.py"


def _report():
    spec = importlib.util.spec_from_file_location("stability_report", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_measure_takes_a_run_of_the_hard_case_and_refuses_another(comm, rank_tmp):
    report = _report()
    hc = hard_case("sph_block_eps_090_50ms")
    case = load_case_collective(CASES / hc.case, list(hc.overrides), comm)
    recorded = json.loads(json.dumps(dataclasses.asdict(case), default=str))
    recorded["source"] = "/elsewhere/cases/cpb_090.toml"            # where it ran does not matter
    (rank_tmp / "summary.json").write_text(json.dumps({"case": recorded, "wall_time": 1.0}))
    assert report._finished_run(rank_tmp, case)["wall_time"] == 1.0
    recorded["numerics"]["sph"]["conserve_volume"] = False          # the case before a setting changed
    (rank_tmp / "summary.json").write_text(json.dumps({"case": recorded}))
    with pytest.raises(SystemExit, match="differs in: numerics"):
        report._finished_run(rank_tmp, case)
    with pytest.raises(SystemExit, match="no summary.json"):
        report._finished_run(rank_tmp / "missing", case)


def test_only_runs_the_cases_it_names_slow_or_not():
    report = _report()
    slow = hard_case("sph_block_eps_060_50ms")
    assert slow.slow and report.select([slow.name], False) == [slow]
    assert slow not in report.select(None, False) and slow in report.select(None, True)
    with pytest.raises(ValueError, match="no hard case 'nope'"):
        report.select(["nope", slow.name], False)
