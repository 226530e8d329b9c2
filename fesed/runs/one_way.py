"""A scene whose fluid is not solved (one-way): the DEM alone, in a fluid at rest or, when the
case names a flow (``domain.flow_velocity``, ``flow_ramp``, ``flow_schedule``), in the
undisturbed uniform upflow u = (0, 0, U(t)) (U held over each sample interval).

Gravity, buoyancy of the fluid's hydrostatic pressure (a uniform flow adds no gradient in a
column without side walls), drag against the fluid and contacts, each only when the case
names it. The DEM step is ``numerics.dt_dem``, else ``numerics.dt / numerics.dem_substeps``
with ``dt`` defaulting to tau_p/10 (seed section 3), and never above t_c /
steps_per_collision when contacts are on (fesed/dem/time_step.py).
"""

import time

from fesed.dem.scene import build_dem
from fesed.dem.time_step import time_steps
from fesed.runs.stepper import Stepper


class OneWay(Stepper):
    """The DEM of a one-way scene; a driver step is one DEM step."""

    method = "dem (one-way: fluid at rest, not solved)"
    one_at_a_time = False

    def __init__(self, case, comm, effects):
        t0 = time.perf_counter()
        self.dt_fluid, self.dt = time_steps(case, effects.get("contacts"))
        self.sample_interval = self.dt_fluid or self.dt
        self.domain = case.domain
        self.flow = case.domain.has_flow
        if not self.flow:
            self.sim = build_dem(case, comm, effects, self.dt)
        else:
            from fesed.dem.arrangements import initial_particles
            from fesed.dem.sampled_fluid import SampledFluid

            self.method = "dem (one-way: uniform upflow, not solved)"
            particles = initial_particles(case)
            self.sim = build_dem(case, comm, effects, self.dt, fluid=SampledFluid(False),
                                 particles=particles, setup=False)
            self._set_flow()
            self.sim.setup()
        self.count = self.sim.count()              # collective: on every rank, before the rank-0 log
        self.setup_s = time.perf_counter() - t0

    def _set_flow(self):
        from fesed.physics.inflow import superficial_velocity

        s = self.sim.state
        s.fluid_u[: s.n_real, 2] = superficial_velocity(self.domain, self.sim.time)

    def describe(self, n_steps):
        fluid = "uniform upflow U(t), not solved" if self.flow else "quiescent fluid, not solved"
        return f"DEM: {self.count} particle(s), dt_dem = {self.dt:.4e} s, {n_steps} steps, one-way ({fluid})"

    def advance(self, n, sample):
        if self.flow:
            self._set_flow()
        self.sim.step(n)

    def checkpoint_state(self):
        return {"dem": self.sim.checkpoint_state()}

    def restore_state(self, parts):
        self.sim.restore_state(parts["dem"])

    def diagnostics(self, n_steps, loop_s):
        steps = self.sim.counters["steps"]
        return {"particles": self.count, "dt_dem": self.dt, "dt_fluid": self.dt_fluid, "steps": steps,
                "neighbour_rebuilds": self.sim.counters["rebuilds"], "dem_wall_time": loop_s,
                "particle_steps_per_second": self.count * steps / loop_s if loop_s > 0 else None}
