"""The study machinery against brute force and known answers: Pareto front, cheapest setting,
observed order and Richardson extrapolation, per-point peak memory, the resumable journal,
and the tables and figures drawn from records."""

import itertools
import json

import numpy as np
import pytest

from fesed.study import figures, report
from fesed.study.convergence import observed_order, pairwise_orders, richardson
from fesed.study.memory import PeakMemory
from fesed.study.pareto import cheapest_reaching, pareto_front
from fesed.study.sweep import StudyPoint, run_sweep


def dominated(i, costs, errors):
    return any(costs[j] <= costs[i] and errors[j] <= errors[i] and (costs[j] < costs[i] or errors[j] < errors[i])
               for j in range(len(costs)) if j != i)


@pytest.mark.parametrize("seed", range(5))
def test_pareto_front_is_exactly_the_non_dominated_points(seed):
    rng = np.random.default_rng(seed)
    costs = list(rng.integers(1, 8, 30).astype(float))    # ties in cost and error on purpose
    errors = list(rng.integers(1, 8, 30).astype(float))
    front = pareto_front(costs, errors)
    expected = {i for i in range(30) if not dominated(i, costs, errors)}
    # of exact duplicates on the front only the first is kept
    unique = {i for i in expected if not any((costs[j], errors[j]) == (costs[i], errors[i]) for j in expected if j < i)}
    assert set(front) == unique
    assert [costs[i] for i in front] == sorted(costs[i] for i in front)


def test_pareto_front_skips_missing_errors_and_cheapest_reaching_brute_force():
    costs = [1.0, 2.0, 3.0, 4.0, 5.0]
    errors = [0.2, None, 0.05, 0.08, 0.001]
    assert pareto_front(costs, errors) == [0, 2, 4]
    for target in (0.5, 0.1, 0.05, 0.01, 0.001, 1e-4):
        ok = [i for i in range(5) if errors[i] is not None and errors[i] <= target]
        expected = min(ok, key=lambda i: costs[i]) if ok else None
        assert cheapest_reaching(costs, errors, target) == expected


def test_observed_order_and_richardson_recover_a_known_expansion():
    f0, c, p, r = 1.25, 3.0, 2.0, np.sqrt(2)
    hs = [1e-3 / r**k for k in range(3)]
    vals = [f0 + c * h**p + 0.0 * h**3 for h in hs]
    assert observed_order(vals, r) == pytest.approx(p, rel=1e-9)
    value, order = richardson(vals, r)
    assert order == pytest.approx(p, rel=1e-9)
    assert value == pytest.approx(f0, rel=1e-12)
    errs = [c * h**3 for h in hs]
    assert pairwise_orders(hs, errs) == pytest.approx([3.0, 3.0])
    assert observed_order([1.0, 1.1, 1.0], r) is None              # oscillating: no asymptotic range
    assert richardson([1.0, 1.1, 1.0], r) == (None, None)


def test_peak_memory_is_per_block():
    with PeakMemory() as first:
        block = np.ones(200 * 2**20 // 8)                          # 200 MiB, touched
        block[::512] += 1.0
    del block
    with PeakMemory() as second:
        pass
    if not first.scoped:
        pytest.skip("this kernel cannot reset the peak resident set (/proc/self/clear_refs)")
    assert first.mb - second.mb > 190.0


def fake_record(point, calls):
    calls.append(point.key)
    return {"key": point.key, "scene": point.scene, "method": point.method, "knob": point.knob,
            "value": point.value, "error": 0.1 / point.value, "core_s": point.value, "wall_s": point.value,
            "peak_mb_total": 1.0}


def test_sweep_resumes_without_rerunning_finished_points(comm, rank_tmp, monkeypatch):
    import fesed.study.sweep as sweep

    calls = []
    monkeypatch.setattr(sweep, "run_point", lambda p, c, out, log=print, max_steps=None: fake_record(p, calls))
    points = [StudyPoint("sps_water", "dem-cfd", "kernel_width", v, (f"numerics.kernel_width={v}",))
              for v in (1.0, 2.0, 3.0)]
    first = run_sweep("t", points[:2], comm, rank_tmp, log=lambda *a: None)
    assert len(calls) == 2 + 1                                     # one untimed warm-up, two points
    journal = rank_tmp / "points.jsonl"
    if comm.Get_rank() == 0:
        with open(journal, "a") as f:
            f.write('{"key": "cut-by-a-ki')                        # a line cut by a kill
    comm.Barrier()
    calls.clear()
    again = run_sweep("t", points, comm, rank_tmp, log=lambda *a: None)
    assert calls == [points[2].key] * 2                            # warm-up + the one missing point
    assert again[:2] == first
    if comm.Get_rank() == 0:
        keys = [json.loads(line)["key"] for line in journal.read_text().splitlines() if line.endswith("}")]
        assert keys == [p.key for p in points]


def test_sweep_reruns_a_point_whose_case_file_changed(comm, rank_tmp, shared_tmp, monkeypatch):
    """The journal keeps each point's case-file digest: the same file is not run again, an
    edited one is; a record without a digest (an older journal) is taken as it is."""
    import fesed.study.sweep as sweep

    calls = []
    monkeypatch.setattr(sweep, "run_point", lambda p, c, out, log=print, max_steps=None: fake_record(p, calls))
    cases = shared_tmp("digest_cases")           # one case file for every rank (its path is in the key)

    def write(text):
        if comm.Get_rank() == 0:
            (cases / "scene.toml").write_text(text)
        comm.Barrier()

    write("# one\n")
    point = StudyPoint("scene", "dem-cfd", "kernel_width", 1.0, case_dir=str(cases))
    out = rank_tmp / "study"
    first = run_sweep("t", [point], comm, out, log=lambda *a: None, warm_up=False)
    assert calls == [point.key] and first[0]["case_digest"] == point.case_digest
    assert run_sweep("t", [point], comm, out, log=lambda *a: None, warm_up=False) == first and len(calls) == 1
    write("# two\n")
    again = run_sweep("t", [point], comm, out, log=lambda *a: None, warm_up=False)
    assert len(calls) == 2 and again[0]["case_digest"] == point.case_digest != first[0]["case_digest"]
    older = StudyPoint("scene", "dem-cfd", "kernel_width", 2.0, ("numerics.kernel_width=2.0",), case_dir=str(cases))
    if comm.Get_rank() == 0:
        with open(out / "points.jsonl", "a") as f:
            f.write(json.dumps(fake_record(older, [])) + "\n")
    comm.Barrier()
    run_sweep("t", [older], comm, out, log=lambda *a: None, warm_up=False)
    assert len(calls) == 2


def test_point_keys_depend_on_the_setting_only():
    a = StudyPoint("sps_water", "dem-cfd", "x", 1.0, ("a=1", "b=2"))
    b = StudyPoint("sps_water", "dem-cfd", "other label", 9.0, ("b=2", "a=1"))
    c = StudyPoint("sps_water", "sph-dem", "x", 1.0, ("a=1", "b=2"))
    assert a.key == b.key and a.key != c.key


def record(scene, method, value, error, core, **kw):
    base = {"scene": scene, "method": method, "knob": "kernel_width", "value": value, "error": error, "core_s": core,
            "wall_s": core / 2, "one_way": False, "coupling": "two-way", "cell_size": 1e-3, "kernel_radius": value,
            "dem_substeps": 10, "sph_spacing": 1e-3, "smoothing_factor": 1.5, "sound_speed": 1.0, "peak_mb_total": 100.0,
            "on_plateau": True, "terminal_velocity": 1.0 + error, "reference": 1.0, "key": f"{scene}{method}{value}"}
    return {**base, **kw}


def test_tables_and_error_cost_plot(tmp_path):
    recs = [record("sps_water", "dem-cfd", 1e-3, 0.02, 10.0), record("sps_water", "dem-cfd", 2e-3, 0.004, 12.0),
            record("sps_water", "dem-cfd", 3e-3, 0.03, 40.0), record("sps_water", "sph-dem", 1e-3, 0.0005, 30.0)]
    table = report.cheapest_table(recs)
    dem = next(line for line in table.splitlines() if "DEM-CFD" in line)
    cells = [c.strip() for c in dem.split("|")[3:6]]
    assert "R 1 mm" in cells[0] and "R 2 mm" in cells[1] and cells[2] == "not reached"
    sph = next(line for line in table.splitlines() if "SPH-DEM" in line)
    assert "not reached" not in sph
    drifting = recs + [record("cpb", "dem-cfd", 1e-3, 0.0001, 1.0, on_plateau=False)]
    row = next(line for line in report.cheapest_table(drifting).splitlines() if line.startswith("| cpb"))
    assert row.count("not reached") == 3 and "not on a plateau" in row    # no terminal velocity, no target
    points = report.points_table(recs)
    marks = [line.rstrip("| ").endswith("*") for line in points.splitlines()[2:]]
    assert marks == [True, True, False, True]                      # the 40 core-s point is dominated
    report.write_csv(recs, tmp_path / "a.csv")
    assert (tmp_path / "a.csv").read_text().count("\n") == 5
    assert report.plot_error_cost(recs, tmp_path / "a.png", "t").stat().st_size > 10_000


def test_seed_figures_render_from_records(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    t = np.linspace(0, 0.02, 50)
    v = 9e-3 * (1 - np.exp(-t / 1.56e-3))
    run.joinpath("timeseries.csv").write_text("t [s],v_mean_z [m/s]\n" + "".join(f"{a},{-b}\n" for a, b in zip(t, v)))
    fig1 = [record(s, m, 0.0, 0.01, 1.0, run_dir=str(run), reference=9e-3, one_way=ow, coupling="x")
            for s, m, ow in itertools.product(("sps_water", "sps_water_glycerol"), ("dem-cfd", "sph-dem"), (False, True))]
    fig2 = [record("sps_water", m, rho, 0.01 * rho / 1000, 1.0, drag_law=law, reynolds=rho / 1000)
            for m in ("dem-cfd", "sph-dem") for law in ("stokes", "di_felice") for rho in (1500.0, 5000.0)]
    fig4 = [record(f"cpb_0{round(100 * eps)}", m, 1e-3, 0.02, 1.0) for m in ("dem-cfd", "sph-dem") for eps in (0.6, 0.8)]
    fig5 = [record("sps_water", "dem-cfd", r, 0.01 * r, 1.0) for r in (2, 10, 50)]
    for path in (figures.figure1(fig1, tmp_path / "1.png"), figures.figure2(fig2, tmp_path / "2.png"),
                 figures.figure4(fig4, tmp_path / "4.png"), figures.figure5(fig5, tmp_path / "5.png")):
        assert path.stat().st_size > 10_000
