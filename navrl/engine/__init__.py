"""The simulator: B worlds stepped at once, sensing, the paper's state, classes and reward."""
