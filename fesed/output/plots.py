"""The figure of one run (``fesed plot RUN_DIR``): what its ``timeseries.csv`` holds, against
the reference the run was measured by (its ``summary.json``).

Panels, each where the run recorded it:

- settling velocity (downward positive) against the analytic one (seed eq 18 for a sphere,
  eq 20 for a block, the drag law's force balance in general), and its relative error;
- a suspension's hindered settling velocity against Richardson-Zaki and the drag law's mean
  field;
- the Kynch picture of a suspension settling into a sediment: the interface and the bed
  surface against time, the interface line fitted over the hindered phase, the slope
  Richardson-Zaki gives and the bed surface's rise that the fitted speed gives by Kynch's
  construction, and the sediment's porosity profile at the end
  (fesed/verification/suspensions.py);
- a bed's pressure drop against its buoyant weight per area (fesed/verification/beds.py);
- the particles' kinetic energy (log scale), where there are more than one.

:func:`panels` gives the data (what a test checks); :func:`plot_run` draws it.
"""

import dataclasses
import json
import pathlib

import numpy as np

from fesed.output.results import series_columns

#: The name of the figure in the run's folder.
FIGURE = "run.png"


@dataclasses.dataclass(frozen=True)
class Line:
    label: str
    x: np.ndarray
    y: np.ndarray
    style: str = "-"


@dataclasses.dataclass(frozen=True)
class Panel:
    title: str
    xlabel: str
    ylabel: str
    lines: tuple
    log_y: bool = False


def read_run(folder):
    """(time-series columns, summary) of a results folder; ValueError naming what is missing. A
    run still going (or stopped) has no summary.json yet: its samples are drawn without the
    references the summary holds."""
    folder = pathlib.Path(folder)
    series, summary = folder / "timeseries.csv", folder / "summary.json"
    if not series.is_file():
        raise ValueError(f"{folder}: no timeseries.csv (a results folder of `fesed run` holds timeseries.csv "
                         "and summary.json)")
    columns = series_columns(series.read_text())
    if len(columns["t [s]"]) == 0:
        raise ValueError(f"{series}: no samples yet")
    return columns, json.loads(summary.read_text()) if summary.is_file() else {}


def _find(tree, key):
    """The first value of ``key`` in a nested dict (the reports nest theirs by scene)."""
    if isinstance(tree, dict):
        if key in tree:
            return tree[key]
        for value in tree.values():
            found = _find(value, key)
            if found is not None:
                return found
    return None


def _velocity(t, s, diag):
    v = -s["v_mean_z [m/s]"]
    kind = (diag.get("reference") or {}).get("kind") or "analytic"
    ref = None
    if "v_reference_z [m/s]" in s:
        ref = -s["v_reference_z [m/s]"]
    elif diag.get("terminal_velocity_reference") is not None:
        ref = np.full(len(t), abs(diag["terminal_velocity_reference"]))
    lines = [Line("fesed", t, 1e3 * v)] + ([Line(kind, t, 1e3 * ref, "--")] if ref is not None else [])
    out = [Panel("settling velocity", "t [s]", "settling velocity [mm/s]", tuple(lines))]
    if ref is not None:
        err = np.abs(s["relative_error [-]"]) if "relative_error [-]" in s else np.abs(v / ref - 1.0)
        keep = err > 0
        out.append(Panel("relative error against the analytic velocity", "t [s]", "|v / v_ref - 1|",
                         (Line("fesed", t[keep], err[keep]),), log_y=True))
    return out


def _hindered(t, s, diag):
    lines = [Line("fesed", t, 1e3 * s["hindered_settling_velocity [m/s]"])]
    ref = diag.get("hindered_settling") or {}
    for key, label, style in (("richardson_zaki", "Richardson-Zaki", "--"), ("drag_law_mean_field", "the drag law's mean field", ":")):
        if ref.get(key) is not None:
            lines.append(Line(label, t[[0, -1]], np.full(2, 1e3 * ref[key]), style))
    return [Panel("hindered settling velocity U_s = eps (u_f - v_p)", "t [s]", "U_s [mm/s]", tuple(lines))]


def _kynch(t, s, diag):
    top, bed = 1e3 * s["interface_height [m]"], 1e3 * s["bed_surface_height [m]"]
    lines = [Line("interface (suspension / clear fluid)", t, top), Line("bed surface", t, bed)]
    sed, hindered = diag.get("sediment") or {}, diag.get("hindered_settling") or {}
    speed = sed.get("interface_speed")
    if speed is not None:
        lo, hi = sed["interface_fit_window"]
        w = (t >= lo) & (t <= hi)
        fit = np.polyfit(t[w], top[w], 1)
        ends = np.array([lo, hi])
        lines.append(Line(f"fit over {lo:.3g}-{hi:.3g} s: {speed * 1e3:.3g} mm/s", ends, np.polyval(fit, ends), ":"))
        rz = hindered.get("richardson_zaki")
        if rz is not None:
            mid = 0.5 * (lo + hi)
            lines.append(Line(f"Richardson-Zaki: {rz * 1e3:.3g} mm/s", ends, np.polyval(fit, mid) - 1e3 * rz * (ends - mid),
                              "--"))
        phi0 = 1.0 - hindered.get("porosity", np.nan)
        if "bed_porosity" in sed and 0.0 < phi0 < 1.0 - sed["bed_porosity"]:
            rise = phi0 * speed / (1.0 - sed["bed_porosity"] - phi0)     # Kynch: the bed's front
            ends = np.array([0.0, sed["bed_height"] / rise])
            lines.append(Line(f"Kynch's bed surface, phi0 U / (phi_bed - phi0): {rise * 1e3:.3g} mm/s", ends,
                              1e3 * rise * ends, "-."))
    out = [Panel("Kynch picture", "t [s]", "height [mm]", tuple(lines))]
    if "profile_edges" in sed:
        edges, phi = np.asarray(sed["profile_edges"]), np.asarray(sed["profile_solid_fraction"])
        mid = 0.5e3 * (edges[1:] + edges[:-1])
        out.append(Panel("the sediment's porosity profile at the end", "porosity", "height [mm]",
                         (Line("fesed", 1.0 - phi, mid, ".-"),)))
    return out


def _pressure_drop(t, s, diag):
    lines = [Line("pressure drop", t, s["pressure_drop [Pa]"])]
    weight = _find(diag, "buoyant_weight_per_area")
    if weight is not None:
        lines.append(Line("buoyant weight per area", t[[0, -1]], np.full(2, weight), "--"))
    return [Panel("pressure drop across the bed", "t [s]", "pressure drop [Pa]", tuple(lines))]


def panels(folder):
    """The figure's panels for the run in ``folder`` (module docstring), in order."""
    s, summary = read_run(folder)
    diag, t = summary.get("diagnostics", {}), s["t [s]"]
    out = []
    if "v_mean_z [m/s]" in s:
        out += _velocity(t, s, diag)
    if "hindered_settling_velocity [m/s]" in s:
        out += _hindered(t, s, diag)
    if "interface_height [m]" in s and "bed_surface_height [m]" in s:
        out += _kynch(t, s, diag)
    if "pressure_drop [Pa]" in s:
        out += _pressure_drop(t, s, diag)
    if "kinetic_energy [J]" in s and diag.get("particles", 2) > 1:     # one sphere: its velocity says it
        ke = s["kinetic_energy [J]"]
        keep = ke > 0
        if keep.any():
            out.append(Panel("kinetic energy of the particles", "t [s]", "kinetic energy [J]",
                             (Line("fesed", t[keep], ke[keep]),), log_y=True))
    if not out:
        raise ValueError(f"{folder}: its time series has nothing this figure draws ({', '.join(s)})")
    return out


def plot_run(folder, out=None):
    """Draw :func:`panels` of ``folder`` into ``out`` (default ``folder/run.png``); the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    found = panels(folder)
    out = pathlib.Path(out) if out else pathlib.Path(folder) / FIGURE
    cols = min(2, len(found))
    rows = (len(found) + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(6.0 * cols, 4.0 * rows), squeeze=False)
    for ax, panel in zip(axes.flat, found):
        for line in panel.lines:
            ax.plot(line.x, line.y, line.style, label=line.label)
        if panel.log_y:
            ax.set_yscale("log")
        ax.set(title=panel.title, xlabel=panel.xlabel, ylabel=panel.ylabel)
        ax.grid(alpha=0.3)
        if len(panel.lines) > 1:
            ax.legend(fontsize=8)
    for ax in list(axes.flat)[len(found):]:
        ax.set_visible(False)
    fig.suptitle(str(pathlib.Path(folder)), fontsize=9)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
