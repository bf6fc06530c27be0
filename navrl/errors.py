"""Errors navrl reports to the user: one line naming the file, the key and what is allowed."""

from __future__ import annotations


class NavrlError(Exception):
    """Base class for every error the CLI turns into one line and exit code 2."""


class WorldError(NavrlError):
    """A world file (or a --set override) that cannot be used.

    Rendered as ``<file>: <dotted.key>: <message>``; ``key`` may be empty for whole-file faults.
    """

    def __init__(self, file: str, key: str, message: str):
        self.file = str(file)
        self.key = key
        self.message = message
        where = f"{self.file}: {key}: " if key else f"{self.file}: "
        super().__init__(where + message)


class WeightsError(NavrlError):
    """A weights or checkpoint file that cannot be loaded, or does not fit the world."""

    def __init__(self, file: str, message: str):
        self.file = str(file)
        self.message = message
        super().__init__(f"{self.file}: {message}")


class RunDirError(NavrlError):
    """An output folder that would be overwritten, or cannot be written."""


class TrainingDiverged(NavrlError):
    """NaN or infinity appeared in the network or its targets."""
