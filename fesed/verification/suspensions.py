"""The reference a settling suspension is measured against: Richardson-Zaki and the drag law's
own mean-field answer.

A suspension of solid fraction phi = 1 - eps filling a column (periodic in z, or closed) settles,
relative to zero volume flux, at U_s = eps (u_f - v_p) (downward; u_f, v_p the mean fluid and particle
velocities). Richardson & Zaki (1954): U_s = v_t eps^n with their own n at the terminal Reynolds
number (Garside & Al-Dibouni's 1977 n beside it; fesed/physics/beds.py). The drag law's mean field, a uniform
suspension with the mixture's pressure gradient, is seed eq 20 generalised to the law
(fesed/physics/settling.py, ``block_terminal_velocity``): what DEM-CFD computes for a lattice.
"""

import numpy as np

from fesed.config.schema import RandomPacking
from fesed.physics import settling
from fesed.physics.beds import richardson_zaki_exponent

#: the plateau: the last share of the run the hindered velocity is averaged over
PLATEAU_SHARE = 0.3


class SuspensionSamples:
    """The samples (t, mean v_p,z, mean u_f,z) of a settling suspension, the two
    ``timeseries.csv`` columns they give, and the report at the end; the same for both methods.

    In a column periodic in z the means are over the whole column. In a closed column (walls
    in z) the volume flux through every height is zero, eps u_f + (1 - eps) v_p = 0, so
    U_s = eps (u_f - v_p) = -v_p: the particles' mean velocity within :attr:`BAND` of the
    height, away from the sediment forming on the bottom and the clear fluid under the top,
    is the suspension's settling velocity (the speed of its top interface)."""

    #: the band of a closed column's height whose particles are averaged (fractions of L_z)
    BAND = (0.3, 0.7)

    def __init__(self, case, solid_volume):
        self.case, self.solid = case, float(solid_volume)
        self.eps = 1.0 - self.solid / float(np.prod(case.domain.size))
        self.closed = not case.domain.periodic[2]
        self.columns = (("suspension_band_velocity_z [m/s]" if self.closed else "fluid_mean_velocity_z [m/s]"),
                        "hindered_settling_velocity [m/s]")
        self.rows = []

    @staticmethod
    def applies(case):
        """A free random suspension under gravity and drag in a closed or periodic column (no flow)."""
        d = case.domain
        return (isinstance(case.particles.arrangement, RandomPacking) and not case.particles.arrangement.fixed
                and case.has("gravity") and case.has("drag") and d.bottom != "inlet" and not d.driven)

    def sample_particles(self, t, z, vz, fluid_velocity=None):
        """One sample from the particles' heights and vertical velocities [m, m/s] (all
        particles) and, periodic in z, the fluid's mean interstitial velocity; the columns' values."""
        if self.closed:
            lo, hi = (f * self.case.domain.size[2] for f in self.BAND)
            band = (z > lo) & (z < hi)
            vp = float(np.mean(vz[band])) if np.any(band) else 0.0
            self.sample(t, vp, -(1.0 - self.eps) / self.eps * vp)
            return vp, -vp
        vp = float(np.mean(vz)) if len(vz) else 0.0
        return self.sample(t, vp, fluid_velocity)

    def sample(self, t, particle_velocity, fluid_velocity):
        """Record one sample (mean velocities along z [m/s]); (u_f, U_s)."""
        self.rows.append((float(t), float(particle_velocity), float(fluid_velocity)))
        return fluid_velocity, self.eps * (fluid_velocity - particle_velocity)   # downward, zero volume flux

    def state(self):
        return np.asarray(self.rows, float).reshape(-1, 3)

    def restore(self, rows):
        self.rows = [tuple(r) for r in np.asarray(rows, float).reshape(-1, 3)]

    def report(self, rank=0, log=print):
        if not self.rows:
            return {}
        return hindered_settling_report(self.case, self.state(), self.solid, rank, log)


def hindered_settling_report(case, rows, solid_volume, rank=0, log=print):
    """``rows`` = [[t, mean v_p,z, mean u_f,z]] of a settling suspension (:class:`SuspensionSamples`);
    the summary's part."""
    if not SuspensionSamples.applies(case):
        return {}
    p, f = case.particles, case.fluid
    g = case.effect("gravity").g
    eps = 1.0 - solid_volume / float(np.prod(case.domain.size))
    t, vp, uf = rows.T
    hindered = eps * (uf - vp)
    late = t >= (1.0 - PLATEAU_SHARE) * t[-1]
    measured, spread = float(np.mean(hindered[late])), float(np.std(hindered[late]))
    law = case.effect("drag").law
    vt = settling.terminal_velocity(law, p.diameter, p.density, f.density, f.viscosity, g)
    re_t = settling.reynolds_number(vt, p.diameter, f.density, f.viscosity)
    n, n_garside = richardson_zaki_exponent(re_t), richardson_zaki_exponent(re_t, "garside")
    rz, garside = vt * eps**n, vt * eps**n_garside
    mean_field = settling.block_terminal_velocity(eps, p.diameter, p.density, f.density, f.viscosity, g, law)
    out = {"porosity": eps, "hindered_velocity": measured, "hindered_velocity_spread": spread,
           "terminal_velocity_single": vt, "richardson_zaki_exponent": n, "richardson_zaki": rz,
           "garside_exponent": n_garside, "garside": garside, "error_garside": abs(measured - garside) / garside,
           "drag_law_mean_field": mean_field, "error_richardson_zaki": abs(measured - rz) / rz,
           "error_mean_field": abs(measured - mean_field) / mean_field}
    if rank == 0:
        log(f"hindered settling: solid fraction {1 - eps:.4f}, U_s = eps (u_f - v_p) = {measured:.5e} m/s "
            f"(mean of the last {100 * PLATEAU_SHARE:.0f} % of the run, spread {spread:.2e})")
        log(f"  Richardson-Zaki v_t eps^n at Re_t = {re_t:.3g}: n = {n:.3f} (their own) {rz:.5e} m/s, error "
            f"{100 * out['error_richardson_zaki']:.2f} %; n = {n_garside:.3f} (Garside & Al-Dibouni) {garside:.5e} m/s, "
            f"error {100 * out['error_garside']:.2f} %")
        log(f"  the '{law}' law's mean field (seed eq 20 at this porosity): {mean_field:.5e} m/s, "
            f"error {100 * out['error_mean_field']:.2f} %")
    return {"hindered_settling": out}
