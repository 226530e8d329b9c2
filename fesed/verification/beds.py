"""The reference a flow-through bed is measured against: its pressure drop at each inlet level.

A scene with an inlet and a fixed lattice block is a packed bed: at every held level of the
inlet velocity the solved pressure drop is compared with the bed's drag law
(:func:`fesed.physics.beds.drag_law_pressure_gradient`, the method's exact answer for a uniform
bed) and with the Ergun equation (the measurement the laws are fitted to).
"""

import numpy as np

from fesed.config.schema import Block
from fesed.dem.arrangements import lattice_block
from fesed.physics import beds


def packed_bed(case):
    """(porosity, height [m]) of the case's fixed lattice bed in a flow-through column, or None."""
    arr = case.particles.arrangement
    if case.domain.bottom != "inlet" or not isinstance(arr, Block) or not arr.fixed:
        return None
    _, spacing = lattice_block(arr, case.particles.diameter, case.domain.size, case.domain.periodic)
    layers = max(1, int(round(arr.extent[2] / spacing[2])))
    return arr.porosity, layers * spacing[2]


def held_levels(times, superficial, pressure_drop):
    """The last sample of each run of equal inlet velocities: [(t, U, dP), ...] for U > 0."""
    out = []
    for i, u in enumerate(superficial):
        last = i == len(superficial) - 1 or superficial[i + 1] != u
        if last and u > 0 and i > 0 and superficial[i - 1] == u:
            out.append((float(times[i]), float(u), float(pressure_drop[i])))
    return out


def packed_bed_report(case, times, superficial, pressure_drop, rank=0, log=print):
    """Each held level's pressure drop against the drag law's and Ergun's; the summary's part."""
    bed = packed_bed(case)
    if bed is None:
        return {}
    eps, height = bed
    p, f = case.particles, case.fluid
    law = case.effect("drag").law
    rows = []
    for t, u, dp in held_levels(times, superficial, pressure_drop):
        own = beds.drag_law_pressure_gradient(law, u, eps, p.diameter, f.density, f.viscosity) * height
        ergun = beds.ergun_pressure_gradient(u, eps, p.diameter, f.density, f.viscosity) * height
        rows.append({"t": t, "superficial_velocity": u, "reynolds": f.density * u * p.diameter / f.viscosity,
                     "pressure_drop": dp, "drag_law": own, "ergun": ergun,
                     "error": abs(dp - own) / own, "error_ergun": abs(dp - ergun) / ergun})
    if rank == 0 and rows:
        log(f"packed bed: eps = {eps:g}, height {height:.6g} m, drag law '{law}'")
        log("      U [m/s]    Re_p    dP [Pa]   law [Pa]  error   Ergun [Pa]  vs Ergun")
        for r in rows:
            log(f"  {r['superficial_velocity']:11.4e} {r['reynolds']:7.3g} {r['pressure_drop']:10.5g} "
                f"{r['drag_law']:10.5g} {100 * r['error']:5.2f} % {r['ergun']:10.5g}  {100 * r['error_ergun']:5.2f} %")
    worst = max((r["error"] for r in rows), default=None)
    return {"packed_bed": {"porosity": eps, "height": height, "levels": rows, "error_max": worst}}


def levels_from_rows(rows):
    """(times, U, dP) arrays from the stepper's recorded (t, U, dP) rows."""
    a = np.asarray(rows, float).reshape(-1, 3)
    return a[:, 0], a[:, 1], a[:, 2]
