"""The figure of a run (fesed/output/plots.py, ``fesed plot``): each panel draws the columns and
references of the results folder it is given, checked on folders whose values are known, and
the command writes a PNG from a real run's folder on 1 and 2 ranks."""

import json

import numpy as np
import pytest

from fesed.output.plots import panels, plot_run
from tests.test_cli import fesed_side_by_side


def folder(tmp_path, columns, diagnostics):
    """A results folder with ``columns`` (name -> values) as timeseries.csv."""
    names = list(columns)
    rows = np.column_stack([columns[n] for n in names])
    text = ",".join(names) + "\n" + "\n".join(",".join(f"{v:.17g}" for v in row) for row in rows) + "\n"
    (tmp_path / "timeseries.csv").write_text(text)
    (tmp_path / "summary.json").write_text(json.dumps({"diagnostics": diagnostics}))
    return tmp_path


def by_title(found):
    return {p.title: p for p in found}


def test_the_velocity_panels_draw_the_run_against_its_reference(tmp_path):
    t = np.linspace(0.0, 1e-2, 11)
    ref = -9e-3 * (1 - np.exp(-t / 1.5e-3))
    v = ref * (1 + 2e-3)
    cols = {"t [s]": t, "v_mean_z [m/s]": v, "kinetic_energy [J]": 1e-14 * (v / v[-1]) ** 2,
            "v_reference_z [m/s]": ref, "relative_error [-]": np.r_[0.0, v[1:] / ref[1:] - 1]}
    found = by_title(panels(folder(tmp_path, cols, {"particles": 1, "reference": {"kind": "seed eq 18"}})))
    assert list(found) == ["settling velocity", "relative error against the analytic velocity"]   # one sphere: no KE
    run, analytic = found["settling velocity"].lines
    assert np.array_equal(run.y, -1e3 * v) and np.array_equal(analytic.y, -1e3 * ref) and analytic.label == "seed eq 18"
    err = found["relative error against the analytic velocity"]
    assert err.log_y and np.array_equal(err.lines[0].x, t[1:]) and np.allclose(err.lines[0].y, 2e-3, rtol=1e-12)


def test_a_block_is_measured_against_its_terminal_velocity_and_shows_its_energy(tmp_path):
    t = np.linspace(0.0, 5e-2, 6)
    v = -np.array([0.0, 0.85, 0.87, 0.87, 0.87, 0.87]) * 1e-3
    cols = {"t [s]": t, "v_mean_z [m/s]": v, "kinetic_energy [J]": np.r_[0.0, np.full(5, 2.5e-11)]}
    found = by_title(panels(folder(tmp_path, cols, {"particles": 3078, "terminal_velocity_reference": -8.13e-4})))
    assert np.allclose(found["settling velocity"].lines[1].y, 0.813, rtol=1e-12)
    assert np.allclose(found["relative error against the analytic velocity"].lines[0].y, np.r_[1.0, 0.85 / 0.813 - 1,
                                                                                              np.full(4, 0.87 / 0.813 - 1)])
    ke = found["kinetic energy of the particles"]
    assert ke.log_y and np.array_equal(ke.lines[0].x, t[1:])                 # zero has no place on a log axis


def test_the_kynch_panel_draws_the_fit_and_richardson_zaki_s_slope(tmp_path):
    """An interface falling at 0.5 mm/s and a bed rising at 0.2 mm/s: the fitted line is the
    interface itself over its window, the Richardson-Zaki line (0.6 mm/s) crosses it at the
    window's middle, Kynch's bed front rises at phi0 U / (phi_bed - phi0); a bed's pressure drop
    is drawn against its buoyant weight per area."""
    t = np.linspace(0.0, 2.0, 21)
    top, bed = 4e-3 - 5e-4 * t, 2e-4 * t
    diag = {"particles": 1528, "sediment": {"interface_speed": 5e-4, "interface_fit_window": [0.4, 1.2],
                                            "profile_edges": [0.0, 1e-4, 2e-4], "profile_solid_fraction": [0.6, 0.5],
                                            "bed_porosity": 0.4, "bed_height": 1e-3},
            "hindered_settling": {"richardson_zaki": 6e-4, "porosity": 0.8}, "bed": {"buoyant_weight_per_area": 17.7}}
    diag["hindered_settling"]["drag_law_mean_field"] = 6.2e-4
    cols = {"t [s]": t, "interface_height [m]": top, "bed_surface_height [m]": bed, "pressure_drop [Pa]": np.full(21, 17.5),
            "hindered_settling_velocity [m/s]": np.full(21, 5e-4)}
    found = by_title(panels(folder(tmp_path, cols, diag)))
    interface, surface, fit, rz, kynch = found["Kynch picture"].lines
    # phi0 U / (phi_bed - phi0) = 0.2 x 0.5 / 0.4 mm/s, from the bottom to the bed's final height
    assert np.allclose(kynch.x, [0.0, 4.0], rtol=1e-12) and np.allclose(kynch.y, [0.0, 1.0], rtol=1e-12)
    assert np.array_equal(interface.y, 1e3 * top) and np.array_equal(surface.y, 1e3 * bed)
    assert np.array_equal(fit.x, [0.4, 1.2]) and np.allclose(fit.y, 1e3 * (4e-3 - 5e-4 * fit.x), rtol=1e-12)
    assert np.polyfit(rz.x, rz.y, 1)[0] == pytest.approx(-0.6, rel=1e-12)
    assert 0.5 * rz.y.sum() == pytest.approx(0.5 * fit.y.sum(), rel=1e-12)          # they cross at the middle
    measured, rz_line, mean_field = found["hindered settling velocity U_s = eps (u_f - v_p)"].lines
    assert np.array_equal(measured.y, np.full(21, 0.5)) and np.allclose([rz_line.y, mean_field.y], [[0.6] * 2, [0.62] * 2])
    (profile,) = found["the sediment's porosity profile at the end"].lines
    assert np.allclose(profile.x, [0.4, 0.5], rtol=1e-12) and np.allclose(profile.y, [0.05, 0.15], rtol=1e-12)
    drop, weight = found["pressure drop across the bed"].lines
    assert np.array_equal(drop.y, np.full(21, 17.5)) and np.array_equal(weight.y, [17.7, 17.7])


def test_a_run_without_its_summary_yet_is_drawn_without_references(tmp_path):
    t = np.linspace(0.0, 1e-2, 5)
    folder(tmp_path, {"t [s]": t, "v_mean_z [m/s]": -t, "interface_height [m]": 4e-3 - t, "bed_surface_height [m]": t}, {})
    (tmp_path / "summary.json").unlink()
    found = by_title(panels(tmp_path))
    assert [len(found[k].lines) for k in ("settling velocity", "Kynch picture")] == [1, 2]


def test_a_folder_without_results_is_one_clear_error(tmp_path):
    with pytest.raises(ValueError, match="no timeseries.csv"):
        panels(tmp_path)
    with pytest.raises(ValueError, match="nothing this figure draws"):
        panels(folder(tmp_path, {"t [s]": np.zeros(2), "other [-]": np.zeros(2)}, {}))


def test_plot_command_writes_the_figure_of_a_run(rank0_only, one_way_run, tmp_path):
    """On 2 ranks (rank 0 draws); in this process, into the run's folder."""
    ranks = 2
    run, folder = one_way_run
    assert run.returncode == 0, run.stderr
    p, bad = fesed_side_by_side(("plot", folder, "--out", tmp_path / "v.png"), ("plot", tmp_path / "none"),
                                ranks=[ranks, ranks])
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == f"fesed plot: wrote {tmp_path / 'v.png'}"
    assert (tmp_path / "v.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert plot_run(folder) == folder / "run.png" and (folder / "run.png").is_file()
    assert bad.returncode == 2 and bad.stdout == ""
    lines = [ln for ln in bad.stderr.splitlines() if ln.startswith("fesed:")]    # (mpirun adds its own lines)
    assert lines == [f"fesed: {tmp_path / 'none'}: no timeseries.csv (a results folder of `fesed run` holds "
                     "timeseries.csv and summary.json)"] and "Traceback" not in bad.stderr
