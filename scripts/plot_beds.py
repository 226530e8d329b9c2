"""Plots of flow-through and settling runs.

    .venv/bin/python scripts/plot_beds.py results/fluidised_bed docs/beds_fluidised.png
    .venv/bin/python scripts/plot_beds.py --hindered results/hs_0.1 results/hs_0.2 ... docs/beds_hindered.png
    .venv/bin/python scripts/plot_beds.py --expansion results/bed_expansion docs/beds_expansion.png

The first: pressure drop against superficial velocity (rising and falling flow, the bed's
buoyant weight and U_mf marked) and bed height against time. The second: the hindered
settling velocity of suspensions against solid fraction, with Richardson-Zaki's curves. The
third: a bed's expansion curve eps(U) at its held flow levels against Richardson-Zaki and the
drag law's mean field, and its porosity against time.
"""

import json
import pathlib
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from fesed.output.plots import read_run  # noqa: E402


def load(folder):
    """(time-series columns, diagnostics) of a finished run (fesed/output/plots.py read_run)."""
    series, summary = read_run(folder)
    return series, summary["diagnostics"]


def plot(folder, out):
    s, diag = load(folder)
    t, u, dp, height = s["t [s]"], s["superficial_velocity [m/s]"], s["pressure_drop [Pa]"], s["bed_height [m]"]
    peak = int(np.argmax(u))
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    left.plot(u[: peak + 1] * 1e3, dp[: peak + 1], "o-", ms=3, label="rising flow")
    left.plot(u[peak:] * 1e3, dp[peak:], "s-", ms=3, mfc="none", label="falling flow")
    bed = diag.get("fluidised_bed") or {}
    if bed:
        left.axhline(bed["buoyant_weight_per_area"], color="k", ls="--", lw=1, label="buoyant weight / area")
        left.axvline(bed["minimum_fluidisation_predicted"] * 1e3, color="tab:red", ls=":", lw=1,
                     label=f"U_mf, Ergun at eps = {bed['porosity_packed']:.3f}")
        if bed.get("minimum_fluidisation_measured"):
            left.axvline(bed["minimum_fluidisation_measured"] * 1e3, color="tab:green", ls="-.", lw=1,
                         label="U_mf from the rising curve")
    left.set_xlabel("superficial velocity U [mm/s]")
    left.set_ylabel("pressure drop [Pa]")
    left.legend(fontsize=8)
    right.plot(t, height * 1e3, "-")
    right.set_xlabel("t [s]")
    right.set_ylabel("bed height [mm]")
    twin = right.twinx()
    twin.plot(t, u * 1e3, color="tab:gray", lw=0.8)
    twin.set_ylabel("U [mm/s]", color="tab:gray")
    fig.tight_layout()
    fig.savefig(out, dpi=120)


def plot_hindered(folders, out):
    points = [json.loads((pathlib.Path(f) / "summary.json").read_text())["diagnostics"]["hindered_settling"]
              for f in folders]
    vt, n, n_g = points[0]["terminal_velocity_single"], points[0]["richardson_zaki_exponent"], points[0]["garside_exponent"]
    phi = np.linspace(0.0, 0.35, 100)
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ax.plot(phi, (1 - phi) ** n, "k-", lw=1, label=f"Richardson-Zaki, n = {n:.2f}")
    ax.plot(phi, (1 - phi) ** n_g, "k--", lw=1, label=f"Garside & Al-Dibouni, n = {n_g:.2f}")
    ax.plot([1 - p["porosity"] for p in points], [p["drag_law_mean_field"] / vt for p in points], "x",
            color="tab:gray", label="Di Felice mean field (seed eq 20)")
    ax.plot([1 - p["porosity"] for p in points], [p["hindered_velocity"] / vt for p in points], "o",
            color="tab:blue", mfc="none", label="DEM-CFD, random suspension")
    ax.set_xlabel("solid fraction")
    ax.set_ylabel("U_s / v_t")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=120)


def plot_expansion(folder, out):
    s, diag = load(folder)
    levels = diag["bed_expansion"]["levels"]
    n = levels[0]["richardson_zaki_exponent"]
    # v_t back from any level's Richardson-Zaki porosity: U = v_t eps^n
    vt = levels[0]["superficial_velocity"] / levels[0]["porosity_richardson_zaki"] ** n
    eps = np.linspace(0.65, 0.9, 60)
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    left.plot(vt * eps**n * 1e3, eps, "k-", lw=1, label=f"Richardson-Zaki, n = {n:.2f}, v_t = {vt * 1e3:.2f} mm/s")
    left.plot([r["superficial_velocity"] * 1e3 for r in levels], [r["porosity_mean_field"] for r in levels], "x",
              color="tab:gray", label="Di Felice mean field (seed eq 20)")
    left.errorbar([r["superficial_velocity"] * 1e3 for r in levels], [r["bed_porosity"] for r in levels],
                  yerr=[r["bed_porosity_spread"] for r in levels], fmt="o", mfc="none", color="tab:blue",
                  label="DEM-CFD, last third of each level")
    left.set_xlabel("superficial velocity U [mm/s]")
    left.set_ylabel("bed porosity")
    left.legend(fontsize=8)
    right.plot(s["t [s]"], s["bed_porosity [-]"], "-")
    for r in levels:
        right.hlines(r["porosity_richardson_zaki"], r["t_start"], r["t_end"], color="k", lw=1, ls="--")
    right.set_xlabel("t [s]")
    right.set_ylabel("bed porosity (dashed: Richardson-Zaki)")
    twin = right.twinx()
    twin.plot(s["t [s]"], s["superficial_velocity [m/s]"] * 1e3, color="tab:gray", lw=0.8)
    twin.set_ylabel("U [mm/s]", color="tab:gray")
    fig.tight_layout()
    fig.savefig(out, dpi=120)


if __name__ == "__main__":
    if sys.argv[1] == "--hindered":
        plot_hindered(sys.argv[2:-1], sys.argv[-1])
    elif sys.argv[1] == "--expansion":
        plot_expansion(sys.argv[2], sys.argv[3])
    else:
        plot(sys.argv[1], sys.argv[2])
