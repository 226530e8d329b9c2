"""The reference a flow-through bed is measured against: its pressure drop at each flow level.

A scene with an inlet (or a driven column periodic in z) and a fixed lattice block is a packed
bed: at every held level of the superficial velocity the solved pressure drop is compared with
the bed's drag law
(:func:`fesed.physics.beds.drag_law_pressure_gradient`, the method's exact answer for a uniform
bed) and with the Ergun equation (the measurement the laws are fitted to).
"""

import numpy as np
from scipy import optimize

from fesed.config.schema import Block, FromFile
from fesed.dem.arrangements import lattice_block, lattice_porosity
from fesed.physics import beds
from fesed.physics.inflow import superficial_velocity

#: the ``timeseries.csv`` columns of a flow-through column (an inlet or a driven column), both methods
BED_COLUMNS = ("superficial_velocity [m/s]", "pressure_drop [Pa]", "bed_height [m]", "bed_porosity [-]",
               "fluid_particle_force_z [N]", "end_friction [Pa]")
#: the width of a bed sample row: t and the :data:`BED_COLUMNS`
BED_ROW = 1 + len(BED_COLUMNS)


def bed_row(case, t, drop, z, force, friction=0.0):
    """The :data:`BED_COLUMNS` values at time ``t`` [s]: U(t), the pressure drop ``drop`` [Pa]
    (pressure at z = 0 minus at Lz) less the fluid's hydrostatic rho_f g Lz, the bed's height and
    mean porosity from the particles' heights ``z`` [m], the fluid's force on them ``force``
    [N, along z], and the fluid's own stress on its ends ``friction`` [Pa] (an inlet column:
    :meth:`fesed.fem.vans.VANSSolver.end_friction`; 0 where the column is driven)."""
    d = case.domain
    g = case.effect("gravity").g if case.has("gravity") else 0.0
    height, eps = beds.bed_height_and_porosity(z, np.full(len(z), 0.5 * case.particles.diameter), d.size[0] * d.size[1])
    return (superficial_velocity(d, t), drop - case.fluid.density * g * d.size[2], height, eps, float(force),
            float(friction))


def packed_bed(case):
    """(porosity, height [m]) of the case's fixed lattice bed in a flow-through column, or None."""
    arr = case.particles.arrangement
    flow = case.domain.bottom == "inlet" or case.domain.driven
    if not flow or not arr.fixed:
        return None
    if isinstance(arr, FromFile):                 # a poured bed, frozen: its height and mean porosity
        from fesed.output.results import read_particles

        z = read_particles(arr.path)[0][:, 2]
        height, eps = beds.bed_height_and_porosity(z, np.full(len(z), 0.5 * case.particles.diameter),
                                                   case.domain.size[0] * case.domain.size[1])
        return eps, height
    if not isinstance(arr, Block):
        return None
    positions, spacing = lattice_block(arr, case.particles.diameter, case.domain.size, case.domain.periodic)
    return lattice_porosity(case.particles.diameter, spacing), len(np.unique(positions[:, 2])) * spacing[2]


def held_levels(times, superficial, pressure_drop):
    """The last sample of each run of equal flow velocities: [(t, U, dP), ...] for U > 0."""
    out = []
    for i, u in enumerate(superficial):
        last = i == len(superficial) - 1 or superficial[i + 1] != u
        if last and u > 0 and i > 0 and superficial[i - 1] == u:
            out.append((float(times[i]), float(u), float(pressure_drop[i])))
    return out


def packed_bed_report(case, times, superficial, pressure_drop, rank=0, log=print, force=None, friction=None):
    """Each held level's pressure drop against the drag law's and Ergun's, and the momentum
    balance: the fluid's force on the particles over the area (``force`` [N] per sample) against
    the pressure drop plus the fluid's own stress on its ends (``friction`` [Pa]); the
    summary's part."""
    bed = packed_bed(case)
    if bed is None:
        return {}
    eps, height = bed
    p, f = case.particles, case.fluid
    law = case.effect("drag").law
    rows = []
    area = case.domain.size[0] * case.domain.size[1]
    forces = dict(zip(np.asarray(times, float).tolist(), [None] * len(times) if force is None else force))
    frictions = dict(zip(np.asarray(times, float).tolist(), np.zeros(len(times)) if friction is None else friction))
    for t, u, dp in held_levels(times, superficial, pressure_drop):
        own = beds.drag_law_pressure_gradient(law, u, eps, p.diameter, f.density, f.viscosity) * height
        ergun = beds.ergun_pressure_gradient(u, eps, p.diameter, f.density, f.viscosity) * height
        rows.append({"t": t, "superficial_velocity": u, "reynolds": f.density * u * p.diameter / f.viscosity,
                     "pressure_drop": dp, "drag_law": own, "ergun": ergun,
                     "error": abs(dp - own) / own, "error_ergun": abs(dp - ergun) / ergun,
                     "end_friction": float(frictions[t]),
                     "momentum_balance": None if forces[t] is None else abs(forces[t] / area - dp - frictions[t]) / dp})
    if rank == 0 and rows:
        log(f"packed bed: eps = {eps:g}, height {height:.6g} m, drag law '{law}'")
        log("      U [m/s]    Re_p    dP [Pa]   law [Pa]  error   Ergun [Pa]  vs Ergun")
        for r in rows:
            log(f"  {r['superficial_velocity']:11.4e} {r['reynolds']:7.3g} {r['pressure_drop']:10.5g} "
                f"{r['drag_law']:10.5g} {100 * r['error']:5.2f} % {r['ergun']:10.5g}  {100 * r['error_ergun']:5.2f} %")
    worst = max((r["error"] for r in rows), default=None)
    balance = [r["momentum_balance"] for r in rows if r["momentum_balance"] is not None]
    if rank == 0 and balance:
        log(f"  momentum: |F_particles / A - dP - end friction| / dP at most {max(balance):.2e} (end friction at "
            f"most {max(abs(r['end_friction']) / r['pressure_drop'] for r in rows):.2e} of dP)")
    return {"packed_bed": {"porosity": eps, "height": height, "levels": rows, "error_max": worst,
                           "momentum_balance_max": max(balance, default=None)}}


def bed_report(case, rows, n_particles, rank=0, log=print):
    """The verdict of a flow-through column from its samples ``rows`` = [[t, U, dP, H, eps_bed, F_z, tau]]:
    a fixed lattice bed against its drag law and Ergun, a free bed against its buoyant weight and,
    at each held flow level, its porosity against Richardson-Zaki."""
    if packed_bed(case) is not None:
        return packed_bed_report(case, rows[:, 0], rows[:, 1], rows[:, 2], rank, log, force=rows[:, 5],
                                 friction=rows[:, 6] if rows.shape[1] > 6 else None)
    if case.particles.arrangement.fixed or not case.has("gravity"):
        return {}
    d = case.domain
    if d.flow_schedule is None and d.flow_ramp is None:
        return held_fluidised_report(case, rows, n_particles, rank, log)
    out = fluidised_bed_report(case, rows, n_particles, rank, log)
    if d.flow_schedule is not None and len(held_plateaus(d, rows[-1, 0])) >= 2:
        out.update(expansion_report(case, rows, n_particles, rank, log))
    return out


def held_plateaus(domain, t_end):
    """The held flow levels of ``domain`` up to ``t_end`` [s]: [(t0, t1, U), ...] with U > 0 the
    superficial velocity from t0 to t1 (a schedule's pairs of points at one value, its last value
    to t_end; a ramp's end to t_end; the whole run for one velocity)."""
    if domain.flow_schedule is None:
        start = domain.flow_ramp or 0.0
        U = domain.flow_velocity or 0.0
        return [(start, t_end, U)] if U > 0 and t_end > start else []
    points = [(float(t), float(u)) for t, u in domain.flow_schedule] + [(float(t_end), float(domain.flow_schedule[-1][1]))]
    out = []
    for (t0, u0), (t1, u1) in zip(points, points[1:]):
        t1 = min(t1, t_end)
        if u0 == u1 and u0 > 0 and t1 > t0:
            if out and out[-1][1] == t0 and out[-1][2] == u0:
                t0 = out.pop()[0]
            out.append((t0, t1, u0))
    return out


def _held_level(case, rows, n, t0, t1, share):
    """The bed at the flow level U held from ``t0`` to ``t1``: mean dP / W, its spread and the mean bed
    porosity over the last ``share`` of the hold, beside the porosity at which the drag law's mean
    field (seed eq 20 read as U(eps)) carries the bed at U and Richardson-Zaki's, (U/v_t)^(1/n)."""
    from fesed.physics import settling

    p, f = case.particles, case.fluid
    g = case.effect("gravity").g
    area = case.domain.size[0] * case.domain.size[1]
    weight = n * np.pi / 6.0 * p.diameter**3 * (p.density - f.density) * g / area
    t, u, dp, height, eps = rows.T[:5]
    late = (t >= t0 + (1.0 - share) * (t1 - t0)) & (t <= t1 * (1 + 1e-12))
    U = float(u[late][-1])
    law = case.effect("drag").law
    args = (p.diameter, p.density, f.density, f.viscosity, g)
    mean_field = optimize.brentq(lambda e: settling.block_terminal_velocity(e, *args, law) - U, 0.3, 0.999)
    vt = settling.terminal_velocity(law, *args)
    n_rz = beds.richardson_zaki_exponent(settling.reynolds_number(vt, p.diameter, f.density, f.viscosity))
    eps_bed = float(np.mean(eps[late]))
    rz = (U / vt) ** (1.0 / n_rz)
    return {"superficial_velocity": U, "t_start": t0, "t_end": t1, "buoyant_weight_per_area": weight,
            "pressure_drop_over_weight": float(np.mean(dp[late])) / weight,
            "pressure_drop_over_weight_spread": float(np.std(dp[late])) / weight,
            "bed_porosity": eps_bed, "bed_porosity_spread": float(np.std(eps[late])),
            "porosity_mean_field": mean_field, "porosity_richardson_zaki": rz, "richardson_zaki_exponent": n_rz,
            "error_richardson_zaki": eps_bed / rz - 1.0, "error_mean_field": eps_bed / mean_field - 1.0}


def held_fluidised_report(case, rows, n, rank=0, log=print, share=0.3):
    """A free bed at one held superficial velocity U: over the last ``share`` of the run, the
    pressure drop against the bed's buoyant weight per area W and its porosity against the drag
    law's mean field and Richardson-Zaki (:func:`_held_level`)."""
    out = _held_level(case, rows, n, 0.0, float(rows[-1, 0]), share)
    if rank == 0:
        log(f"fluidised bed at U = {out['superficial_velocity']:.5g} m/s: {n} particles, buoyant weight per area "
            f"{out['buoyant_weight_per_area']:.5g} Pa; dP / weight {out['pressure_drop_over_weight']:.4f} (last "
            f"{100 * share:.0f} % of the run, spread {out['pressure_drop_over_weight_spread']:.1e})")
        log(f"  bed porosity {out['bed_porosity']:.4f}; the '{case.effect('drag').law}' law's mean field carries the "
            f"bed at U at eps = {out['porosity_mean_field']:.4f}, Richardson-Zaki (n = "
            f"{out['richardson_zaki_exponent']:.3f}) at {out['porosity_richardson_zaki']:.4f}")
    return {"fluidised_bed": out}


def expansion_report(case, rows, n, rank=0, log=print, share=1.0 / 3.0):
    """A free bed's expansion curve eps(U): at each held level of a flow schedule, the mean bed
    porosity over the last ``share`` of the hold against Richardson-Zaki and the drag law's mean
    field, and dP / W (:func:`_held_level`)."""
    levels = [_held_level(case, rows, n, t0, t1, share) for t0, t1, _ in held_plateaus(case.domain, float(rows[-1, 0]))]
    if rank == 0 and levels:
        log(f"bed expansion ('{case.effect('drag').law}' drag, Richardson-Zaki n = {levels[0]['richardson_zaki_exponent']:.3f};"
            f" last {100 * share:.0f} % of each held level):")
        log("      U [m/s]   eps bed   Richardson-Zaki        mean field      dP / W")
        for r in levels:
            log(f"  {r['superficial_velocity']:11.4e}   {r['bed_porosity']:.4f}   {r['porosity_richardson_zaki']:.4f} "
                f"({100 * r['error_richardson_zaki']:+5.2f} %)   {r['porosity_mean_field']:.4f} "
                f"({100 * r['error_mean_field']:+5.2f} %)   {r['pressure_drop_over_weight']:.4f}")
    return {"bed_expansion": {"levels": levels,
                              "error_richardson_zaki_max": max(abs(r["error_richardson_zaki"]) for r in levels),
                              "error_mean_field_max": max(abs(r["error_mean_field"]) for r in levels)}}


def fluidised_bed_report(case, rows, n, rank=0, log=print):
    """A free bed fluidised by a rising inlet velocity: its buoyant weight per area W, the
    minimum fluidisation velocity of Ergun at the packed bed's porosity (the last sample before
    the inlet first moves) against the one read off the rising branch (a fit dP = aU + bU^2
    below 0.9 W, solved for dP = W), and the mean dP / W of every sample above 1.5 U_mf, rising
    and falling (a fluidised bed's pressure drop fluctuates with its bubbles)."""
    p, f = case.particles, case.fluid
    g = case.effect("gravity").g
    area = case.domain.size[0] * case.domain.size[1]
    volume = np.pi / 6.0 * p.diameter**3
    weight = n * volume * (p.density - f.density) * g / area
    t, u, dp, height, eps = rows.T[:5]
    still = np.flatnonzero(u <= 0.0)
    moving = np.flatnonzero(u > 0.0)
    if len(moving) == 0 or len(still) == 0 or still[0] > moving[0]:
        return {}
    start = still[still < moving[0]][-1]
    eps_mf, height_mf = float(eps[start]), float(height[start])
    predicted = beds.minimum_fluidisation_velocity(eps_mf, p.diameter, p.density, f.density, f.viscosity, g)
    peak = int(np.argmax(u))
    rising = np.arange(start + 1, peak + 1)
    packed = rising[dp[rising] < 0.9 * weight]
    measured = None
    if len(packed) >= 2:
        a, b = np.linalg.lstsq(np.stack([u[packed], u[packed] ** 2], 1), dp[packed], rcond=None)[0]
        roots = np.roots([b, a, -weight]) if b != 0 else np.array([weight / a])
        real = [float(r.real) for r in roots if abs(r.imag) < 1e-12 and r.real > 0]
        measured = min(real) if real else None
    above = np.flatnonzero(u > 1.5 * predicted)
    ratio = float(np.mean(dp[above] / weight)) if len(above) else None
    out = {"buoyant_weight_per_area": weight, "porosity_packed": eps_mf, "height_packed": height_mf,
           "minimum_fluidisation_predicted": predicted, "minimum_fluidisation_measured": measured,
           "pressure_drop_over_weight": ratio, "samples_above_1_5_umf": int(len(above)),
           "pressure_drop_over_weight_spread": float(np.std(dp[above] / weight)) if len(above) else None,
           "bed_porosity_max": float(eps.max())}
    if rank == 0:
        log(f"fluidised bed: {n} particles, buoyant weight per area {weight:.5g} Pa; packed bed eps = {eps_mf:.4f}, "
            f"height {height_mf:.4g} m")
        log(f"  U_mf: Ergun at the packed porosity {predicted:.4g} m/s; from the rising dP-U curve "
            + (f"{measured:.4g} m/s ({100 * (measured / predicted - 1):+.1f} %)" if measured else "not reached"))
        if ratio is not None:
            log(f"  dP / weight above 1.5 U_mf: {ratio:.4f} (mean of {len(above)} samples)")
    return {"fluidised_bed": out}
