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
    """The samples of a settling suspension, the ``timeseries.csv`` columns they give, and the
    report at the end; the same for both methods. A sample row is (t, mean v_p,z, mean u_f,z,
    interface height, bed surface height, sum |v_p|^2, fluid force on the particles F_z).

    In a column periodic in z the means are over the whole column. In a closed column (walls
    in z) the volume flux through every height is zero, eps u_f + (1 - eps) v_p = 0, so
    U_s = eps (u_f - v_p) = -v_p: the particles' mean velocity within :attr:`BAND` of the
    height, away from the sediment forming on the bottom and the clear fluid under the top,
    is the suspension's settling velocity (the speed of its top interface). A closed column
    also records the Kynch picture (:func:`interface_and_bed_surface`) and the kinetic energy,
    for the sediment the suspension settles into (:func:`sediment_report`)."""

    #: the band of a closed column's height whose particles are averaged (fractions of L_z)
    BAND = (0.3, 0.7)
    #: the width of a sample row
    WIDTH = 7

    def __init__(self, case, solid_volume):
        self.case, self.solid = case, float(solid_volume)
        self.eps = 1.0 - self.solid / float(np.prod(case.domain.size))
        self.closed = not case.domain.periodic[2]
        self.columns = (("suspension_band_velocity_z [m/s]" if self.closed else "fluid_mean_velocity_z [m/s]"),
                        "hindered_settling_velocity [m/s]")
        if self.closed:
            self.columns += ("interface_height [m]", "bed_surface_height [m]")
        self.rows = []

    @staticmethod
    def applies(case):
        """A free random suspension under gravity and drag in a closed or periodic column (no flow)."""
        d = case.domain
        return (isinstance(case.particles.arrangement, RandomPacking) and not case.particles.arrangement.fixed
                and case.has("gravity") and case.has("drag") and d.bottom != "inlet" and not d.driven)

    def sample_particles(self, t, z, v, fluid_velocity=None, fluid_force_z=None):
        """One sample from the particles' heights [m] and velocities [m/s, (n, 3)] (all
        particles), periodic in z the fluid's mean interstitial velocity, and the fluid's whole
        force on the particles [N, along z] where the method has it; the columns' values."""
        v = np.asarray(v, float).reshape(-1, 3)
        vz, speed2 = v[:, 2], float(np.sum(v * v))
        force = np.nan if fluid_force_z is None else float(fluid_force_z)
        if self.closed:
            lo, hi = (f * self.case.domain.size[2] for f in self.BAND)
            band = (z > lo) & (z < hi)
            vp = float(np.mean(vz[band])) if np.any(band) else 0.0
            top, bed = interface_and_bed_surface(z, self.case.particles.diameter, self.case.domain.size, 1.0 - self.eps)
            self._record(t, vp, -(1.0 - self.eps) / self.eps * vp, top, bed, speed2, force)
            return vp, -vp, top, bed
        vp = float(np.mean(vz)) if len(vz) else 0.0
        self._record(t, vp, fluid_velocity, np.nan, np.nan, speed2, force)
        return fluid_velocity, self.eps * (fluid_velocity - vp)             # downward, zero volume flux

    def _record(self, *row):
        self.rows.append(tuple(float(x) for x in row))

    def state(self):
        return np.asarray(self.rows, float).reshape(-1, self.WIDTH)

    @classmethod
    def empty(cls):
        return np.zeros((0, cls.WIDTH))

    def restore(self, rows):
        self.rows = [tuple(r) for r in np.asarray(rows, float).reshape(-1, self.WIDTH)]

    def report(self, rank=0, log=print, z_end=None):
        """The summary's parts; ``z_end``: the particles' final heights [m] (the sediment's
        height, porosity and profile)."""
        if not self.rows:
            return {}
        rows = self.state()
        if self.closed:        # while the band is inside the suspension: under its top, above the sediment
            lo, hi = (f * self.case.domain.size[2] for f in self.BAND)
            inside = (rows[:, 3] > hi) & (rows[:, 4] < lo)
            rows = rows[inside] if np.count_nonzero(inside) >= 2 else rows
        out = hindered_settling_report(self.case, rows[:, :3], self.solid, rank, log)
        if self.closed:
            out.update(sediment_report(self.case, self.state(), self.solid, out.get("hindered_settling"), rank, log))
            if z_end is not None:
                height, eps, (edges, phi) = final_bed(self.case, z_end)
                out["sediment"].update(bed_height=height, bed_porosity=eps, profile_edges=edges.tolist(),
                                       profile_solid_fraction=phi.tolist())
                if rank == 0:
                    log(f"  final bed: height {1e3 * height:.4g} mm, porosity {eps:.4f} (solid fraction profile "
                        f"in summary.json)")
        return out


#: the solid fraction of a random loose packing, the bed's side of the bed surface threshold
LOOSE_PACKING = 0.55


def solid_fraction_profile(z, diameter, size, bin_height=None):
    """(bin edges [m], solid fraction per bin) of spheres of ``diameter`` centred at heights
    ``z`` in a column of ``size`` (a sphere counted wholly in the bin of its centre; bins of
    2 d by default)."""
    bin_height = bin_height or 2.0 * diameter
    edges = np.linspace(0.0, size[2], max(1, int(round(size[2] / bin_height))) + 1)
    counts, _ = np.histogram(np.clip(z, 0.0, size[2]), edges)
    volume = np.pi / 6.0 * diameter**3
    return edges, counts * volume / (size[0] * size[1] * np.diff(edges))


def interface_and_bed_surface(z, diameter, size, phi0, top_share=0.005):
    """(interface, bed surface) heights [m] of a suspension of initial solid fraction ``phi0``
    settling onto the bottom of a closed column (Kynch 1952): the interface is the height
    below which all but ``top_share`` of the particle centres lie, plus a radius; the bed
    surface the top of the run of 2 d bins from the bottom whose solid fraction exceeds the
    midpoint between phi0 and a loose packing's (0 while there is none)."""
    z = np.asarray(z, float)
    if len(z) == 0:
        return 0.0, 0.0
    top = float(np.quantile(z, 1.0 - top_share)) + 0.5 * diameter
    edges, phi = solid_fraction_profile(z, diameter, size)
    dense = phi > 0.5 * (phi0 + LOOSE_PACKING)
    k = int(np.argmin(dense)) if not dense.all() else len(dense)
    return top, float(edges[k])


def hindered_settling_report(case, rows, solid_volume, rank=0, log=print):
    """``rows`` = [[t, mean v_p,z, mean u_f,z]] of a settling suspension (:class:`SuspensionSamples`),
    averaged over the last :data:`PLATEAU_SHARE` of their time span (a closed column passes the
    samples while its band is inside the suspension); the summary's part."""
    if not SuspensionSamples.applies(case):
        return {}
    p, f = case.particles, case.fluid
    g = case.effect("gravity").g
    eps = 1.0 - solid_volume / float(np.prod(case.domain.size))
    t, vp, uf = rows.T
    hindered = eps * (uf - vp)
    late = t >= t[0] + (1.0 - PLATEAU_SHARE) * (t[-1] - t[0])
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
            f"(mean over {t[0] + (1.0 - PLATEAU_SHARE) * (t[-1] - t[0]):.4g}-{t[-1]:.4g} s, spread {spread:.2e})")
        log(f"  Richardson-Zaki v_t eps^n at Re_t = {re_t:.3g}: n = {n:.3f} (their own) {rz:.5e} m/s, error "
            f"{100 * out['error_richardson_zaki']:.2f} %; n = {n_garside:.3f} (Garside & Al-Dibouni) {garside:.5e} m/s, "
            f"error {100 * out['error_garside']:.2f} %")
        log(f"  the '{law}' law's mean field (seed eq 20 at this porosity): {mean_field:.5e} m/s, "
            f"error {100 * out['error_mean_field']:.2f} %")
    return {"hindered_settling": out}


def sediment_report(case, rows, solid_volume, hindered=None, rank=0, log=print):
    """A closed column's suspension settling into a sediment, from its samples (:class:`SuspensionSamples`
    rows): the interface's speed over the hindered phase (a line fitted to its height from 0.15 of
    its fall, past the start where the kernel smooths the suspension's top into the clear fluid
    and the top particles run ahead, to the final bed height plus 0.3 of the fall; at least 5
    samples)
    against Richardson-Zaki and the drag law's mean field at the initial solid fraction; the
    final bed height, porosity and solid fraction profile; the kinetic energy at the end over
    its peak; and the load the contacts carry at the end, N m g - F_fluid, over the particles'
    buoyant weight (where the method reports F_fluid)."""
    p, f = case.particles, case.fluid
    g = case.effect("gravity").g
    t, top, bed, speed2, force = rows[:, 0], rows[:, 3], rows[:, 4], rows[:, 5], rows[:, 6]
    out = {"interface_height_start": float(top[0]), "interface_height_end": float(top[-1]),
           "bed_surface_end": float(bed[-1]), "kinetic_energy_end_over_peak": float(speed2[-1] / max(speed2.max(), 1e-300))}
    n = int(round(solid_volume / (np.pi / 6.0 * p.diameter**3)))
    fall = top[0] - top[-1]
    window = (top <= top[0] - 0.15 * fall) & (top >= top[-1] + 0.3 * fall)
    if np.count_nonzero(window) >= 5 and fall > 0:
        slope = float(np.polyfit(t[window], top[window], 1)[0])
        out["interface_speed"] = -slope
        out["interface_fit_window"] = [float(t[window][0]), float(t[window][-1])]
        if hindered:
            out["error_richardson_zaki"] = -slope / hindered["richardson_zaki"] - 1.0
            out["error_mean_field"] = -slope / hindered["drag_law_mean_field"] - 1.0
    weight = n * np.pi / 6.0 * p.diameter**3 * (p.density - f.density) * g
    if np.isfinite(force[-1]):
        out["contact_load_over_buoyant_weight"] = float((n * np.pi / 6.0 * p.diameter**3 * p.density * g
                                                        - force[-1]) / weight)
    if rank == 0:
        log(f"sediment: interface {1e3 * top[0]:.4g} -> {1e3 * top[-1]:.4g} mm, bed surface {1e3 * bed[-1]:.4g} mm; "
            f"kinetic energy at the end {out['kinetic_energy_end_over_peak']:.2e} of its peak")
        if "interface_speed" in out:
            lo, hi = out["interface_fit_window"]
            ref = (f"; Richardson-Zaki {100 * out['error_richardson_zaki']:+.2f} %, mean field "
                   f"{100 * out['error_mean_field']:+.2f} %") if hindered else ""
            log(f"  interface speed (fit over {lo:.3g}-{hi:.3g} s) {out['interface_speed']:.5e} m/s{ref}")
        if "contact_load_over_buoyant_weight" in out:
            log(f"  contacts carry {out['contact_load_over_buoyant_weight']:.4f} of the particles' buoyant weight")
    return {"sediment": out}


def final_bed(case, z):
    """(height [m], porosity, solid fraction profile) of the sediment from the particles' final
    heights ``z`` [m]."""
    from fesed.physics.beds import bed_height_and_porosity

    p, d = case.particles, case.domain
    height, eps = bed_height_and_porosity(z, np.full(len(z), 0.5 * p.diameter), d.size[0] * d.size[1])
    edges, phi = solid_fraction_profile(z, p.diameter, d.size)
    return height, eps, (edges, phi)
