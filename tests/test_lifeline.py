"""Children die with their parent: a real navrl process that has started a simulator shard, a
navigator group worker, a background validator or sweep pool workers is killed with SIGKILL; every process it started
must be gone within a generous bound, and a pipe reading its stdout must reach its end.

Processes are found through /proc (skipped where there is none)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest
import yaml

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")]

BOUND_S = 60.0  # how long the children may take to go; the kernel's signal takes milliseconds


def _stat(pid: int) -> tuple[str, int] | None:
    """(state, parent pid) of ``pid``, or None when it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text.rpartition(")")[2].split()
    return fields[0], int(fields[1])


def _alive(pid: int) -> bool:
    s = _stat(pid)
    return s is not None and s[0] not in ("Z", "X")  # a zombie has ended; only reaping waits


def descendants(pid: int) -> set[int]:
    """Every live process below ``pid``, read from /proc."""
    parents = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit() and (s := _stat(int(entry))) is not None and s[0] not in "ZX":
            parents[int(entry)] = s[1]
    out, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, pp in parents.items() if pp in frontier} - out
        out |= frontier
    return out


def _wait_for(condition, timeout: float = BOUND_S, what: str = "") -> None:
    end = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > end:
            raise AssertionError(f"not within {timeout:.0f} s: {what}")
        time.sleep(0.1)


def _kill_and_check(proc: subprocess.Popen, children_expected: int) -> None:
    """Wait until ``proc`` has its children, SIGKILL it, and check that they and its stdout
    end."""
    _wait_for(lambda: len(descendants(proc.pid)) >= children_expected or proc.poll() is not None,
              120.0, f"{children_expected} children started")
    assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
    children = descendants(proc.pid)
    assert len(children) >= children_expected
    got_eof = threading.Event()

    def drain() -> None:
        proc.stdout.read()  # returns at the end of file: when no process holds the pipe
        got_eof.set()

    threading.Thread(target=drain, daemon=True).start()
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    try:
        _wait_for(lambda: not any(_alive(c) for c in children),
                  what=f"children {sorted(c for c in children if _alive(c))} still alive")
        assert got_eof.wait(BOUND_S), "the parent's stdout is still held open"
    finally:
        for c in children:  # whatever the outcome, nothing is left behind
            if _alive(c):
                os.kill(c, signal.SIGKILL)


def _navrl(*args: str, cwd: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "navrl.cli", *args], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def test_a_simulator_shard_dies_with_its_run(tmp_path):
    proc = _navrl("train", "tiny", "--profile", "dqn", "--worlds", "8", "--sim-processes", "2",
                  "--episodes", "1000000", "--out", str(tmp_path / "r"), cwd=tmp_path)
    _kill_and_check(proc, 1)


def test_a_navigator_group_worker_dies_with_its_run(tmp_path):
    proc = _navrl("train", "tiny", "--profile", "navigator", "--sim-processes", "2",
                  "--validate-in-line", "--out", str(tmp_path / "r"), cwd=tmp_path)
    _kill_and_check(proc, 1)


VALIDATOR = """
import sys, time
from navrl.run.background import Background

bg = Background()
bg.submit(time.sleep, 3600)   # a validation that outlasts the run
print("submitted", flush=True)
time.sleep(3600)
"""


def test_a_background_validator_dies_with_its_run(tmp_path):
    proc = subprocess.Popen([sys.executable, "-c", textwrap.dedent(VALIDATOR)], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout.readline() == b"submitted\n"
    _kill_and_check(proc, 1)


def test_sweep_pool_workers_die_with_the_sweep(tmp_path):
    sweep = {"world": "tiny", "seeds": [0, 1], "train": {"episodes": 1_000_000},
             "eval": {"cases": 10, "seed": 2026}}
    (tmp_path / "long.yaml").write_text(yaml.safe_dump(sweep))
    proc = _navrl("sweep", str(tmp_path / "long.yaml"), "--out", str(tmp_path / "s"),
                  "--jobs", "2", cwd=tmp_path)
    _kill_and_check(proc, 2)


ORPHAN = """
import multiprocessing, os, sys, time
from navrl import lifeline

def child(ticket):
    lifeline.hold(ticket, parent_death_signal=False)
    time.sleep(3600)

if __name__ == "__main__":
    method = sys.argv[1]
    ctx = multiprocessing.get_context(method)
    p = ctx.Process(target=child, args=(lifeline.ticket(),), daemon=True)
    p.start()
    print("started", flush=True)
    time.sleep(3600)
"""


@pytest.mark.parametrize("method", ["fork", "spawn"])
def test_without_the_kernels_signal_the_pipe_ends_the_child(tmp_path, method):
    # where prctl is missing, the lifeline pipe's end of file alone must end the child
    script = tmp_path / "orphan.py"
    script.write_text(textwrap.dedent(ORPHAN))
    proc = subprocess.Popen([sys.executable, str(script), method], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout.readline() == b"started\n"
    _kill_and_check(proc, 1)
