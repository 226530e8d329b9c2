"""Accuracy-against-cost studies: sweeps of resolution, kernel width and time-step
ratio for both methods, recorded point by point so a sweep can resume, reported as CSV,
markdown and log-log plots with the Pareto front."""
