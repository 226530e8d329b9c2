"""The analytic references: eqs 18-20 of the seed, terminal velocities, Table 3."""

import math

import numpy as np
import pytest

from fesed.physics import settling
from fesed.materials import FLUIDS, PARTICLE_DENSITY as RHO_P, PARTICLE_DIAMETER as D
from fesed.physics.drag import DRAG_LAWS, drag_coefficient, drag_law

G = 9.81
V = math.pi * D**3 / 6


@pytest.mark.parametrize("fluid", list(FLUIDS))
def test_eq18_solves_the_stokes_ode(fluid):
    rho, mu = FLUIDS[fluid]
    tau = settling.relaxation_time(D, RHO_P, mu)
    t = np.linspace(0.0, 10 * tau, 2001)
    v = settling.stokes_settling_velocity(t, D, RHO_P, rho, mu)
    m, b = RHO_P * V, 3 * math.pi * mu * D
    dvdt = np.gradient(v, t, edge_order=2)
    residual = m * dvdt - ((RHO_P - rho) * V * G - b * v)
    assert v[0] == 0.0
    assert np.max(np.abs(residual)) < 1e-5 * (RHO_P - rho) * V * G   # O(dt^2) of the FD derivative
    vt = settling.stokes_terminal_velocity(D, RHO_P, rho, mu)
    assert settling.stokes_settling_velocity(1e3 * tau, D, RHO_P, rho, mu) == pytest.approx(vt, rel=1e-14)
    assert vt == pytest.approx((RHO_P - rho) * V * G / b, rel=1e-14)
    # the general ODE reference reproduces eq 18
    np.testing.assert_allclose(settling.settling_velocity_history("stokes", t[1:], D, RHO_P, rho, mu),
                               v[1:], rtol=1e-9)


def test_relaxation_times_of_table3():
    expect = {"air": 7.47e-2, "water": 1.56e-3, "water-glycerol": 1.56e-4}
    for name, tau in expect.items():
        assert settling.relaxation_time(D, RHO_P, FLUIDS[name][1]) == pytest.approx(tau, rel=5e-3)


@pytest.mark.parametrize("law", list(DRAG_LAWS))
@pytest.mark.parametrize("fluid", list(FLUIDS))
def test_terminal_velocity_balances_weight(law, fluid):
    rho, mu = FLUIDS[fluid]
    vt = settling.terminal_velocity(law, D, RHO_P, rho, mu)
    gamma = drag_coefficient(drag_law(law), vt, 1.0, D, rho, mu)
    assert gamma * vt == pytest.approx((RHO_P - rho) * V * G, rel=1e-12)
    if law == "ergun":
        return  # at eps = 1 Ergun keeps only its inertial term: no Stokes time scale to wait on
    # the ODE relaxes onto it
    tau = settling.relaxation_time(D, RHO_P, mu)
    v_late = settling.settling_velocity_history(law, np.array([40 * tau]), D, RHO_P, rho, mu)[0]
    assert v_late == pytest.approx(vt, rel=1e-8)


def test_stokes_terminal_velocity_is_closed_form():
    for rho, mu in FLUIDS.values():
        assert settling.terminal_velocity("stokes", D, RHO_P, rho, mu) == pytest.approx(
            (RHO_P - rho) * G * D**2 / (18 * mu), rel=1e-13)
    # without buoyancy (density 0) the full weight drives it
    assert settling.terminal_velocity("stokes", D, RHO_P, 0.0, 8.9e-4) == pytest.approx(
        RHO_P * G * D**2 / (18 * 8.9e-4), rel=1e-13)


def test_clift_balance_inside_its_jump_is_refused():
    # pick a viscosity whose Stokes terminal Re sits inside eq 12's jump at Re = 0.5
    rho = 1000.0
    mu = math.sqrt(rho * (RHO_P - rho) * G * D**3 / (18 * 0.52))   # Re_stokes = 0.52
    with pytest.raises(ValueError, match="jumps across the weight"):
        settling.terminal_velocity("clift", D, RHO_P, rho, mu)


def di_felice_force(v_slip, eps, rho, mu):
    """Di Felice's own form, written here independently: Cd rho pi d^2/8 (eps u)^2 eps^-xi."""
    re = rho * eps * v_slip * D / mu
    cd = (0.63 + 4.8 / math.sqrt(re)) ** 2
    xi = 3.7 - 0.65 * math.exp(-0.5 * (1.5 - math.log10(re)) ** 2)
    return cd * rho * math.pi * D**2 / 8 * (eps * v_slip) ** 2 * eps**-xi


@pytest.mark.parametrize("eps", [0.6, 0.7, 0.8, 0.9, 0.95])
@pytest.mark.parametrize("fluid", list(FLUIDS))
def test_eq20_is_the_block_force_balance(eps, fluid):
    rho, mu = FLUIDS[fluid]
    v = settling.block_terminal_velocity(eps, D, RHO_P, rho, mu)
    # direct force balance on one particle of the block in a closed column:
    v_fluid = -(1 - eps) / eps * v                      # zero net volume flux
    rho_mix = eps * rho + (1 - eps) * RHO_P             # hydrostatic pressure of the suspension
    forces = -RHO_P * V * G + rho_mix * V * G + di_felice_force(v - v_fluid, eps, rho, mu)
    assert abs(forces) < 1e-11 * RHO_P * V * G
    # and seed eq 20 itself, with 0.63^2 and 4/3, vanishes at the same Re
    re = rho * v * D / mu
    lhs_scale = 23.04 * re
    assert abs(settling.eq20_residual(re, eps, D, RHO_P, rho, mu)) < 1e-11 * lhs_scale
    # the seed's printed rounding (0.392, 1.333) moves the root by less than 0.05 %
    from scipy.optimize import brentq
    re_printed = brentq(settling.eq20_residual, re * 0.5, re * 1.5,
                        args=(eps, D, RHO_P, rho, mu, G, (0.392, 6.048, 23.04, 1.333)), rtol=1e-14)
    assert re_printed == pytest.approx(re, rel=5e-4)


def test_table3_ranges():
    """Seed Table 3: terminal velocities and Re for eps = 0.6-1 (2 significant figures).

    They are reproduced with the pure-fluid buoyancy (the eps^xi form); the seed's eq 20
    (eps^(1+xi)) gives smaller speeds in dense blocks. Table 3 prints 0.0102 m/s for air,
    which is 0.102 m/s (its own Re range, 0.65, confirms it).
    """
    table = {  # fluid: (v at eps 0.6, v at eps 1, Re at eps 0.6, Re at eps 1), as printed
        "air": (0.102, 0.50, "0.65", "3.19"),
        "water": (1.3e-3, 7.6e-3, "0.15", "0.85"),
        "water-glycerol": (1.3e-4, 8.4e-4, "0.002", "0.011"),
    }

    def as_printed(x, text):  # within rounding of the last printed digit
        unit = 10.0 ** -len(text.split(".")[1])
        return abs(x - float(text)) <= 0.51 * unit

    for name, (v06, v1, re06, re1) in table.items():
        rho, mu = FLUIDS[name]
        lo = settling.block_terminal_velocity(0.6, D, RHO_P, rho, mu, buoyancy="fluid")
        hi = settling.block_terminal_velocity(1 - 1e-12, D, RHO_P, rho, mu, buoyancy="fluid")
        def sig2(x):
            return float(f"{x:.2g}")

        assert (sig2(lo), sig2(hi)) == (sig2(v06), sig2(v1)), name
        re_lo, re_hi = (settling.reynolds_number(v, D, rho, mu) for v in (lo, hi))
        assert as_printed(re_lo, re06) and as_printed(re_hi, re1), (name, re_lo, re_hi)
        # the single-sphere Di Felice terminal velocity is the eps -> 1 limit of the block
        assert hi == pytest.approx(settling.terminal_velocity("di_felice", D, RHO_P, rho, mu), rel=1e-9)
    # with eq 20's mixture buoyancy, water at eps = 0.6 settles at 0.81 mm/s instead
    assert settling.block_terminal_velocity(0.6, D, RHO_P, 1000.0, 8.9e-4) == pytest.approx(8.13e-4, rel=1e-3)


def test_dimensionless_numbers():
    rho, mu = FLUIDS["water"]
    assert settling.archimedes_number(D, RHO_P, rho, mu) == pytest.approx(D**3 * rho * 1500 * G / mu**2, rel=1e-15)
    assert settling.archimedes_number(D, RHO_P, rho, mu) == pytest.approx(18.58, rel=1e-3)
    assert settling.reynolds_number(-0.01, D, rho, mu) == pytest.approx(1000 * 0.01 * 1e-4 / 8.9e-4)
