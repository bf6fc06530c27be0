"""Numerical kernels: ray casts, distances, folds, counter-based randomness. NumPy only."""
