"""Contact mechanics against textbook results: impacts, rolling, energy and momentum."""

import math

import numpy as np
import pytest

from fesed.dem.contact_laws import ContactParameters
from fesed.effects import GravityParams
from fesed.physics.body_forces import Gravity

from tests.dem.helpers import CONTACT, D, MASS, RHO, crossing_time, make_sim


def analytic_contact_time(params, meff):
    zeta = params.damping_ratio
    return math.pi / (math.sqrt(params.stiffness / meff) * math.sqrt(1 - zeta**2))


def test_damping_gives_the_restitution_exactly():
    for e in [0.1, 0.5, 0.9, 0.99]:
        p = ContactParameters(100.0, e, 0.0)
        zeta = p.damping_ratio
        assert math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)) == pytest.approx(e, rel=1e-14)
    assert ContactParameters(100.0, 1.0, 0.0).damping_ratio == 0.0


@pytest.mark.parametrize("restitution", [0.5, 0.9])
def test_binary_normal_impact(comm, restitution):
    params = ContactParameters(100.0, restitution, 0.5)
    box = (1e-3, 1e-3, 1e-3)
    sim = make_sim(comm, box, (True, True, True), contact=params)   # dt = t_c/50
    v0 = 0.1
    sim.add_particles([[0.45e-3 - 0.02e-4, 0.5e-3, 0.5e-3], [0.55e-3 + 0.02e-4, 0.5e-3, 0.5e-3]], D, RHO,
                      velocities=[[v0, 0, 0], [-v0, 0, 0]])
    t, gap, vrel = [0.0], [], []
    g = sim.gather()
    gap.append(g["x"][1, 0] - g["x"][0, 0] - D)
    for _ in range(200):
        sim.step()
        g = sim.gather()
        t.append(sim.time)
        gap.append(g["x"][1, 0] - g["x"][0, 0] - D)
        vrel.append(g["v"][1, 0] - g["v"][0, 0])
    t, gap = np.array(t), np.array(gap)
    t_in = crossing_time(t, gap)
    after = np.flatnonzero((t > t_in) & (gap < 0))
    k_out = after[-1]
    t_out = t[k_out] - gap[k_out] * (t[k_out + 1] - t[k_out]) / (gap[k_out + 1] - gap[k_out])
    tc = analytic_contact_time(params, MASS / 2)
    e = vrel[-1] / (2 * v0)
    assert e == pytest.approx(restitution, rel=5e-3)
    assert t_out - t_in == pytest.approx(tc, rel=1e-2)
    # Newton's third law: the pair's momentum is unchanged
    assert abs(g["v"][0, 0] + g["v"][1, 0]) < 1e-12 * v0


def test_wall_impact(comm):
    box = (1e-3, 1e-3, 1e-3)
    sim = make_sim(comm, box, (True, True, False))
    v0 = 0.1
    sim.add_particles([[0.5e-3, 0.5e-3, 0.5 * D + 2e-6]], D, RHO, velocities=[[0, 0, -v0]])
    t, gap, vz = [0.0], [2e-6], []
    for _ in range(200):
        sim.step()
        g = sim.gather()
        t.append(sim.time)
        gap.append(g["x"][0, 2] - 0.5 * D)
        vz.append(g["v"][0, 2])
    t, gap = np.array(t), np.array(gap)
    t_in = crossing_time(t, gap)
    k = np.flatnonzero(gap < 0)[-1]
    t_out = t[k] - gap[k] * (t[k + 1] - t[k]) / (gap[k + 1] - gap[k])
    assert vz[-1] / v0 == pytest.approx(CONTACT.restitution, rel=5e-3)
    assert t_out - t_in == pytest.approx(analytic_contact_time(CONTACT, MASS), rel=1e-2)


def test_sliding_sphere_rolls_at_five_sevenths(comm):
    """Coulomb friction brakes the slide and spins the sphere until v = R w = 5/7 v0."""
    g = 9.81
    box = (2e-3, 2e-3, 1e-3)
    sim = make_sim(comm, box, (True, True, False), body_forces=[Gravity(GravityParams(g=g), None)])
    v0 = 0.01
    rest = MASS * g / CONTACT.stiffness                  # static overlap
    sim.add_particles([[1e-3, 1e-3, 0.5 * D - rest]], D, RHO, velocities=[[v0, 0, 0]])
    t_slide = 2 * v0 / (7 * CONTACT.friction * g)        # sliding time of the textbook problem
    n = int(1.5 * t_slide / sim.config.dt)
    sim.step(n)
    vs, ws = [], []
    for _ in range(200):
        sim.step(5)
        p = sim.gather()
        vs.append(p["v"][0, 0])
        ws.append(p["w"][0, 1])
    v_end = np.mean(vs)
    assert v_end == pytest.approx(5 / 7 * v0, rel=1e-2)
    assert np.mean(ws) * 0.5 * D == pytest.approx(v_end, rel=1e-2)   # rolling without slip


def random_gas(comm, n, box, seed, contact, speed=0.05):
    rng = np.random.default_rng(seed)
    side = int(round(n ** (1 / 3)))
    a = box[0] / side
    grid = (np.stack(np.meshgrid(*[np.arange(side)] * 3, indexing="ij"), -1).reshape(-1, 3) + 0.5) * a
    pos = grid + rng.uniform(-0.1, 0.1, grid.shape) * (a - D)
    vel = rng.normal(0.0, speed, grid.shape)
    vel -= vel.mean(axis=0)
    sim = make_sim(comm, box, (True, True, True), contact=contact)
    sim.add_particles(pos, D, RHO, velocities=vel)
    return sim


def overlap_energy(sim, box):
    """Brute force: sum over all pairs (minimum image) of kn delta^2 / 2."""
    p = sim.gather()
    x = p["x"]
    L = np.asarray(box)
    dx = x[:, None, :] - x[None, :, :]
    dx -= L * np.round(dx / L)
    r = np.sqrt((dx**2).sum(-1))
    iu = np.triu_indices(len(x), 1)
    delta = np.clip(D - r[iu], 0.0, None)
    return 0.5 * sim.config.contact.stiffness * np.sum(delta**2)


def test_elastic_frictionless_gas_conserves_energy(comm):
    contact = ContactParameters(100.0, 1.0, 0.0)
    box = (1.2e-3, 1.2e-3, 1.2e-3)
    sim = random_gas(comm, 216, box, 7, contact, speed=0.05)
    e0 = sim.kinetic_energy() + overlap_energy(sim, box)
    worst = 0.0
    for _ in range(20):
        sim.step(500)                                    # 10^4 steps in all
        e = sim.kinetic_energy() + overlap_energy(sim, box)
        worst = max(worst, abs(e - e0) / e0)
    assert sim.counters["steps"] == 10_000
    assert worst < 1e-3


def test_periodic_box_conserves_momentum(comm):
    box = (1.2e-3, 1.2e-3, 1.2e-3)
    sim = random_gas(comm, 216, box, 3, CONTACT, speed=0.1)
    p0 = sim.momentum()
    scale = MASS * 0.1 * 216
    for _ in range(10):
        sim.step(200)
        assert np.max(np.abs(sim.momentum() - p0)) < 1e-12 * scale
    assert sim.count() == 216


def test_rolling_resistance_decelerates_at_five_sevenths_mu_r_g(comm):
    """A sphere rolling on the wall under the constant rolling torque: dv/dt = -(5/7) mu_r g."""
    g, mu_r = 9.81, 0.05
    params = ContactParameters(100.0, 0.9, 0.5, rolling_friction=mu_r)
    box = (2e-3, 2e-3, 1e-3)
    sim = make_sim(comm, box, (True, True, False), contact=params,
                   body_forces=[Gravity(GravityParams(g=g), None)])
    v0 = 2e-3
    rest = MASS * g / params.stiffness
    r = 0.5 * D - rest                                   # lever arm to the contact point
    sim.add_particles([[1e-3, 1e-3, 0.5 * D - rest]], D, RHO, velocities=[[v0, 0, 0]])
    sim.state.w[0, 1] = v0 / r if sim.state.n_real else 0.0   # already rolling
    sim.step(2000)
    t1, v1 = sim.time, sim.gather()["v"][0, 0]
    sim.step(10000)
    t2, v2 = sim.time, sim.gather()["v"][0, 0]
    decel = (v1 - v2) / (t2 - t1)
    assert decel == pytest.approx(5 / 7 * mu_r * g, rel=2e-2)
    # and it comes to rest instead of chattering
    sim.step(int(1.2 * v2 / decel / sim.config.dt))
    p = sim.gather()
    assert abs(p["v"][0, 0]) < 1e-3 * v0 and abs(p["w"][0, 1]) * r < 1e-3 * v0
