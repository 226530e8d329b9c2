"""Reading a case: TOML file -> overrides -> frozen :class:`Case`, fully validated.

Everything here is pure (no MPI, no output), so every rank that loads the same file reaches
the same verdict; :func:`fesed.parallel.load_case_collective` makes that agreement explicit.
"""

import dataclasses
import math
import pathlib
import tomllib

import numpy as np

from fesed import materials
from fesed.config.convert import build_dataclass
from fesed.config.errors import MISSING, CaseError
from fesed.config.schema import Block, Case, FromFile, RandomPacking, Single


def parse_overrides(pairs):
    """``["fluid.name=air", "numerics.dt=1e-5"]`` -> ``{("fluid", "name"): "air", ...}``.

    A value is read as a TOML value (numbers, booleans, lists, inline tables); anything
    that is not valid TOML is taken as a string.
    """
    out = {}
    for pair in pairs:
        if "=" not in pair:
            raise CaseError("--set", pair, MISSING, "overrides are written KEY=VALUE, e.g. fluid.name=air",
                            reason="malformed override")
        key, text = (s.strip() for s in pair.split("=", 1))
        parts = tuple(key.split("."))
        if not key or any(not p for p in parts):
            raise CaseError("--set", key, text, "the key is a dotted path such as numerics.dt",
                            reason="malformed override")
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            value = text
        out[parts] = value
    return out


#: What a two-way scene names that a one-way one cannot have (``--one-way``).
TWO_WAY_ONLY = ("two_way", "pressure_gradient", "fluid_inertia")


def _apply_overrides(raw, overrides, file):
    """Set each dotted key; ``effects.NAME = false`` removes the effect NAME."""
    for parts, value in overrides.items():
        if len(parts) == 2 and parts[0] == "effects" and value is False:
            effects = raw.get("effects")
            if isinstance(effects, dict):
                effects.pop(parts[1], None)
            continue
        table = raw
        for i, p in enumerate(parts[:-1]):
            nxt = table.setdefault(p, {})
            if not isinstance(nxt, dict):
                raise CaseError(file, ".".join(parts[: i + 1]), nxt, "is not a table, so it has no sub-keys",
                                reason="bad override")
            table = nxt
        table[parts[-1]] = value


def _complete_fluid(raw, file):
    """Fill a named fluid's density and viscosity from seed Table 3 (explicit keys win)."""
    fluid = raw.setdefault("fluid", {})
    if not isinstance(fluid, dict):
        return
    name = fluid.get("name", "custom" if ("density" in fluid or "viscosity" in fluid) else "water")
    if isinstance(name, str) and name in materials.FLUIDS:
        rho, mu = materials.FLUIDS[name]
        fluid.setdefault("density", rho)
        fluid.setdefault("viscosity", mu)
    elif name == "custom":
        for k in ("density", "viscosity"):
            if k not in fluid:
                raise CaseError(file, f"fluid.{k}", MISSING,
                                "a custom fluid needs both density and viscosity "
                                f"(or a named fluid: {', '.join(materials.FLUIDS)})", reason="missing key")
    fluid.setdefault("name", name)


def _make_one_way(raw):
    """The same scene with the fluid at rest: drop the two-way effects; the buoyancy of the
    quiescent fluid replaces the pressure-gradient force."""
    effects = raw.get("effects")
    if not isinstance(effects, dict):
        return
    if "pressure_gradient" in effects:
        effects.setdefault("buoyancy", {})
    for name in TWO_WAY_ONLY:
        effects.pop(name, None)


def parse_case(text, file="<case>", overrides=None, name=None, one_way=False):
    """Build a validated :class:`Case` from TOML ``text``; ``one_way``: see :func:`_make_one_way`."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise CaseError(file, "", MISSING, "the file must be valid TOML", reason=f"malformed TOML: {err}") from None
    _apply_overrides(raw, overrides or {}, file)
    if one_way:
        _make_one_way(raw)
    raw.setdefault("name", name or pathlib.Path(file).stem)
    _complete_fluid(raw, file)
    case = build_dataclass(Case, raw, "", file)
    case = dataclasses.replace(case, source=str(file))
    validate(case)
    return case


def load_case(path, overrides=None, one_way=False):
    """Read and validate the case file at ``path`` (``overrides`` from :func:`parse_overrides`)."""
    path = pathlib.Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise CaseError(path, "", MISSING, "the case file must exist", reason="no such file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise CaseError(path, "", MISSING, "the case file must be a readable UTF-8 text file",
                        reason=str(err)) from None
    return parse_case(text, file=str(path), overrides=overrides, one_way=one_way)


# ---------------------------------------------------------------------------------------------
# Rules that relate several keys.

#: Largest solid fraction of the region random particles are placed in before they pour.
RANDOM_FILL_MAX_SOLID_FRACTION = 0.35


def validate(case):
    """Cross-key rules; each raises a :class:`CaseError` naming the key it is about."""
    file = case.source
    size, periodic = case.domain.size, case.domain.periodic
    d = case.particles.diameter
    r = 0.5 * d
    axes = "xyz"

    for i in range(3):
        if d >= size[i]:
            raise CaseError(file, "particles.diameter", d, f"must be smaller than the box (L{axes[i]} = {size[i]:g} m)")

    arr = case.particles.arrangement
    key = "particles.arrangement"
    if isinstance(arr, Single):
        for i in range(3):
            lo, hi = (0.0, size[i]) if periodic[i] else (r, size[i] - r)
            x = arr.position[i]
            inside = lo <= x < hi if periodic[i] else lo <= x <= hi
            if not inside:
                span = f"[0, {size[i]:g}) (periodic)" if periodic[i] else f"[{lo:g}, {hi:g}] (particle inside the walls)"
                raise CaseError(file, f"{key}.position[{i}]", x, f"must lie in {span} m",
                                reason="particle outside the domain")
    elif isinstance(arr, Block):
        for i in range(3):
            c, e = arr.center[i], arr.extent[i]
            if periodic[i]:
                if not (0.0 <= c < size[i]) or e > size[i] * (1 + 1e-12):
                    raise CaseError(file, f"{key}.extent[{i}]" if e > size[i] else f"{key}.center[{i}]",
                                    e if e > size[i] else c,
                                    f"along periodic {axes[i]} the centre must lie in [0, {size[i]:g}) m "
                                    f"and the extent be at most the period {size[i]:g} m",
                                    reason="block outside the domain")
            elif c - 0.5 * e < 0.0 or c + 0.5 * e > size[i] * (1 + 1e-12):
                raise CaseError(file, f"{key}.extent[{i}]", e,
                                f"the block [{c - 0.5 * e:g}, {c + 0.5 * e:g}] m must lie inside [0, {size[i]:g}] m",
                                reason="block outside the domain")
            if e < d:
                raise CaseError(file, f"{key}.extent[{i}]", e, f"must be at least one diameter ({d:g} m)")
    elif isinstance(arr, FromFile):
        _validate_particle_file(arr, file, key, size, periodic, d, axes)
    elif isinstance(arr, RandomPacking):
        vol = 1.0
        for i in range(3):
            lo, hi = arr.region_min[i], arr.region_max[i]
            wlo, whi = (0.0, size[i]) if periodic[i] else (r, size[i] - r)
            if not (wlo <= lo < hi <= whi):
                raise CaseError(file, f"{key}.region_max[{i}]", hi,
                                f"the fill region must satisfy {wlo:g} <= region_min < region_max <= {whi:g} m",
                                reason="particles outside the domain")
            vol *= hi - lo
        fraction = arr.count * math.pi / 6.0 * d**3 / vol
        if fraction > RANDOM_FILL_MAX_SOLID_FRACTION:
            raise CaseError(file, f"{key}.count", arr.count,
                            f"the fill region holds at most solid fraction {RANDOM_FILL_MAX_SOLID_FRACTION} "
                            f"(this count gives {fraction:.3f}); enlarge the region or lower the count")

    _validate_ends(case, file)
    num = case.numerics
    sph = num.method == "sph-dem"
    if sph and num.sph.conserve_volume and num.sph.continuity != "mixture":
        raise CaseError(file, "numerics.sph.conserve_volume", True,
                        f"needs numerics.sph.continuity = 'mixture' (it is {num.sph.continuity!r}): seed eq 5 takes "
                        "the porosity from the particles, so its fluid volume is not a sum of its own rates")
    if sph and num.sph.background_on_particles and num.sph.scheme == "transport":
        raise CaseError(file, "numerics.sph.background_on_particles", True,
                        "needs numerics.sph.scheme = 'seed': under the transport scheme the background pressure "
                        "moves the fluid particles and exerts no force on the fluid")
    if sph and num.sph.background_on_particles and not case.has("pressure_gradient"):
        raise CaseError(file, "numerics.sph.background_on_particles", True,
                        "needs the pressure_gradient effect: without it the particles feel no pressure force")
    if sph and case.has("two_way"):
        _validate_sph(case, file, size, periodic, axes)
    if num.dt is not None and num.dt > num.t_end:
        raise CaseError(file, "numerics.dt", num.dt, f"must not exceed numerics.t_end = {num.t_end:g} s")
    if num.dt_dem is not None and num.dt is not None and num.dt_dem > num.dt:
        raise CaseError(file, "numerics.dt_dem", num.dt_dem, f"must not exceed the fluid step numerics.dt = {num.dt:g} s")
    for i in range(3):
        if num.cell_size > 0.5 * size[i]:
            raise CaseError(file, "numerics.cell_size", num.cell_size,
                            f"must be at most half the box (L{axes[i]}/2 = {0.5 * size[i]:g} m)")
    if num.kernel_width is not None and num.kernel_width > 0.5 * min(size):
        raise CaseError(file, "numerics.kernel_width", num.kernel_width,
                        f"must be at most half the smallest box side ({0.5 * min(size):g} m)")
    _validate_self_disturbance(case, file)
    if sph:
        return
    if case.has("two_way") and periodic[2] and not case.has("fluid_inertia"):
        raise CaseError(file, "domain.periodic", list(periodic),
                        "a two-way DEM-CFD column periodic in z needs the fluid_inertia effect (without walls "
                        "only the fluid's mass term fixes its velocity); name it or use [true, true, false]")
    if num.pic_cell_size is not None and num.pic_cell_size > min(size):
        raise CaseError(file, "numerics.pic_cell_size", num.pic_cell_size,
                        f"must be at most the smallest box side ({min(size):g} m)")
    kernel = case.has("two_way") and num.porosity_scheme == "kernel"
    if kernel and num.kernel_width is not None and num.kernel_width < num.cell_size:
        raise CaseError(file, "numerics.kernel_width", num.kernel_width,
                        f"must be at least numerics.cell_size = {num.cell_size:g} m, so that kernels reach "
                        "mesh nodes (or leave it unset: 2 max(d, cell_size); one that reaches none stops the run)")
    if kernel and num.kernel_width is None and case.kernel_radius > 0.5 * min(size):
        raise CaseError(file, "numerics.cell_size", num.cell_size,
                        f"gives the default kernel radius 2 max(d, cell_size) = {case.kernel_radius:g} m, more "
                        f"than half the smallest box side ({0.5 * min(size):g} m); refine or set numerics.kernel_width")


def _validate_self_disturbance(case, file):
    """``numerics.self_disturbance = 'subtract'`` (fesed/coupling/disturbance.py) is DEM-CFD's; it
    needs a fluid that is linear in u for a given porosity, the kernel coupling, and a closed column: the
    disturbance of a point force has no steady state in a column periodic in z, and an inlet
    belongs to the background flow."""
    num = case.numerics
    if num.self_disturbance == "none" or not case.has("two_way") or num.method != "dem-cfd":
        return      # one-way: no disturbance to take out; SPH-DEM reads the fluid as solved (the advisor says so)
    key, value = "numerics.self_disturbance", num.self_disturbance
    convection = case.fluid_convection
    rules = ((num.porosity_scheme == "kernel", f"needs numerics.porosity_scheme = 'kernel', not {num.porosity_scheme!r}"),
             (convection in ("none", "explicit"),
              f"needs a fluid linear in u: fluid_inertia.convection 'explicit' or 'none', not {convection!r}"),
             (case.domain.closed,
              "needs a column closed by walls at z = 0 and z = Lz (not periodic in z, no inlet)"))
    for ok, why in rules:
        if not ok:
            raise CaseError(file, key, value, f"{why}; numerics.self_disturbance = 'none' reads the fluid as solved")


#: The overlap with a wall (over d) a particle of a particles file may have: a bed at rest
#: presses into its bottom wall by its weight over the contact stiffness.
PARTICLE_FILE_OVERLAP = 0.01


def _validate_particle_file(arr, file, key, size, periodic, d, axes):
    """The file reads, its particles have the case's diameter and lie inside the walls."""
    from fesed.output.results import read_particles

    try:
        pos, _, diam = read_particles(arr.path)
    except (OSError, ValueError) as err:
        raise CaseError(file, f"{key}.path", arr.path, f"must be a readable particles CSV: {err}",
                        reason="unreadable particles file") from None
    if len(pos) == 0:
        raise CaseError(file, f"{key}.path", arr.path, "holds no particles")
    if diam is not None and not np.allclose(diam, d, rtol=1e-9):
        raise CaseError(file, f"{key}.path", arr.path, f"holds diameters {diam.min():g}-{diam.max():g} m; "
                        f"particles.diameter is {d:g} m (fesed's particles are monodisperse)")
    for i in range(3):
        touch = 0.5 * d - PARTICLE_FILE_OVERLAP * d       # a bed at rest presses into its wall a little
        lo, hi = (0.0, size[i]) if periodic[i] else (touch, size[i] - touch)
        bad = (pos[:, i] < lo) | (pos[:, i] > hi)
        if np.any(bad):
            raise CaseError(file, f"{key}.path", arr.path, f"{int(bad.sum())} particle(s) with {axes[i]} outside "
                            f"[{lo:g}, {hi:g}] m (the box, a radius less {PARTICLE_FILE_OVERLAP:g} d inside its walls)",
                            reason="particles outside the domain")


def _validate_ends(case, file):
    """An inlet at the bottom and an outlet at the top come together, on a wall-bounded z, in a
    DEM-CFD scene when the fluid is solved; the flow keys only with an inlet or in a column
    periodic in z (driven by its mean pressure gradient, either method). Without two_way the
    flow is the undisturbed uniform upflow U(t), not solved (fesed/runs/one_way.py)."""
    dom = case.domain
    inlet = dom.bottom == "inlet"
    if inlet and dom.periodic[2]:
        raise CaseError(file, "domain.bottom", dom.bottom, "an inlet needs z not periodic "
                        "(domain.periodic = [.., .., false])", reason="inlet on a periodic axis")
    if dom.top == "outlet" and not inlet:
        raise CaseError(file, "domain.top", dom.top, "an outlet needs domain.bottom = 'inlet' (a closed bottom "
                        "with an open top is not a flow-through column)", reason="outlet without an inlet")
    if inlet and dom.top != "outlet":
        raise CaseError(file, "domain.top", dom.top, "must be 'outlet' with domain.bottom = 'inlet' (what flows in "
                        "must flow out)", reason="inlet without an outlet")
    keys = {"flow_velocity": dom.flow_velocity, "flow_ramp": dom.flow_ramp, "flow_schedule": dom.flow_schedule}
    if not (inlet or dom.periodic[2]):
        for name, value in keys.items():
            if value is not None:
                raise CaseError(file, f"domain.{name}", value, "needs domain.bottom = 'inlet' or a column "
                                "periodic in z (domain.periodic = [.., .., true], driven by its mean pressure gradient)")
        return
    if not inlet and all(value is None for value in keys.values()):
        return                                    # a periodic column, not driven
    what = "an inlet" if inlet else "a driven column"
    if (dom.flow_velocity is None) == (dom.flow_schedule is None):
        raise CaseError(file, "domain.flow_velocity", dom.flow_velocity,
                        f"{what} needs exactly one of domain.flow_velocity and domain.flow_schedule",
                        reason="missing flow velocity" if dom.flow_velocity is None else "two flow velocities")
    if dom.flow_ramp is not None and dom.flow_schedule is not None:
        raise CaseError(file, "domain.flow_ramp", dom.flow_ramp, "ramps domain.flow_velocity only; write the "
                        "ramp into domain.flow_schedule instead")
    if inlet and case.has("two_way") and case.numerics.method != "dem-cfd":
        raise CaseError(file, "domain.bottom", dom.bottom, "an inlet needs the FEM fluid: numerics.method = "
                        "'dem-cfd' (SPH-DEM runs a flow in a column periodic in z, driven by its mean pressure "
                        "gradient)")


def _validate_sph(case, file, size, periodic, axes):
    """What a two-way SPH-DEM scene needs beyond the common checks."""
    num = case.numerics
    if not case.has("fluid_inertia"):
        raise CaseError(file, "effects", list(case.effect_names),
                        "must name fluid_inertia with numerics.method = 'sph-dem': SPH always solves "
                        "the fluid's inertia (it moves with the fluid), so a scene without it cannot be run by SPH")
    spacing = case.sph_spacing
    lattice = max(size[i] / max(1, round(size[i] / spacing)) for i in range(3))
    support = 2.0 * num.sph.smoothing_factor * lattice
    for i in range(3):
        if periodic[i] and support >= 0.5 * size[i]:
            key = "numerics.sph.spacing" if num.sph.spacing or spacing < num.cell_size else "numerics.cell_size"
            raise CaseError(file, key, spacing,
                            f"gives (as the lattice spacing {lattice:.4g} m that tiles the box) the SPH kernel support "
                            f"2 h = {support:.4g} m, which must be below half the "
                            f"periodic length L{axes[i]}/2 = {0.5 * size[i]:g} m; refine the spacing")
    if num.sph.hydrostatic == "solved" and periodic[2]:
        raise CaseError(file, "numerics.sph.hydrostatic", num.sph.hydrostatic,
                        "must be 'analytic' in a column periodic in z (there is no bottom to carry the weight)")
