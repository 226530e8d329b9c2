"""Drag laws against their literature forms, written independently here, and their limits.

The library stores every law as the normalised drag F_hat(Re, eps); the references below
are written in each paper's own variables (Cd, beta, or the force itself) and converted to
a force magnitude, which the library's gamma * |v_p - v_f| must equal.
"""

import math

import numpy as np
import pytest

from fesed.physics import drag

RHO, MU, D = 1000.0, 8.9e-4, 1.0e-4
V = math.pi * D**3 / 6.0


def cd_schiller(re):
    return 24.0 / re * (1.0 + 0.15 * re**0.687) if re < 1000 else 0.44


def ref_force(law, slip, eps):
    """Drag force magnitude [N] from the law's published form; slip = |v_p - v_f|."""
    ut = eps * slip                      # superficial slip, seed eq 11
    re = RHO * ut * D / MU               # seed's Re
    rep = RHO * slip * D / MU            # Re on the interstitial slip (Gidaspow's Re_p)
    if law == "stokes":
        return 3.0 * math.pi * MU * D * ut
    if law == "clift":                   # seed eq 12 with eq 10, f = 1
        cd = 24.0 / re if re < 0.5 else cd_schiller(re)
        return 0.125 * cd * math.pi * D**2 * RHO * ut**2
    if law == "schiller_naumann":
        return 0.125 * cd_schiller(re) * math.pi * D**2 * RHO * ut**2
    if law == "di_felice":               # Di Felice 1994: F = Cd rho pi d^2/8 eps^2 |u|^2 eps^-chi
        cd = (0.63 + 4.8 / math.sqrt(re)) ** 2
        chi = 3.7 - 0.65 * math.exp(-((1.5 - math.log10(re)) ** 2) / 2.0)
        return cd * RHO * math.pi * D**2 / 8.0 * eps**2 * slip**2 * eps ** (-chi)
    if law == "coulson_richardson":      # seed eq 16: f_d = pi/4 d^2 rho |u_t| (...)^3.45, F = f_d |u_t|
        return math.pi / 4.0 * D**2 * RHO * ut * (1.8 * re**-0.31 + 0.293 * re**-0.06) ** 3.45 * ut
    if law in ("wen_yu", "gidaspow") and (law == "wen_yu" or eps >= 0.8):
        cd = 24.0 / (eps * rep) * (1.0 + 0.15 * (eps * rep) ** 0.687) if eps * rep < 1000 else 0.44
        beta = 0.75 * cd * eps * (1.0 - eps) * RHO * slip / D * eps**-2.65
        return beta * V / (1.0 - eps) * slip
    if law in ("ergun", "gidaspow"):
        beta = 150.0 * (1 - eps) ** 2 * MU / (eps * D**2) + 1.75 * (1 - eps) * RHO * slip / D
        return beta * V / (1.0 - eps) * slip
    if law == "beetstra":                # Beetstra et al. 2007 eq 9, F_d = 3 pi mu d U F, U superficial
        phi = 1.0 - eps
        f = (10 * phi / eps**2 + eps**2 * (1 + 1.5 * math.sqrt(phi))
             + 0.413 * re / (24 * eps**2) * (1 / eps + 3 * phi * eps + 8.4 * re**-0.343)
             / (1 + 10 ** (3 * phi) * re ** (-(1 + 4 * phi) / 2)))
        return 3.0 * math.pi * MU * D * ut * f
    if law == "dallavalle":              # F = Cd rho pi d^2/8 |u_t|^2
        return (0.63 + 4.8 / math.sqrt(re)) ** 2 * RHO * math.pi * D**2 / 8.0 * ut**2
    if law == "rong":                    # Rong et al. 2013 eqs 5-7: Di Felice's F with their beta
        cd = (0.63 + 4.8 / math.sqrt(re)) ** 2
        b = 2.65 * (eps + 1) - (5.3 - 3.5 * eps) * eps**2 * math.exp(-((1.5 - math.log10(re)) ** 2) / 2)
        return 0.5 * cd * RHO * math.pi * D**2 / 4.0 * eps**2 * slip**2 * eps**-b
    if law == "koch_hill":               # van der Hoef et al. 2005 eq 7 with Koch & Hill's F0, F3;
        phi = 1.0 - eps                  # beta = 18 mu eps^2 phi F / d^2, force = beta V / phi |u|
        if phi < 0.4:
            f0 = (1 + 3 * (phi / 2) ** 0.5 + 135 / 64 * phi * math.log(phi) + 16.14 * phi) / (
                1 + 0.681 * phi - 8.48 * phi**2 + 8.16 * phi**3)
        else:
            f0 = 10 * phi / (1 - phi) ** 3
        f3 = 0.0673 + 0.212 * phi + 0.0232 / (1 - phi) ** 5
        beta = 18 * MU * eps**2 * phi / D**2 * (f0 + 0.5 * f3 * re)
        return beta * V / phi * slip
    if law == "syamlal_obrien":          # Syamlal & O'Brien 1988: beta = 3/4 eps phi rho |u| Cd(Re/Vr)/(Vr^2 d)
        phi = 1.0 - eps
        a = eps**4.14
        b = 0.8 * eps**1.28 if eps <= 0.85 else eps**2.65
        vr = 0.5 * (a - 0.06 * rep + math.sqrt((0.06 * rep) ** 2 + 0.12 * rep * (2 * b - a) + a**2))
        cd = (0.63 + 4.8 * math.sqrt(vr / rep)) ** 2
        beta = 0.75 * eps * phi * RHO * slip / (vr**2 * D) * cd
        return beta * V / phi * slip
    raise AssertionError(law)


SLIPS = [1e-5, 1e-3, 9e-3, 0.1, 1.0, 20.0]           # Re from ~1e-3 to ~2e3
EPSILONS = [0.45, 0.6, 0.79, 0.81, 0.9, 0.999]


@pytest.mark.parametrize("law", list(drag.DRAG_LAWS))
def test_law_matches_its_published_form(law):
    worst = 0.0
    for slip in SLIPS:
        for eps in EPSILONS:
            gamma = drag.drag_coefficient(drag.DRAG_LAWS[law], slip, eps, D, RHO, MU)
            expect = ref_force(law, slip, eps)
            worst = max(worst, abs(gamma * slip - expect) / expect)
    assert worst < 1e-12, f"{law}: worst relative difference {worst:.3e}"


def test_stokes_regime_limits():
    re_small = 1e-8
    for name in ("stokes", "clift", "schiller_naumann"):
        assert drag.DRAG_LAWS[name](re_small) == pytest.approx(1.0, abs=1e-5)
    # the dense laws reduce to Stokes for a dilute, creeping suspension
    assert drag.beetstra(re_small, 1.0) == pytest.approx(1.0, abs=1e-6)
    assert drag.wen_yu(re_small, 1.0) == pytest.approx(1.0, abs=1e-5)
    assert drag.gidaspow(re_small, 1.0) == pytest.approx(1.0, abs=1e-5)
    assert drag.koch_hill(re_small, 1.0) == pytest.approx(1.0, abs=1e-6)
    # Dallavalle's Cd (Di Felice, Rong, Syamlal-O'Brien) gives 4.8^2/24 = 0.96 at Re -> 0, not 1
    for name in ("dallavalle", "di_felice", "rong", "syamlal_obrien"):
        assert drag.DRAG_LAWS[name](re_small, 1.0) == pytest.approx(0.96, rel=1e-3), name
    # Coulson-Richardson is a fit, within 4 % of Stokes' Cd = 24/Re over 0.01 <= Re <= 0.5
    for re in np.geomspace(0.01, 0.5, 20):
        assert abs(drag.coulson_richardson(re, 1.0) - 1.0) < 0.04


def test_dilute_limit_of_voidage_laws():
    for re in [1e-3, 0.1, 1.0, 50.0]:
        assert drag.wen_yu(re, 1.0) == pytest.approx(drag.schiller_naumann(re, 1.0), rel=1e-14)
        assert drag.gidaspow(re, 1.0) == pytest.approx(drag.schiller_naumann(re, 1.0), rel=1e-14)
        dallavalle = (0.63 + 4.8 / math.sqrt(re)) ** 2 * re / 24.0
        assert drag.di_felice(re, 1.0) == pytest.approx(dallavalle, rel=1e-14)
        assert drag.syamlal_obrien(re, 1.0) == pytest.approx(dallavalle, rel=1e-14)
        assert drag.dallavalle(re, 0.5) == pytest.approx(dallavalle, rel=1e-14)
        # Rong's exponent at eps = 1 is 5.3 - 1.8 exp(..): only eps^-chi = 1 survives
        assert drag.rong(re, 1.0) == pytest.approx(dallavalle, rel=1e-14)
        # Beetstra at eps -> 1 keeps only its single-sphere inertial correction
        assert drag.beetstra(re, 1.0 - 1e-12) == pytest.approx(drag.beetstra(re, 1.0), rel=1e-5)


def test_beetstra_at_rest_is_exact():
    for eps in [0.5, 0.7, 0.95]:
        phi = 1 - eps
        assert drag.beetstra(0.0, eps) == 10 * phi / eps**2 + eps**2 * (1 + 1.5 * math.sqrt(phi))
        assert math.isfinite(drag.di_felice(0.0, eps)) and math.isfinite(drag.coulson_richardson(0.0, eps))


def test_dense_laws_in_creeping_flow_are_carman_kozeny():
    """At Re -> 0 Koch-Hill's dense branch is the Carman-Kozeny law (beta = 180 mu phi^2 /
    (eps d^2), F_hat = 10 phi/eps^2) exactly, Beetstra adds eps^2 (1 + 1.5 sqrt(phi)) to it
    (< 7 % at eps 0.4-0.6), and Ergun's 150 is 5/6 of Carman-Kozeny's 180."""
    for eps in (0.4, 0.5, 0.6):
        carman_kozeny = 10 * (1 - eps) / eps**2
        assert drag.koch_hill(0.0, eps) == pytest.approx(carman_kozeny, rel=1e-14)
        assert 1.0 < drag.beetstra(0.0, eps) / carman_kozeny < 1.07, eps
        assert drag.ergun(0.0, eps) / carman_kozeny == pytest.approx(150 / 180, rel=1e-14)


def test_koch_hill_at_rest_and_its_branch_jump():
    assert drag.koch_hill(0.0, 0.5) == 0.5 * 10 * 0.5 / 0.5**3
    below, above = drag.koch_hill(0.0, np.nextafter(0.6, 1)), drag.koch_hill(0.0, 0.6)
    assert 0.0 < below / above - 1 < 0.02 or 0.0 < above / below - 1 < 0.02


def test_jumps_are_where_the_laws_put_them():
    below, above = np.nextafter(0.5, 0), 0.5
    assert drag.clift(above, 1.0) / drag.clift(below, 1.0) == pytest.approx(1 + 0.15 * 0.5**0.687)
    assert drag.schiller_naumann(above, 1.0) == pytest.approx(drag.schiller_naumann(below, 1.0), rel=1e-12)
    assert drag.gidaspow(0.8, 0.8) == drag.wen_yu(0.8, 0.8)
    assert drag.gidaspow(0.8, np.nextafter(0.8, 0)) == drag.ergun(0.8, np.nextafter(0.8, 0))


@pytest.mark.parametrize("law", list(drag.DRAG_LAWS))
def test_force_grows_with_slip(law):
    """Monotone force(slip) makes every terminal velocity unique."""
    slips = np.geomspace(1e-7, 10.0, 400)
    for eps in [0.5, 0.8, 1.0]:
        f = [drag.drag_coefficient(drag.DRAG_LAWS[law], s, eps, D, RHO, MU) * s for s in slips]
        assert np.all(np.diff(f) > 0), (law, eps)


@pytest.mark.parametrize("law", list(drag.DRAG_LAWS))
def test_vectorised_path_equals_scalar(law):
    rng = np.random.default_rng(1)
    n = 257
    slip = 10.0 ** rng.uniform(-6, 1, n)
    eps = rng.uniform(0.45, 1.0, n)
    diam = rng.uniform(0.5e-4, 2e-4, n)
    fast = drag.drag_coefficients(drag.DRAG_LAWS[law], slip, eps, diam, RHO, MU)
    slow = np.array([drag.drag_coefficient(drag.DRAG_LAWS[law], s, e, d, RHO, MU) for s, e, d in zip(slip, eps, diam)])
    np.testing.assert_allclose(fast, slow, rtol=1e-14, atol=0)


def test_momentum_exchange_coefficient_is_gidaspows_beta():
    slip, eps = 0.01, 0.6
    gamma = drag.drag_coefficient(drag.DRAG_LAWS["ergun"], slip, eps, D, RHO, MU)
    beta = 150.0 * (1 - eps) ** 2 * MU / (eps * D**2) + 1.75 * (1 - eps) * RHO * slip / D
    assert drag.momentum_exchange_coefficient(gamma, eps, V) == pytest.approx(beta, rel=1e-13)


def test_unknown_law_lists_the_valid_ones():
    with pytest.raises(KeyError, match="valid laws: stokes, clift"):
        drag.drag_law("magic")
