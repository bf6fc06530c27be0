"""Errors navrl reports to the user: one line naming the file, the key and what is allowed."""

from __future__ import annotations

import errno

SHOWN_PATH = 300  # a longer path is cut in messages (a 4,096-character --out stays readable)


def one_line(text: str, limit: int | None = None) -> str:
    """``text`` safe to print as part of one line: control and other non-printable characters
    (newlines, tabs, U+2028 ...) escaped, and cut to ``limit`` characters."""
    if not text.isprintable():
        text = "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)
    if limit is not None and len(text) > limit:
        text = text[: limit - 3] + "..."
    return text


class NavrlError(Exception):
    """Base class for every error the CLI turns into one line and an exit code: 2 for bad
    input (the default), 1 for a failure of the machine (``HostError``)."""

    exit_code = 2


class HostError(NavrlError):
    """A failure of the machine, not of the input: a full disk or standard output, a runtime
    that does not start. One line, exit code 1; the same command may work once it is fixed."""

    exit_code = 1


class WorldError(NavrlError):
    """A world file (or a --set override) that cannot be used.

    Rendered as ``<file>: <dotted.key>: <message>``; ``key`` may be empty for whole-file faults.
    """

    def __init__(self, file: str, key: str, message: str):
        self.file = str(file)
        self.key = key
        self.message = message
        # keys and messages may quote the user's text (a key with a newline, a 1 MB name)
        where = f"{one_line(self.file, SHOWN_PATH)}: {one_line(key, 100)}: " if key else \
            f"{one_line(self.file, SHOWN_PATH)}: "
        super().__init__(where + one_line(message, 1000))


class WeightsError(NavrlError):
    """A weights or checkpoint file that cannot be loaded, or does not fit the world."""

    def __init__(self, file: str, message: str):
        self.file = str(file)
        self.message = message
        super().__init__(f"{one_line(self.file, SHOWN_PATH)}: {one_line(message, 1000)}")


class RunDirError(NavrlError):
    """An output folder that would be overwritten, or cannot be written."""


# errors of the machine (exit code 1), with what to do; any other is the path's (exit code 2)
HOST_ERRNOS = {errno.ENOSPC: "free some space and run it again",
               errno.EDQUOT: "free some space and run it again",
               errno.EIO: "an input/output error of the device",
               errno.EFBIG: "the file size limit (ulimit -f) is reached"}


class OutputError(NavrlError, OSError):
    """A file navrl could not write (no space, no permission, a folder in the way); the
    previous file, if any, is left as it was. Also an OSError, for callers that catch those.
    Exit code 1 when the machine failed (a full disk), else 2 (the path cannot be written);
    ``kept`` overrides what the message says was left (a stream cut part-way)."""

    def __init__(self, file: str, exc: OSError, existed: bool, kept: str | None = None):
        super().__init__(exc.errno, exc.strerror or str(exc), str(file))
        self.file = str(file)
        self.reason = one_line(exc.strerror or str(exc) or type(exc).__name__, 200)
        self.existed = existed
        self.kept = kept
        self.exit_code = 1 if exc.errno in HOST_ERRNOS else 2

    def __str__(self) -> str:
        kept = self.kept or ("the previous file is unchanged" if self.existed
                             else "nothing was written")
        hint = f" ({HOST_ERRNOS[self.errno]})" if self.errno in HOST_ERRNOS else ""
        return f"{one_line(self.file, SHOWN_PATH)}: cannot write ({self.reason}); {kept}{hint}"


class FileChanged(NavrlError):
    """A file navrl appends to was deleted, truncated or replaced by someone else meanwhile."""

    def __init__(self, file: str):
        self.file = str(file)
        super().__init__(f"{one_line(self.file)}: deleted, truncated or replaced while navrl "
                         "was writing it")


class TrainingDiverged(NavrlError):
    """NaN or infinity appeared in the network or its targets."""
