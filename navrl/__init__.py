"""navrl: neural-network Q-learning for robot navigation on a vectorised NumPy simulator."""

__version__ = "0.1.0"
