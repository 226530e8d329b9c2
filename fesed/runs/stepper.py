"""The interface between a method and the one time loop (fesed/runs/driver.py).

A stepper is set up from a case, advances its scene by whole steps of :attr:`Stepper.dt`,
and says what it records and checkpoints; the driver decides when. Steppers:
fesed/runs/one_way.py (the DEM alone), dem_cfd.py (DEM + VANS FEM), sph_dem.py (DEM + SPH).
"""


class Stepper:
    """What a method gives the driver (the attributes and methods it reads, with defaults)."""

    #: summary.json's ``diagnostics.method``
    method = ""
    #: the step the driver counts [s]; :attr:`sample_interval`: the default between samples [s]
    dt = sample_interval = None
    #: True: the driver advances one step at a time (coupled: a fluid step each); False: to the
    #: next sample (the DEM alone, whose steps are cheap)
    one_at_a_time = True
    #: extra ``timeseries.csv`` columns (:meth:`row` gives their values)
    columns = ()
    #: print the seed's reported error beside the run's (coupled scenes)
    compares_to_seed = False
    #: seconds spent setting up before the loop
    setup_s = 0.0

    def describe(self, n_steps):
        """The line the run opens with on rank 0."""
        raise NotImplementedError

    def advance(self, n, sample):
        """``n`` steps; ``sample``: the last one is sampled (check balances, residuals)."""
        raise NotImplementedError

    def row(self):
        """Values of :attr:`columns` now (collective)."""
        return ()

    def open_output(self, folder, kept_rows, kept_time):
        """Open field output beside the recorder's (``kept_*``: a restart's rows and time)."""

    def write_output(self):
        """Write the fields at a sample (collective)."""

    def close_output(self):
        """Close what :meth:`open_output` opened."""

    def progress_note(self):
        return ""

    def checkpoint_state(self):
        raise NotImplementedError

    def restore_state(self, parts):
        raise NotImplementedError

    def floored(self):
        """(most places whose porosity was raised to the floor, what a place is) or None."""
        return None

    def diagnostics(self, n_steps, loop_s):
        """The method's part of summary.json's diagnostics."""
        return {}

    def report(self, log=print):
        """The scene's own verdict at the end of the run (rank 0 logs), for summary.json."""
        return {}

    def plateau_window(self):
        """Seconds the terminal velocity averages over at least (a swing's period) or None."""
        return None

    def close(self):
        """Free what the stepper holds (PETSc objects)."""
