"""The PySPH peer of scripts/bench_sph.py: the same closed water column, run by PySPH's WCSPH scheme.

Runs under an interpreter that has PySPH (``scripts/setup_pysph.sh`` makes ``.venv-pysph``), not
under fesed's venv (PySPH wants its own NumPy). The scene is the one bench_sph.py gives fesed:
a 4 x 4 x 6 mm column of water (rho 1000 kg/m^3, nu 8.9e-7 m^2/s), periodic in x and y, four
layers of wall particles below z = 0 and above z = Lz, hydrostatic at rest, sound speed
10 sqrt(g Lz), h = 1.5 dx, a kernel of support 2h (PySPH's WendlandQuintic is the 3D Wendland
C2 that fesed uses), the same fixed step 0.25 h / c. PySPH's scheme: Tait equation of state,
continuity, momentum with Monaghan's artificial viscosity (alpha 0.1) and the laminar viscosity,
its default predictor-corrector (one evaluation per step), serial (no OpenMP).

Prints one JSON line: particles, steps timed, wall seconds of those steps (the post-step
clock, so compilation and the first ``--warm`` steps are not counted).

    .venv-pysph/bin/python scripts/peer_pysph_column.py --spacing 1e-4 --steps 10 --warm 3
"""

import argparse
import json
import math
import sys
import tempfile
import time

import numpy as np
from pysph.base.kernels import WendlandQuintic
from pysph.base.nnps import DomainManager
from pysph.base.utils import get_particle_array_wcsph
from pysph.sph.scheme import WCSPHScheme
from pysph.solver.application import Application

RHO, NU, G = 1000.0, 8.9e-7, 9.81
BOX = (4e-3, 4e-3, 6e-3)
HDX, LAYERS = 1.5, 4


class Column(Application):
    def __init__(self, spacing, steps, warm):
        self.dx, self.n_steps, self.warm = spacing, steps, warm
        self.c0 = 10.0 * math.sqrt(G * BOX[2])
        self.h0 = HDX * spacing
        self.dt = 0.25 * self.h0 / self.c0
        self.clock = []
        super().__init__(fname="pysph_column", output_dir=tempfile.mkdtemp(prefix="pysph_column_"))

    def _lattice(self, z_lo, z_hi):
        n = [int(round(L / self.dx)) for L in BOX[:2]]
        ax = [(np.arange(k) + 0.5) * self.dx for k in n]
        az = np.arange(z_lo, z_hi) * self.dx + 0.5 * self.dx
        x, y, z = np.meshgrid(ax[0], ax[1], az, indexing="ij")
        return x.ravel(), y.ravel(), z.ravel()

    def create_particles(self):
        nz = int(round(BOX[2] / self.dx))
        parts = [self._lattice(0, nz), self._lattice(-LAYERS, 0), self._lattice(nz, nz + LAYERS)]
        arrays = []
        for name, (x, y, z) in (("fluid", parts[0]),
                                ("wall", [np.concatenate([a[k] for a in parts[1:]]) for k in range(3)])):
            p = RHO * G * (BOX[2] - z)                      # hydrostatic, walls included
            rho = RHO * (1.0 + p / (RHO * self.c0**2 / 7.0)) ** (1.0 / 7.0)
            arrays.append(get_particle_array_wcsph(name=name, x=x, y=y, z=z, rho=rho, m=rho * self.dx**3,
                                                   h=self.h0, p=p))
        return arrays

    def create_domain(self):
        return DomainManager(xmin=0.0, xmax=BOX[0], ymin=0.0, ymax=BOX[1], periodic_in_x=True, periodic_in_y=True)

    def create_scheme(self):
        return WCSPHScheme(["fluid"], ["wall"], dim=3, rho0=RHO, c0=self.c0, h0=self.h0, hdx=HDX, gz=-G,
                           alpha=0.1, beta=0.0, nu=NU)

    def configure_scheme(self):
        self.scheme.configure_solver(kernel=WendlandQuintic(dim=3), dt=self.dt,
                                     tf=(self.n_steps + self.warm + 0.5) * self.dt, adaptive_timestep=False,
                                     pfreq=10**9)

    def post_step(self, solver):
        self.clock.append(time.perf_counter())


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spacing", type=float, default=1e-4)
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--warm", type=int, default=3)
    a = ap.parse_args()
    app = Column(a.spacing, a.steps, a.warm)
    app.run(["--disable-output", "-q"])
    clock = app.clock
    if len(clock) < a.warm + a.steps:
        sys.exit(f"PySPH took {len(clock)} steps, fewer than the {a.warm + a.steps} asked for")
    wall = clock[a.warm + a.steps - 1] - clock[a.warm - 1]
    fluid = app.particles[0]
    n = fluid.get_number_of_particles(real=True)             # without the periodic ghosts
    out = {"fluid_particles": int(n), "wall_particles": int(app.particles[1].get_number_of_particles(real=True)),
           "steps": a.steps, "wall_s": wall, "s_per_step": wall / a.steps,
           "fluid_particle_steps_per_s": n * a.steps / wall,
           "max_speed": float(np.sqrt(fluid.u[:n]**2 + fluid.v[:n]**2 + fluid.w[:n]**2).max()), "sound_speed": app.c0}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
