"""SIGTERM while a live display runs on a terminal: the display's clean-up runs, so the cursor
it hid is shown again (the output ends with the show-cursor escape)."""

from __future__ import annotations

import os
import pty
import select
import signal
import subprocess
import sys
import time

import pytest
from support import ROOT

HIDE, SHOW = b"\x1b[?25l", b"\x1b[?25h"


def run_in_pty(argv, tmp_path, wait_for: bytes, limit: float = 120.0):
    """Start ``python -m navrl.cli ARGV`` on a pseudo-terminal, SIGTERM it once ``wait_for``
    was printed; (exit code, everything it printed)."""
    master, slave = pty.openpty()
    env = {**os.environ, "PYTHONPATH": str(ROOT), "TERM": "xterm", "COLUMNS": "120"}
    proc = subprocess.Popen([sys.executable, "-m", "navrl.cli", *argv], stdin=slave,
                            stdout=slave, stderr=slave, cwd=tmp_path, env=env,
                            close_fds=True)
    os.close(slave)
    out, sent, end = b"", False, time.monotonic() + limit
    try:
        while time.monotonic() < end:
            ready, _, _ = select.select([master], [], [], 0.2)
            if ready:
                try:
                    chunk = os.read(master, 65536)
                except OSError:  # the child closed the terminal
                    break
                if not chunk:
                    break
                out += chunk
            if not sent and wait_for in out:
                time.sleep(0.5)
                proc.send_signal(signal.SIGTERM)
                sent = True
            if proc.poll() is not None and not ready:
                break
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        os.close(master)
    assert sent, out[-500:]
    return proc.returncode, out


@pytest.mark.slow
def test_sigterm_during_train_on_a_terminal_shows_the_cursor_again(tmp_path):
    code, out = run_in_pty(["train", "tiny", "--episodes", "100000", "--out", "r"], tmp_path,
                           HIDE + b"")
    assert code == 130, out[-500:]
    assert HIDE in out and out.rindex(SHOW) > out.rindex(HIDE), out[-300:]


@pytest.mark.slow
def test_sigterm_during_eval_on_a_terminal_shows_the_cursor_again(tmp_path):
    code, out = run_in_pty(["eval", "tiny", "--policy", "random", "--episodes", "10000000",
                            "--worlds", "8"], tmp_path, b"cases")
    assert code == 143, out[-500:]
    assert HIDE in out and out.rindex(SHOW) > out.rindex(HIDE), out[-300:]
    assert b"Traceback" not in out
