"""Accuracy against cost for both methods: error, wall time, core-seconds and peak
memory over resolution, kernel-width and time-step-ratio ladders; CSV, markdown, plot.

    mpirun -n 2 .venv/bin/python scripts/study_accuracy_cost.py [--quick] [--out results/study] [--docs docs/study]

The same as ``python -m fesed study accuracy-cost``; a killed sweep resumes where it stopped.
"""

import sys

from fesed.cli import main

if __name__ == "__main__":
    sys.exit(main(["study", "accuracy-cost", *sys.argv[1:]]))
