"""The effect registry: names, errors, build-only-what-is-named, and the force formulas."""

import math

import numpy as np
import pytest

from fesed import effects
from fesed.config import CaseError, parse_case, parse_overrides

from tests import effect_probe
from tests.config.test_validation import BASE


@pytest.fixture
def probe_effect():
    spec = effects.register(effects.EffectSpec("probe", effects.NoParams, "counts builds",
                                               "tests.effect_probe:Probe"))
    effect_probe.BUILT.clear()
    yield spec
    del effects._REGISTRY["probe"]


def case_with(sets=(), text=BASE):
    return parse_case(text, file="case.toml", overrides=parse_overrides(sets))


def test_builtin_effects_are_registered():
    assert {"gravity", "buoyancy", "drag"} <= set(effects.effect_names())


def test_unknown_effect_lists_valid_names():
    with pytest.raises(KeyError, match="valid effects: gravity, buoyancy, drag"):
        effects.effect_spec("magnetism")


def test_registering_twice_is_an_error():
    with pytest.raises(ValueError, match="registered twice"):
        effects.register(effects.EffectSpec("gravity", effects.NoParams, "", "x:y"))


def test_only_named_effects_are_built(probe_effect):
    case = case_with()
    built = effects.build_effects(case)
    assert sorted(built) == ["buoyancy", "drag", "gravity"]
    assert effect_probe.BUILT == []
    case = case_with(["effects.probe={}"])
    built = effects.build_effects(case)
    assert "probe" in built and effect_probe.BUILT == ["base"]


def test_a_scene_without_drag_builds_no_drag_law():
    text = BASE.replace('drag = { law = "stokes" }\n', "")
    case = case_with(text=text)
    assert case.effect_names == ("gravity", "buoyancy")
    assert "drag" not in effects.build_effects(case)
    with pytest.raises(KeyError):
        case.effect("drag")


def test_effects_are_described_with_parameters():
    lines = effects.describe_effects(case_with(["effects.drag.law='di_felice'"]))
    assert lines[0].startswith("gravity(g=9.81)")
    assert lines[2].startswith("drag(law='di_felice')")


def test_effect_parameters_are_validated():
    with pytest.raises(CaseError, match="effects.gravity.g = -9.81 is not allowed: must be > 0 m/s"):
        case_with(["effects.gravity.g=-9.81"])


def test_gravity_and_buoyancy_forces():
    case = case_with(["effects.gravity.g=10.0"])
    built = effects.build_effects(case)
    d = np.array([1e-4, 2e-4])
    vol = math.pi * d**3 / 6
    mass = 2500.0 * vol
    fg = built["gravity"].force(mass, vol)
    fb = built["buoyancy"].force(mass, vol)
    np.testing.assert_array_equal(fg[:, :2], 0.0)
    np.testing.assert_allclose(fg[:, 2], -mass * 10.0, rtol=1e-15)
    np.testing.assert_allclose(fb[:, 2], 1000.0 * vol * 10.0, rtol=1e-15)
    # net weight is (rho_p - rho_f) V g: the numerator of seed eq 18
    np.testing.assert_allclose((fg + fb)[:, 2], -(2500.0 - 1000.0) * vol * 10.0, rtol=1e-14)


def test_drag_effect_gives_stokes_coefficient():
    built = effects.build_effects(case_with())
    gamma = built["drag"].coefficient(np.array([0.0, 1e-3]), 1.0, np.array([1e-4, 1e-4]))
    np.testing.assert_allclose(gamma, 3 * math.pi * 8.9e-4 * 1e-4, rtol=1e-15)
