"""Plots of a flow-through run: pressure drop against superficial velocity (rising and falling
flow, the bed's buoyant weight and U_mf marked) and bed height against time.

    .venv/bin/python scripts/plot_beds.py results/fluidised_bed docs/beds_fluidised.png
"""

import csv
import json
import pathlib
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def load(folder):
    folder = pathlib.Path(folder)
    with open(folder / "timeseries.csv") as f:
        rows = list(csv.DictReader(f))
    series = {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}
    return series, json.loads((folder / "summary.json").read_text())["diagnostics"]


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


if __name__ == "__main__":
    plot(sys.argv[1], sys.argv[2])
