"""Tables and plots of a study's records: CSV, markdown with the Pareto front and the cheapest
setting per error target, and log-log plots of error against cost (core-seconds)."""

import csv
import math
import pathlib

from fesed.study.pareto import cheapest_reaching, pareto_front

#: Error targets of the accuracy-cost study (relative).
TARGETS = (0.05, 0.01, 0.001)
METHOD_STYLE = {"dem-cfd": ("tab:blue", "o", "DEM-CFD"), "sph-dem": ("tab:red", "s", "SPH-DEM")}
CSV_COLUMNS = ("scene", "method", "coupling", "knob", "value", "setting", "error", "terminal_velocity", "reference",
               "on_plateau", "wall_s", "core_s", "ranks", "peak_mb_total", "peak_mb_rank", "cell_size",
               "kernel_radius", "sph_spacing", "smoothing_factor", "sound_speed", "dt_fluid", "dt_dem",
               "dem_substeps", "fluid_dofs", "sph_particles", "particles", "fluid_steps", "dem_steps", "reynolds",
               "drag_law", "key")


def setting(r):
    """The run's setting in words, e.g. ``h 0.5 mm, R 1 mm, dt/dt_DEM 10``."""
    if r["one_way"]:
        return "one-way (fluid at rest, not solved)"
    if r["method"] == "dem-cfd":
        porosity = "cell volumes" if r["kernel_radius"] is None else f"R {_mm(r['kernel_radius'])} mm"
        step = f", dt {1e3 * r['dt_fluid']:.3g} ms" if r["knob"] == "fluid_step" else ""
        return f"h {_mm(r['cell_size'])} mm, {porosity}, dt/dt_DEM {r['dem_substeps']}{step}"
    return (f"dx {_mm(r['sph_spacing'])} mm, h/dx {r['smoothing_factor']:g}, c {r['sound_speed']:.3g} m/s")


def _mm(x):
    return f"{1e3 * x:.3g}" if x is not None else "-"


def write_csv(records, path):
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(CSV_COLUMNS)
        for r in records:
            row = {**r, "setting": setting(r)}
            w.writerow([_cell(row.get(c)) for c in CSV_COLUMNS])


def _cell(v):
    if isinstance(v, float):
        return f"{v:.6g}"
    return "" if v is None else v


def groups(records):
    """Records by (scene, method), in first-seen order."""
    out = {}
    for r in records:
        out.setdefault((r["scene"], r["method"]), []).append(r)
    return out


def cheapest_table(records, notes=None):
    """Markdown: for each scene and method, the cheapest setting reaching each target. A run
    whose velocity was not on a plateau at its end has no terminal velocity and reaches none."""
    notes = notes or {}
    head = "| scene | method | " + " | ".join(f"≤ {100 * t:g} %" for t in TARGETS) + " | best on the ladder |"
    lines = [head, "|---|---|" + "---|" * (len(TARGETS) + 1)]
    for (scene, method), rs in groups(records).items():
        costs = [r["core_s"] for r in rs]
        errors = [None if r.get("on_plateau") is False else r["error"] for r in rs]
        cells = []
        for t in TARGETS:
            i = cheapest_reaching(costs, errors, t)
            cells.append("not reached" if i is None else f"{setting(rs[i])} ({rs[i]['core_s']:.0f} core-s)")
        valid = [i for i, r in enumerate(rs) if r["error"] is not None]
        best = min(valid, key=lambda i: rs[i]["error"]) if valid else None
        best_text = "-" if best is None else f"{100 * rs[best]['error']:.3g} % at {setting(rs[best])}"
        if best is not None and errors[best] is None:
            best_text += " (not on a plateau at t_end)"
        note = notes.get((scene, method))
        lines.append(f"| {scene} | {_label(method)} | " + " | ".join(cells) + f" | {best_text}"
                     + (f"; {note}" if note else "") + " |")
    return "\n".join(lines)


def points_table(records):
    """Markdown: every point, grouped by scene and method, cheapest first; * marks the Pareto front."""
    lines = ["| scene | method | knob | setting | error [%] | wall [s] | core-s | peak memory [MB] | Pareto |",
             "|---|---|---|---|---|---|---|---|---|"]
    for (scene, method), rs in groups(records).items():
        front = set(pareto_front([r["core_s"] for r in rs], [r["error"] for r in rs]))
        order = sorted(range(len(rs)), key=lambda i: rs[i]["core_s"])
        for i in order:
            r = rs[i]
            err = "-" if r["error"] is None else f"{100 * r['error']:.3g}"
            if r["error"] is not None and r.get("on_plateau") is False:
                err += " (no plateau)"
            lines.append(f"| {scene} | {_label(method)} | {r['knob']} | {setting(r)} | {err} | {r['wall_s']:.1f} | "
                         f"{r['core_s']:.1f} | {r['peak_mb_total']:.0f}{'' if r.get('memory_trimmed') else ' †'} | "
                         f"{'*' if i in front else ''} |")
    return "\n".join(lines)


#: Legend of the mark on memory measured before freed heap was returned to the OS per point.
UNTRIMMED = ("† the process's high-water mark, which includes heap that earlier points of the same sweep "
             "left behind (measured before fesed/study/memory.py returned freed heap to the OS first)")


def _label(method):
    return METHOD_STYLE.get(method, (None, None, method))[2]


def plot_error_cost(records, path, title, ylabel="terminal-velocity error [%]"):
    """Log-log error [%] against core-seconds, one panel per scene, Pareto front per method."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    scenes = list(dict.fromkeys(r["scene"] for r in records if r["error"] is not None))
    if not scenes:
        return None
    ncol = min(3, len(scenes))
    nrow = math.ceil(len(scenes) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.6 * ncol, 3.8 * nrow), squeeze=False)
    for ax, scene in zip(axes.flat, scenes):
        for method, (color, marker, label) in METHOD_STYLE.items():
            rs = [r for r in records if r["scene"] == scene and r["method"] == method and r["error"] is not None]
            if not rs:
                continue
            x = [r["core_s"] for r in rs]
            y = [max(100 * r["error"], 1e-4) for r in rs]
            ax.loglog(x, y, marker, color=color, mfc="none", label=label)
            front = pareto_front(x, y)
            ax.loglog([x[i] for i in front], [y[i] for i in front], "-", color=color, lw=1.2,
                      label=f"{label} Pareto front")
        for t in TARGETS:
            ax.axhline(100 * t, color="0.6", lw=0.7, ls=":")
        ax.set_title(scene)
        ax.set_xlabel("cost [core-s]")
        ax.set_ylabel(ylabel)
        ax.grid(True, which="major", alpha=0.3)
        lo, hi = ax.get_xlim()
        if math.floor(math.log10(lo)) == math.floor(math.log10(hi)):   # within a decade: show the decade
            ax.set_xlim(10.0 ** math.floor(math.log10(lo)), 10.0 ** (math.floor(math.log10(lo)) + 1))
        ax.xaxis.set_minor_formatter(NullFormatter())   # a narrow log range would label every minor tick
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(scenes):]:
        ax.set_visible(False)
    fig.suptitle(title)
    fig.tight_layout()
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
