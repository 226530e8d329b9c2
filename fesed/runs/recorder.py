"""What a run records: v(t) of the particles against the analytic reference into
``timeseries.csv``, the particle XDMF, and the terminal velocity on the plateau at the end."""

import math

import numpy as np

from fesed.output.xdmf import ParticleXDMF

#: Terminal velocity "on the plateau": the relative spread over the last tenth of the run.
PLATEAU_TOLERANCE = 1e-3
#: The plateau: the last tenth of the simulated time.
PLATEAU_FRACTION = 0.1


def plateau_mean(t, v, window=None):
    """(mean, relative spread (max - min) / |mean|, span [s]) of the samples ``v`` at times ``t``
    over the plateau: the last PLATEAU_FRACTION of the run, or the last ``window`` seconds if
    that is longer (at most the whole run)."""
    span, start = PLATEAU_FRACTION * t[-1], (1.0 - PLATEAU_FRACTION) * t[-1]
    if window and window > span:
        span = min(window, t[-1])
        start = t[-1] - span
    tail = v[t >= start]
    mean = float(np.mean(tail))
    return mean, float((tail.max() - tail.min()) / abs(mean)) if mean else math.inf, span


def sample_steps(n_steps, every):
    """The steps at which a run records: 0, every, 2 every, ..., and the last."""
    return sorted(set(range(0, n_steps + 1, every)) | {n_steps})


class SettlingRecorder:
    """v(t) of the particles into ``timeseries.csv`` (with eq 18 / the law's history for a
    single particle), the particle XDMF, and the terminal velocity at the end."""

    def __init__(self, case, folder, rank, sample_times, extra_columns=(), resume=None):
        """``resume``: :meth:`checkpoint_state` of a checkpointed run (a restart): its rows
        and output times are kept and the recorder continues after them."""
        from fesed.verification.references import settling_history, settling_reference

        self.case, self.rank = case, rank
        single = case.particles.arrangement.type == "single"
        self.ref = settling_reference(case)
        self.t = [] if resume is None else [float(t) for t in resume["t"]]
        self.v = [] if resume is None else [float(v) for v in resume["v"]]
        done = len(self.t) if resume is not None else None
        self.history = None
        if self.ref is not None and single and not self.ref.get("upflow"):
            times = np.asarray(sample_times, dtype=float)
            values = -settling_history(case, times) if times[-1] > 0 else np.zeros(len(times))
            self.history = iter(values[done or 0:])
        columns = ["t [s]", "v_mean_z [m/s]", "kinetic_energy [J]"]
        if self.history is not None:
            columns += ["v_reference_z [m/s]", "relative_error [-]"]
        self.extra = tuple(extra_columns)
        self.series = folder.timeseries("timeseries.csv", columns + list(self.extra), keep_rows=done)
        self.xdmf = ParticleXDMF(folder.path, rank, keep_steps=done) if case.output.xdmf else None

    def checkpoint_state(self):
        """The samples so far (exact, for the terminal velocity after a restart)."""
        return {"t": np.asarray(self.t, float), "v": np.asarray(self.v, float)}

    def sample(self, sim, extra=()):
        g = sim.gather(("pid", "x", "v", "radius", "f", "gamma", "u_fluid"))
        ke = sim.kinetic_energy()
        vz = float(np.mean(g["v"][:, 2])) if len(g["v"]) else 0.0
        row = [sim.time, vz, ke]
        if self.history is not None:
            v_ref = float(next(self.history))
            row += [v_ref, abs(vz - v_ref) / abs(v_ref) if v_ref else 0.0]
        self.series.append(*row, *extra)
        self.t.append(sim.time)
        self.v.append(vz)
        if self.xdmf is not None:
            self.xdmf.write(sim.time, g["x"], {"velocity": g["v"], "diameter": 2 * g["radius"], "id": g["pid"],
                                               "force": g["f"] + g["gamma"][:, None] * (g["u_fluid"] - g["v"])})

    def close(self):
        self.series.close()
        if self.xdmf is not None:
            self.xdmf.close()

    def terminal(self, log=print, window=None):
        """Diagnostics of the settling velocity: the mean over the plateau (the last tenth of the
        run, or the last ``window`` seconds if longer: a method whose velocity swings with a
        known period averages over a whole one), its spread, and the error against the reference."""
        if self.ref is None or not self.v:
            return {}
        t = np.asarray(self.t)
        v = -np.asarray(self.v)
        v_end, spread, span = plateau_mean(t, v, window)
        plateau = spread < PLATEAU_TOLERANCE
        vt = self.ref["terminal_velocity"]
        up = self.ref.get("upflow", 0.0)          # in upflow the error is the slip's, v + U against v_t
        error = abs(v_end - vt) / (vt + up)
        out = {"terminal_velocity": v_end, "terminal_velocity_reference": vt,
               "terminal_velocity_error": error, "plateau_spread": spread,
               "on_plateau": bool(plateau), "final_velocity": float(v[-1]), "plateau_window": span,
               "reference": self.ref}
        if self.rank == 0:
            word = "terminal velocity" if plateau else "final velocity (not yet on the plateau)"
            share = 100.0 * span / t[-1] if t[-1] > 0 else 100.0
            log(f"{word}: {v_end:.6e} m/s (mean of the last {share:.0f} % of the run, spread "
                f"{100 * spread:.2g} %); analytic ({self.ref['kind']}, '{self.ref['drag_law']}'): "
                f"{vt:.6e} m/s; error {100 * error:.3g} %" + (f" of the slip v + U = {v_end + up:.6e} m/s" if up else ""))
        return out
