"""The navrl command line: each command parses, loads, calls one library function, presents it.

The only package that imports click (or rich): the group and entry point here, one module per
command beside it. Errors a user can fix (``NavrlError``) become one
line ``error: <message>`` on stderr and exit code 2, never a traceback; failures of the
machine (a full disk or standard output, ``HostError``) one line and exit code 1.
"""

from __future__ import annotations

import os
import signal

# Ctrl-C while the modules below load (NumPy, click, rich: ~0.3 s) would print Python's
# traceback; nothing has been written yet, so leave quietly. Restored once they are loaded.
signal.signal(signal.SIGINT, lambda signum, frame: os._exit(130))

# The networks here are tiny: BLAS threads only contend (a busy 2-core machine made 2-thread
# OpenBLAS 30x slower in benchmarks/learner_speed.py). Set before NumPy is first imported.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import contextlib  # noqa: E402
import errno  # noqa: E402
import sys  # noqa: E402
import warnings  # noqa: E402

import click  # noqa: E402

from navrl.cli.app import cli, fail  # noqa: E402
from navrl.errors import HOST_ERRNOS, SHOWN_PATH, NavrlError, one_line  # noqa: E402

signal.signal(signal.SIGINT, signal.default_int_handler)


# --------------------------------------------------------------------------- entry point
def _command_name(argv: list[str] | None) -> str:
    args = sys.argv[1:] if argv is None else argv
    return next((a for a in args if a in cli.commands), "")


def _terminate(signum, frame) -> None:  # noqa: ARG001
    """SIGTERM outside a training run: leave through the normal clean-up path (a live display
    shows the cursor again, a temporary file is removed), exit code 143."""
    raise SystemExit(128 + signal.SIGTERM)


def _output_failed(exc: OSError) -> bool:
    """An error writing a stream (standard output) rather than a named file: it carries no
    file name. Named files are written through navrl.atomic, which names them."""
    return exc.filename is None and (exc.errno in HOST_ERRNOS or exc.errno == errno.EPIPE)


def main(argv: list[str] | None = None) -> None:
    """Console entry point: run the click group, turning NavrlError into one line and its
    exit code (2 bad input, 1 a failure of the machine).

    Warnings (NumPy's overflow / invalid value ...) are held while the command runs: when it
    fails, its one line is all that is printed (a diverged run warns before navrl catches it);
    when it succeeds, they are shown after it. Standard output that cannot be written (full,
    an I/O error) is one line and exit code 1; a closed pipe (``| head``) ends quietly, as
    other command-line tools do."""
    caught: list = []
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        with warnings.catch_warnings(record=True) as caught:
            code = cli.main(args=argv, prog_name="navrl", standalone_mode=False)
            if sys.stdout is not None:  # here, where a full stdout is reported, not at exit
                sys.stdout.flush()
    except NavrlError as exc:
        fail(str(exc))
        sys.exit(exc.exit_code)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)
    except click.ClickException as exc:  # usage errors: click's own message, exit 2
        exc.show()
        sys.exit(exc.exit_code)
    except MemoryError:
        # anywhere in a command (a big --worlds, --episodes or world): one line, not a traceback
        fail(f"out of memory while running navrl {_command_name(argv)}; try fewer --worlds / "
             "--episodes (or a smaller world)")
        sys.exit(2)
    except (KeyboardInterrupt, click.exceptions.Abort):
        # Ctrl-C before a run could save anything: nothing was written, leave quietly
        sys.exit(130)
    except OSError as exc:
        if exc.filename is not None:  # a path the command could not use, not caught nearer
            fail(f"{one_line(str(exc.filename), SHOWN_PATH)}: "
                 f"{one_line(exc.strerror or str(exc), 200)}")
            sys.exit(1 if exc.errno in HOST_ERRNOS else 2)
        if not _output_failed(exc):
            raise
        with contextlib.suppress(OSError, AttributeError):  # what is buffered cannot be either
            sys.stdout.flush()
        if exc.errno == errno.EPIPE:
            sys.exit(1)
        fail(f"cannot write to standard output ({exc.strerror})")
        sys.exit(1)
    finally:
        signal.signal(signal.SIGTERM, previous)
    for w in caught:
        warnings.showwarning(w.message, w.category, w.filename, w.lineno)
    sys.exit(code if isinstance(code, int) else 0)


# the commands register themselves on the group as they are imported
from navrl.cli import evaluate, plot, render, sweep, train, worlds  # noqa: E402, F401
