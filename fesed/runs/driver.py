"""The time loop every method runs: steps, samples, checkpoints, restart, progress, report.

A method is a *stepper* (fesed/runs/stepper.py): it is set up from a case, advances its
scene by whole steps, and says what it records. This module alone decides when:

- the run has ``ceil(t_end / dt)`` steps (``max_steps`` caps them); it samples at steps
  0, k, 2k, ... and the last, k = ``output.sample_interval / dt`` (default: the stepper's);
- a checkpoint is written after every advance that crossed a multiple of
  ``output.checkpoint_interval / dt`` steps, except at the end (fesed/output/checkpoint.py);
  a restart resumes from the last one, with the recorder's rows and every stepper's state;
- progress lines go to rank 0 at most every ``output.progress_interval`` seconds;
- at the end: the porosity-floor warning, the terminal velocity against its reference
  (fesed/runs/recorder.py) and, for a coupled scene, the seed's reported error beside it;
- a :class:`fesed.errors.RunError` (raised on every rank) names the step it stopped at, and
  the time series and XDMF written so far are closed, readable.
"""

import math
import time

import numpy as np

from fesed.errors import RunError
from fesed.output.checkpoint import Checkpoints, interval_steps
from fesed.output.results import Progress, write_particles
from fesed.runs.recorder import SettlingRecorder, sample_steps
from fesed.verification.references import report_seed_error


def step_count(t_end, dt, max_steps=None):
    """Steps of ``dt`` [s] that reach ``t_end`` [s], at most ``max_steps``."""
    n = int(math.ceil(t_end / dt - 1e-9))
    return n if max_steps is None else min(n, max_steps)


def drive(stepper, case, comm, folder, max_steps=None, log=print, restart=False, start=None):
    """Run ``stepper`` through the case's time; returns the diagnostics for summary.json.
    ``start``: ``time.perf_counter()`` when the stepper's set-up began (for ``wall_time``)."""
    start = time.perf_counter() if start is None else start
    rank, dt = comm.Get_rank(), stepper.dt
    n_steps = step_count(case.numerics.t_end, dt, max_steps)
    sample_every = max(1, int(round((case.output.sample_interval or stepper.sample_interval) / dt)))
    if rank == 0:
        log(stepper.describe(n_steps))
    marks = sample_steps(n_steps, sample_every)
    at_mark = set(marks)
    checkpoints, every = Checkpoints(folder.path, comm, case, fresh=not restart), interval_steps(case, dt)
    done, resume, restarted = 0, None, None
    if restart:
        meta, parts = checkpoints.resume(log)
        stepper.restore_state(parts)
        done = restarted = meta["step"]
        resume = parts["recorder"]
    recorder = SettlingRecorder(case, folder, rank, np.array(marks, dtype=float) * dt,
                                extra_columns=stepper.columns, resume=resume)
    kept = None if resume is None else len(resume["t"])
    stepper.open_output(folder, kept, meta["time"] if restart else None)
    progress = Progress(case.numerics.t_end, case.output.progress_interval, rank)

    def record():
        recorder.sample(stepper.sim, stepper.row())
        stepper.write_output()

    loop_start = time.perf_counter()
    try:
        if not restart:
            record()
        pending = iter([m for m in marks if m > done])
        target = next(pending, None)
        while done < n_steps:
            n = 1 if stepper.one_at_a_time else target - done
            try:
                stepper.advance(n, sample=(done + n) in at_mark)
            except RunError as err:
                raise type(err)(f"step {done + 1} of {n_steps}: {err}") from None
            done += n
            if done == target:
                record()
                target = next(pending, None)
            if every and done // every > (done - n) // every and done < n_steps:
                parts = stepper.checkpoint_state()
                parts["recorder"] = recorder.checkpoint_state()
                checkpoints.save(done, stepper.sim.time, parts)
            progress.update(stepper.sim.time, done, stepper.progress_note())
    finally:                                # what was written stays readable, also on an error
        recorder.close()
        stepper.close_output()
    loop_s = time.perf_counter() - loop_start
    write_particles(folder, stepper.sim)
    floored = stepper.floored()
    if floored and floored[0] and rank == 0:
        log(f"WARNING: the porosity fell below two_way.porosity_floor = {case.effect('two_way').porosity_floor:g} "
            f"at up to {floored[0]} {floored[1]}; it was raised to the floor there (solid volume not conserved)")
    diag = {"simulated": True, "method": stepper.method, **stepper.diagnostics(n_steps, loop_s),
            "checkpoints_written": checkpoints.written, "restarted_from_step": restarted,
            "setup_s": stepper.setup_s, "wall_time": time.perf_counter() - start}
    diag.update(recorder.terminal(log, window=stepper.plateau_window()))
    diag.update(stepper.report(log))
    if stepper.compares_to_seed:
        report_seed_error(case, diag, rank, log)
    stepper.close()
    return diag
