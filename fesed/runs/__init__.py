"""Running a scene: the one time loop (driver.py), the methods' steppers (one_way.py,
dem_cfd.py, sph_dem.py, on the interface of stepper.py), what a run records (recorder.py),
and the case-level entry point (case.py)."""
