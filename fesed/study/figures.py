"""The seed's Figures 1, 2, 4 and 5 drawn from fesed's study records (PNG, matplotlib Agg).

Each function takes the records of its points (fesed/study/ladders.py:figure_points) and
writes one PNG; the seed's reported errors are drawn where the seed states them (section 4,
conclusions: single particle 1 / 3 / 5 % in water-glycerol / water / air, blocks 8 % DEM-CFD
and 5 % SPH-DEM).
"""

import csv
import pathlib

import numpy as np

from fesed.physics import settling
from fesed.materials import FLUIDS, PARTICLE_DIAMETER
from fesed.study.ladders import FLUID_OF, tau
from fesed.study.report import METHOD_STYLE

SEED_SPS = {"air": 0.05, "water": 0.03, "water-glycerol": 0.01}
SEED_BLOCK = {"dem-cfd": 0.08, "sph-dem": 0.05}
FLUID_COLOR = {"air": "tab:green", "water": "tab:blue", "water-glycerol": "tab:purple"}
LAW_STYLE = {"stokes": ("tab:gray", "o"), "di_felice": ("tab:orange", "^"), "coulson_richardson": ("tab:cyan", "s")}


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(fig, path):
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    import matplotlib.pyplot as plt
    plt.close(fig)
    return path


def read_history(run_dir):
    """(t [s], downward speed [m/s]) from a run's timeseries.csv."""
    with open(pathlib.Path(run_dir) / "timeseries.csv") as f:
        rows = list(csv.DictReader(f))
    t = np.array([float(r["t [s]"]) for r in rows])
    v = -np.array([float(r["v_mean_z [m/s]"]) for r in rows])
    return t, v


def figure1(records, path):
    """Normalised v(t)/v_t against t/tau_p: (a) SPH-DEM, (b) DEM-CFD; one- and two-way."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    s = np.linspace(0, 13, 200)
    for ax, method, title in ((axes[0], "sph-dem", "(a) SPH-DEM"), (axes[1], "dem-cfd", "(b) DEM-CFD")):
        ax.plot(s, 1 - np.exp(-s), "k-", lw=3, alpha=0.25, label="seed eq 18")
        for r in records:
            if r["method"] != method and not r["one_way"]:
                continue
            fluid = FLUID_OF[r["scene"]]
            t, v = read_history(r["run_dir"])
            ls = "--" if r["one_way"] else "-"
            err = "" if r["error"] is None else f", {100 * r['error']:.2g} %"
            ax.plot(t / tau(r["scene"]), v / r["reference"], ls, color=FLUID_COLOR[fluid],
                    label=f"{fluid}, {r['coupling']}{err}")
        ax.set_title(title)
        ax.set_xlabel("t / tau_p")
        ax.set_xlim(0, 13)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    axes[0].set_ylabel("v / v_t (eq 18)")
    fig.suptitle("Seed Fig 1: single-particle sedimentation, Stokes drag (fesed)")
    return _save(fig, path)


def figure2(records, path):
    """Terminal-velocity error against Re for three drag laws: (a) SPH-DEM, (b) DEM-CFD
    against each law's own force balance; (c) each law's analytic terminal velocity against the
    standard drag curve (Schiller-Naumann), the role COMSOL plays in the seed."""
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    for ax, method, title in ((axes[0], "sph-dem", "(a) SPH-DEM vs the law's force balance"),
                              (axes[1], "dem-cfd", "(b) DEM-CFD vs the law's force balance")):
        for law, (color, marker) in LAW_STYLE.items():
            rs = sorted((r for r in records if r["method"] == method and r["drag_law"] == law and r["error"] is not None),
                        key=lambda r: r["reynolds"])
            if rs:
                ax.semilogx([r["reynolds"] for r in rs], [100 * r["error"] for r in rs], marker + "-", color=color,
                            label=law)
        ax.axhline(100 * SEED_SPS["water"], color="k", ls=":", lw=1, label="seed: 3 % (water)")
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("Re (terminal, analytic)")
        ax.set_ylabel("error [%]")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    rho_f, mu = FLUIDS["water"]
    dens = np.geomspace(1200.0, 12000.0, 40)
    ref = np.array([settling.terminal_velocity("schiller_naumann", PARTICLE_DIAMETER, r, rho_f, mu) for r in dens])
    re = settling.reynolds_number(ref, PARTICLE_DIAMETER, rho_f, mu)
    for law, (color, _) in LAW_STYLE.items():
        v = np.array([settling.terminal_velocity(law, PARTICLE_DIAMETER, r, rho_f, mu) for r in dens])
        axes[2].semilogx(re, 100 * (v - ref) / ref, "-", color=color, label=law)
    axes[2].set_title("(c) law vs standard drag curve (Schiller-Naumann)", fontsize=9)
    axes[2].set_xlabel("Re (terminal, Schiller-Naumann)")
    axes[2].set_ylabel("terminal velocity difference [%]")
    axes[2].grid(alpha=0.3, which="both")
    axes[2].legend(fontsize=7)
    fig.suptitle("Seed Fig 2: single particle in water, particle density 1500-10000 kg/m^3 (fesed)")
    return _save(fig, path)


def block_porosity(scene):
    """The porosity of a block scene ``cpb_080`` -> 0.8 (a record's value is the knob it varied)."""
    return int(scene.split("_")[1]) / 100.0


def figure4(records, path):
    """Block terminal velocity over seed eq 20 against porosity, both methods."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for method, (color, marker, label) in METHOD_STYLE.items():
        rs = sorted((r for r in records if r["method"] == method and r["terminal_velocity"] is not None),
                    key=lambda r: block_porosity(r["scene"]))
        if not rs:
            continue
        ax.plot([block_porosity(r["scene"]) for r in rs], [r["terminal_velocity"] / r["reference"] for r in rs],
                marker + "-",
                color=color, label=f"{label} ({setting_short(rs[0])})")
        seed = SEED_BLOCK[method]
        ax.axhspan(1 - seed, 1 + seed, color=color, alpha=0.08, label=f"seed: {label} within {100 * seed:g} %")
    ax.axhline(1.0, color="k", lw=1)
    ax.set_xlabel("block porosity")
    ax.set_ylabel("v_block / v (eq 20)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title("Seed Fig 4: constant-porosity block in water (fesed)", fontsize=10)
    return _save(fig, path)


def setting_short(r):
    if r["method"] == "dem-cfd":
        if r.get("kernel_radius") is None:
            return f"h = {1e3 * r['cell_size']:g} mm, cell volumes"
        return f"h = {1e3 * r['cell_size']:g} mm, R = {1e3 * r['kernel_radius']:g} mm"
    return f"dx {1e3 * r['sph_spacing']:.3g} mm, c {r['sound_speed']:.3g} m/s"


def figure5(records, path):
    """DEM-CFD terminal-velocity error against the fluid/DEM time-step ratio (DEM step tau_p/100)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for scene in dict.fromkeys(r["scene"] for r in records):
        fluid = FLUID_OF[scene]
        rs = sorted((r for r in records if r["scene"] == scene), key=lambda r: r["value"])
        ax.loglog([r["value"] for r in rs], [max(100 * r["error"], 1e-4) for r in rs], "o-",
                  color=FLUID_COLOR[fluid], label=f"{fluid} (tau_p = {tau(scene):.3g} s)")
        ax.axhline(100 * SEED_SPS[fluid], color=FLUID_COLOR[fluid], ls=":", lw=1, label=f"seed: {fluid}")
    ax.set_xlabel("fluid step / DEM step (DEM step = tau_p / 100)")
    ax.set_ylabel("terminal-velocity error [%]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    ax.set_title("Seed Fig 5: DEM-CFD error against time-step ratio (fesed)", fontsize=10)
    return _save(fig, path)


