"""The effects a scene may call for, as a registry of names.

A case lists its physics in ``[effects]``, each as ``name = { parameters }``. Only the
named effects are built, and only what is built is computed: a scene without ``drag`` never
evaluates a drag law. Each registered effect declares its parameter dataclass (validated
like the rest of the case), what it requires and what it excludes, and a builder that makes
its implementation; the implementation's code is imported only when it is built.

Valid names are listed in every error about an unknown one.
"""

import dataclasses
import importlib

import math

from fesed.config.spec import NON_NEGATIVE, POSITIVE, Interval, OneOf, param
from fesed.materials import STANDARD_GRAVITY
from fesed.physics.drag import DRAG_LAWS


@dataclasses.dataclass(frozen=True)
class EffectSpec:
    """One registered effect."""

    name: str
    params: type
    summary: str
    implementation: str  # "module:callable", called as callable(params, case)
    requires: tuple = ()
    excludes: tuple = ()

    def build(self, params, case):
        module, attr = self.implementation.split(":")
        return getattr(importlib.import_module(module), attr)(params, case)


_REGISTRY = {}


def register(spec):
    """Add an effect to the registry (later issues register theirs beside their code)."""
    if spec.name in _REGISTRY:
        raise ValueError(f"effect {spec.name!r} registered twice")
    _REGISTRY[spec.name] = spec
    return spec


def effect_names():
    """All registered effect names, in registration order."""
    return tuple(_REGISTRY)


def effect_spec(name):
    """The spec of ``name``; a KeyError lists the valid names."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise KeyError(f"unknown effect {name!r}; valid effects: {', '.join(_REGISTRY)}") from None


def build_effects(case):
    """Build the implementations of exactly the effects the case names, by name."""
    return {name: effect_spec(name).build(params, case) for name, params in case.effects}


def describe_effects(case):
    """One line per enabled effect, with its parameters, for logs and summaries."""
    lines = []
    for name, params in case.effects:
        args = ", ".join(f"{k}={v!r}" for k, v in dataclasses.asdict(params).items())
        lines.append(f"{name}({args}): {effect_spec(name).summary}")
    return lines


# ---------------------------------------------------------------------------------------------
# Parameters of the built-in effects


@dataclasses.dataclass(frozen=True, kw_only=True)
class GravityParams:
    g: float = param(STANDARD_GRAVITY, unit="m/s^2", rule=POSITIVE,
                     doc="gravitational acceleration, acting along -z")


@dataclasses.dataclass(frozen=True, kw_only=True)
class NoParams:
    pass


@dataclasses.dataclass(frozen=True, kw_only=True)
class DragParams:
    law: str = param("stokes", rule=OneOf(tuple(DRAG_LAWS)), doc="drag law (fesed.physics.drag)")


register(EffectSpec(
    "gravity", GravityParams, "weight m g on every particle, along -z",
    "fesed.physics.body_forces:Gravity"))
register(EffectSpec(
    "buoyancy", NoParams,
    "Archimedes force -rho_f V g of a quiescent fluid (one-way scenes)",
    "fesed.physics.body_forces:Buoyancy", requires=("gravity",), excludes=("two_way",)))
register(EffectSpec(
    "drag", DragParams, "fluid drag gamma (v_f - v_p) with the named law",
    "fesed.physics.body_forces:Drag"))


@dataclasses.dataclass(frozen=True, kw_only=True)
class ContactParams:
    stiffness: float = param(100.0, unit="N/m", rule=Interval(0.0, 1e12, hi_closed=True),
                             doc="normal spring stiffness k_n (at most 1e12: the contact time stays a normal float)")
    restitution: float = param(0.9, unit="-", rule=Interval(0.0, 1.0, hi_closed=True),
                               doc="normal coefficient of restitution")
    friction: float = param(0.5, unit="-", rule=NON_NEGATIVE, doc="Coulomb friction, particle-particle")
    wall_friction: float | None = param(None, unit="-", rule=NON_NEGATIVE,
                                        doc="Coulomb friction at walls; default: friction")
    rolling_friction: float = param(0.0, unit="-", rule=NON_NEGATIVE,
                                    doc="rolling resistance mu_r (torque mu_r R* |F_n|); 0 = none, as LAMMPS")
    tangential_stiffness_ratio: float = param(2.0 / 7.0, unit="-", rule=POSITIVE, doc="k_t / k_n")
    tangential_damping_ratio: float = param(0.5, unit="-", rule=NON_NEGATIVE, doc="c_t / c_n")
    steps_per_collision: float = param(50.0, unit="-", rule=Interval(10.0, math.inf, lo_closed=True),
                                       doc="DEM steps per binary contact time t_c")


register(EffectSpec(
    "contacts", ContactParams,
    "linear spring-dashpot + Cundall-Strack friction between particles and with the walls",
    "fesed.dem.contact_laws:from_effect"))


@dataclasses.dataclass(frozen=True, kw_only=True)
class FluidInertiaParams:
    convection: str = param("oseen", rule=OneOf(("oseen", "picard", "explicit", "none")),
                            doc="convection: semi-implicit Oseen, Oseen + Picard sweeps, explicit (extrapolated, "
                                "on the right-hand side: the operator then changes only where the particles are), "
                                "or none (unsteady Stokes)")
    picard_iterations: int = param(20, rule=Interval(1, 1000, lo_closed=True, hi_closed=True),
                                   doc="most Picard sweeps per fluid step")
    picard_tol: float = param(1e-8, unit="-", rule=Interval(0.0, 1.0), doc="relative velocity change that ends the sweeps")


@dataclasses.dataclass(frozen=True, kw_only=True)
class TwoWayParams:
    porosity_floor: float = param(0.05, unit="-", rule=Interval(0.0, 1.0),
                                  doc="smallest porosity given to the fluid (lower nodes are raised, with a warning)")


register(EffectSpec(
    "two_way", TwoWayParams,
    "two-way DEM-CFD coupling: the fluid is solved with the particles' porosity and the reaction "
    "of their drag, kernel-smoothed (numerics.kernel_width) or counted in cells (numerics.porosity_scheme)",
    "fesed.coupling.effects:two_way", requires=("drag",)))
register(EffectSpec(
    "pressure_gradient", NoParams,
    "pressure-gradient force -V grad p of the solved fluid on every particle (carries buoyancy)",
    "fesed.coupling.effects:pressure_gradient", requires=("two_way",), excludes=("buoyancy",)))
register(EffectSpec(
    "fluid_inertia", FluidInertiaParams,
    "fluid inertia: the BDF time derivative of the fluid and its convection (a solved fluid only)",
    "fesed.fem.terms:inertia_effect", requires=("two_way",)))
