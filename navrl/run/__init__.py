"""Runs: training, evaluation, rendering and the files they write."""
