"""How much an SPH-DEM block's background pressure lifts it: the P_0 volume-form force on each
fluid particle at a run's last checkpoint, per layer of the SPH lattice, and the share of the block's drag
it takes away (docs/sph_dem.md, "What slows the blocks"):

    .venv/bin/python scripts/background_lift.py RUN_FOLDER [RUN_FOLDER ...]

In the mixture's steady one-dimensional balance a force per volume f on the fluid is carried by
the pressure, of which the particles take the share (1 - eps) as buoyancy, so their drag falls by
sum_a (1 - eps_a) f_a V_a / A against eps (1 - eps)(rho_p - rho_f) g H of the block; with a
linear drag law the block slows by that fraction. The run's own change of v from 5-10 ms to its
last 5 ms is printed beside it. With numerics.sph.background_on_particles the particles take the
force as well, and the lift is gone.
"""

import argparse
import glob
import json
import os

import numpy as np

from fesed.sph.fluid import _rates
from fesed.sph.neighbours import neighbour_lists


def background_acceleration(x, m, rho, h, box, per, p0, nf):
    """[m/s^2] of P_0's volume form at the first ``nf`` rows (fluid; the rest walls) of the
    particles ``x`` (n, 3), by the fluid's own momentum kernel with no other term."""
    box, per = np.asarray(box, float), np.asarray(per, np.bool_)
    x = np.ascontiguousarray(x, float)
    start, index = neighbour_lists(x, x, box, per, 2.0 * float(h.max()), 0, nf)
    zeros = np.zeros_like(x)
    shift = np.zeros_like(x)
    _rates(0, start, index, nf, x, zeros, zeros, m, 1.0 / rho, h, 1.0 / h, np.zeros(len(m)), m / rho, p0, box, per,
           0.0, np.zeros(3), zeros, np.zeros_like(x), True, shift)
    return shift[:nf]


def last_state(folder):
    """Fluid and wall rows (by global id, ghosts dropped) of the run's last checkpoint."""
    with open(os.path.join(folder, "checkpoint", "latest.json")) as fh:
        step = json.load(fh)["step"]
    parts = {}
    for path in sorted(glob.glob(os.path.join(folder, "checkpoint", f"step{step:09d}_rank*.npz"))):
        data = np.load(path)
        for kind in ("fluid", "wall"):
            for name in ("x", "m", "rho", "h", "eps", "gid"):
                parts.setdefault((kind, name), []).append(data[f"sph/{kind}_{name}"])
    rows = {}
    for kind in ("fluid", "wall"):
        _, first = np.unique(np.concatenate(parts[kind, "gid"]), return_index=True)
        rows[kind] = {name: np.concatenate(parts[kind, name])[first] for name in ("x", "m", "rho", "h", "eps")}
    return step, rows


def lift(folder):
    with open(os.path.join(folder, "summary.json")) as fh:
        summary = json.load(fh)
    case, diag = summary["case"], summary["diagnostics"]
    box = np.asarray(case["domain"]["size"], float)
    per = np.asarray(case["domain"]["periodic"], bool)
    block = case["particles"]["arrangement"]
    eps_b, height = block["porosity"], block["extent"][2]
    rho_f, rho_p = case["fluid"]["density"], case["particles"]["density"]
    g = -diag["mean_pressure_gradient"][2] / rho_f
    p0 = diag["background_pressure"]
    step, rows = last_state(folder)
    fl, wl = rows["fluid"], rows["wall"]
    nf = len(fl["m"])
    x = np.concatenate([fl["x"], wl["x"]])
    m = np.concatenate([fl["m"], wl["m"]])
    acc = background_acceleration(x, m, np.concatenate([fl["rho"], wl["rho"]]), np.concatenate([fl["h"], wl["h"]]),
                                  box, per, p0, nf)
    force = m[:nf] * acc[:, 2]                          # [N] on each fluid particle, along z
    area = box[0] * box[1]
    drag = eps_b * (1.0 - eps_b) * (rho_p - rho_f) * g * height
    share = -np.sum((1.0 - fl["eps"]) * force) / area / drag
    series = np.genfromtxt(os.path.join(folder, "timeseries.csv"), delimiter=",", names=True)
    t, v = series[series.dtype.names[0]], -series[series.dtype.names[1]]
    early = v[(t > 0.005) & (t <= 0.010 + 1e-9)].mean()
    late = v[t > t.max() - 0.005 + 1e-9].mean()
    print(f"{folder}: step {step} (t = {t.max() * 1e3:.1f} ms), P_0 = {p0:.4g} Pa, eps = {eps_b:g}")
    layer = diag["sph_spacing"]
    z = fl["x"][:, 2]
    k = np.floor(z / layer).astype(int)
    per_layer = np.bincount(k, force / area, minlength=k.max() + 1)
    big = np.flatnonzero(np.abs(per_layer) >= 0.1 * np.abs(per_layer).max())
    print("  layers where P_0 pushes (z [mm]: force per area [Pa]): "
          + ", ".join(f"{(i + 0.5) * layer * 1e3:.2f}: {per_layer[i]:+.3f}" for i in big))
    taken = case["numerics"]["sph"].get("background_on_particles", False)
    print(f"  sum over the column {force.sum() / area:+.2e} Pa; the drag its pressure takes away: {share * 100:.2f} % "
          f"of the block's{' (the particles take the force too: none)' if taken else ''}; "
          f"v from 5-10 ms to the last 5 ms: {(late / early - 1.0) * 100:+.2f} %")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="results folders of SPH-DEM block runs with checkpoints")
    for folder in parser.parse_args().runs:
        lift(folder)


if __name__ == "__main__":
    main()
