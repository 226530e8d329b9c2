"""Drag-only settling: the exact exponential, stability beyond the relaxation time, rigid blocks."""

import math

import numpy as np
import pytest

from fesed.physics import settling
from fesed.config import parse_case, parse_overrides
from fesed.effects import build_effects
from fesed.dem.simulation import DEMConfig, DEMSimulation

from tests.config.test_validation import BASE


def settling_sim(comm, dt, sets=()):
    case = parse_case(BASE, "case.toml", parse_overrides(["domain.periodic=[true, true, true]", *sets]))
    eff = build_effects(case)
    cfg = DEMConfig(box=case.domain.size, periodic=case.domain.periodic, dt=dt)
    sim = DEMSimulation(comm, cfg, body_forces=[eff["gravity"], eff["buoyancy"]], drag=eff["drag"])
    return case, sim


@pytest.mark.parametrize("ratio", [0.1, 1.0, 10.0])
def test_drag_only_settling_is_exact_step_by_step(comm, ratio):
    """With constant weight and Stokes drag each step is the exact solution (eq 18)."""
    tau = settling.relaxation_time(1e-4, 2500.0, 8.9e-4)
    case, sim = settling_sim(comm, ratio * tau)
    sim.add_particles([[2e-3, 2e-3, 3e-3]], 1e-4, 2500.0)
    worst = 0.0
    for _ in range(60):
        sim.step()
        v = -sim.gather()["v"][0, 2]
        exact = settling.stokes_settling_velocity(sim.time, 1e-4, 2500.0, 1000.0, 8.9e-4)
        worst = max(worst, abs(v - exact) / exact)
    assert worst < 1e-12
    vt = settling.stokes_terminal_velocity(1e-4, 2500.0, 1000.0, 8.9e-4)
    if ratio == 10.0:                                    # stable and on the plateau, no overshoot
        assert abs(v - vt) < 1e-12 * vt


def test_nonlinear_drag_converges_to_its_terminal_velocity_at_large_steps(comm):
    tau = settling.relaxation_time(1e-4, 2500.0, 8.9e-4)
    case, sim = settling_sim(comm, 10 * tau, ["effects.drag.law='schiller_naumann'"])
    sim.add_particles([[2e-3, 2e-3, 3e-3]], 1e-4, 2500.0)
    vt = settling.terminal_velocity("schiller_naumann", 1e-4, 2500.0, 1000.0, 8.9e-4)
    history = []
    for _ in range(40):
        sim.step()
        history.append(-sim.gather()["v"][0, 2])
    history = np.array(history)
    # bounded: gamma lags one step behind v, so the first steps overshoot by 0.1 %, then settle
    assert np.all(np.isfinite(history)) and history.max() < 1.002 * vt
    assert history[-1] == pytest.approx(vt, rel=1e-10)


def test_rigid_block_moves_as_one(comm):
    """Members share the block-average force: equal velocities, block mean = free mean."""
    tau = settling.relaxation_time(1e-4, 2500.0, 8.9e-4)
    case, sim = settling_sim(comm, 0.1 * tau)
    rng = np.random.default_rng(0)
    pos = rng.uniform(0.5e-3, 3.5e-3, (40, 3))
    diam = rng.uniform(0.8e-4, 1.2e-4, 40)
    vel = rng.normal(0, 1e-3, (40, 3))
    vel[:] = vel.mean(axis=0)
    sim.add_particles(pos, diam, 2500.0, velocities=vel, blocks=np.zeros(40, np.int32))
    sim.step(20)
    v = sim.gather()["v"]
    assert np.max(np.abs(v - v[0])) < 1e-14 * np.abs(v).max()
    # the block obeys M dv/dt = sum(F) - sum(gamma) v: with identical particles in Stokes drag
    # its settling speed follows eq 18 for the mass-weighted particle
    mass = 2500.0 * math.pi / 6 * diam**3
    gamma = 3 * math.pi * 8.9e-4 * diam
    weight = (2500.0 - 1000.0) * math.pi / 6 * diam**3 * 9.81
    v_inf = weight.sum() / gamma.sum()
    rate = gamma.sum() / mass.sum()
    assert v[0, 2] == pytest.approx(-v_inf + (vel[0, 2] + v_inf) * math.exp(-rate * sim.time), rel=1e-10)
