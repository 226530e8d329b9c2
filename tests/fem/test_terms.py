"""A case names its fluid physics; what it does not name is not in the fluid's forms."""

import dataclasses

import pytest

from fesed.config import CaseError, parse_case, parse_overrides
from fesed.effects import FluidInertiaParams
from fesed.fem.terms import fluid_terms, solver_settings
from tests.config.test_validation import BASE
from tests.fem.test_vans import BOX, load


def case_with(sets=(), inertia=None):
    case = parse_case(BASE, file="case.toml", overrides=parse_overrides(sets))
    if inertia is not None:          # (fluid_inertia requires two_way: attach it afterwards)
        case = dataclasses.replace(case, effects=case.effects + (("fluid_inertia", inertia),))
    return case


def test_terms_follow_the_case():
    still = fluid_terms(case_with())
    assert (still.inertia, still.convection, still.porosity, still.exchange) == (False, "none", False, False)
    moving = fluid_terms(case_with(["domain.top=\"free-slip\"", "numerics.fluid_model=\"B\""],
                                   inertia=FluidInertiaParams(convection="picard", picard_iterations=7)),
                         coupled=True)
    assert (moving.inertia, moving.convection, moving.picard_iterations) == (True, "picard", 7)
    assert (moving.porosity, moving.porosity_source, moving.exchange) == (True, True, True)
    assert (moving.top, moving.bottom, moving.model) == ("free-slip", "no-slip", "B")
    water = case_with().fluid
    assert (moving.density, moving.viscosity) == (water.density, water.viscosity)
    assert solver_settings(case_with(["numerics.petsc={ksp_rtol=\"1e-9\"}"])) == ("iterative", {"ksp_rtol": "1e-9"})


def test_a_term_the_scene_does_not_name_is_not_in_the_form(comm, shared_tmp):
    d = str(shared_tmp("terms"))
    mesh, _, facets = load(comm, 1e-3, d)
    from fesed.fem.vans import VANSSolver

    def coefficients(terms):
        s = VANSSolver(mesh, facets, BOX, terms, solver="mumps")
        named = {id(c) for c in s.forms["a"].coefficients()}
        out = None, id(s._u_adv) in named, id(s.eps) in named, id(s.beta) in named
        s.destroy()
        return out

    _, adv, eps, beta = coefficients(fluid_terms(case_with()))
    assert not (adv or eps or beta)                         # plain Stokes: no convection, no porosity, no exchange
    _, adv, eps, beta = coefficients(fluid_terms(case_with(inertia=FluidInertiaParams()), coupled=True))
    assert adv and eps and beta
    _, adv, _, _ = coefficients(fluid_terms(case_with(inertia=FluidInertiaParams(convection="none"))))
    assert not adv                                          # unsteady Stokes


def test_one_way_scenes_refuse_fluid_inertia():
    with pytest.raises(CaseError, match="effects.fluid_inertia.*requires effect 'two_way'"):
        case_with(["effects.fluid_inertia={}"])


def test_one_way_switch_drops_the_solved_fluid_and_restores_buoyancy():
    two = parse_case(BASE, file="case.toml", overrides=parse_overrides(
        ["effects.buoyancy=false", "effects.two_way={}", "effects.pressure_gradient={}", "effects.fluid_inertia={}"]))
    assert {"two_way", "pressure_gradient", "fluid_inertia"} <= set(two.effect_names)
    assert "buoyancy" not in two.effect_names
    one = parse_case(BASE, file="case.toml", one_way=True, overrides=parse_overrides(
        ["effects.buoyancy=false", "effects.two_way={}", "effects.pressure_gradient={}", "effects.fluid_inertia={}"]))
    assert set(one.effect_names) == set(two.effect_names) - {"two_way", "pressure_gradient", "fluid_inertia"} | {"buoyancy"}
    with pytest.raises(CaseError, match="effect 'buoyancy' excludes effect 'two_way'"):
        case_with(["effects.two_way={}", "effects.pressure_gradient={}"])
