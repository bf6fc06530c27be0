"""`navrl train`'s progress where stderr is not a terminal: plain whole lines, at every
1/PLAIN_MARKS of the budget, at each validation and whenever --progress-every seconds have
passed, so that a long run's log shows it is alive."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import time

import pytest

from navrl.cli.train import PLAIN_MARKS, _TrainDisplay
from navrl.run.train import Progress

LINE = re.compile(r"^episode (\d+)/(\d+) \( *(\d+)%\)  ETA ")


def progress(done: int, total: int, validations: int = 0) -> Progress:
    return Progress(done, total, done * 50, None, None, 0.0, 0.0, 0.0, 0.0, 1.0, 100.0, 1.0,
                    0, [(i, 0.5) for i in range(validations)])


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_plain_lines_come_at_the_marks_and_at_least_every_interval(capsys):
    clock = Clock()
    display = _TrainDisplay(quiet=False, every_s=30.0, clock=clock)
    total = 1_000_000  # a mark every 25,000 episodes
    printed = []
    for done in range(1, 60_001, 100):  # 600 calls, one a second
        clock.t += 1.0
        display(progress(done, total))
        err = capsys.readouterr().err
        if err:
            printed.append((done, clock.t))
    marks = {int(k * total / PLAIN_MARKS) for k in range(PLAIN_MARKS)}
    at_marks = [d for d, _ in printed if any(d - 100 < m <= d for m in marks)]
    times = [t for _, t in printed]
    # the first call (0 % passed) and the marks at 25,000 and 50,000 episodes
    assert len(at_marks) == 3
    # between lines at most the interval (the calls come once a second)
    assert all(b - a <= 30.0 for a, b in zip([0.0] + times, times))
    # and no more lines than the marks and the interval make: 600 s / 30 s + 3
    assert len(printed) <= 600 // 30 + 3


def test_a_validation_gets_its_line_and_quiet_prints_nothing(capsys):
    clock = Clock()
    display = _TrainDisplay(quiet=False, every_s=1e9, clock=clock)
    display(progress(1, 10**6))
    display(progress(2, 10**6))
    display(progress(3, 10**6, validations=1))
    lines = capsys.readouterr().err.splitlines()
    assert [LINE.match(line).group(1) for line in lines] == ["1", "3"]
    quiet = _TrainDisplay(quiet=True, every_s=0.0, clock=clock)
    quiet(progress(4, 10**6))
    assert capsys.readouterr().err == ""


@pytest.mark.slow
def test_a_run_logging_to_a_file_writes_a_plain_line_every_interval(tmp_path):
    # a budget whose first 1/40 is far off: only the interval can print the lines after
    # the first
    log = tmp_path / "stderr.txt"
    with open(log, "wb") as err:
        proc = subprocess.Popen([sys.executable, "-m", "navrl.cli", "train", "tiny",
                                 "--episodes", "10000000", "--progress-every", "0.5",
                                 "--out", str(tmp_path / "r")], stdout=subprocess.DEVNULL,
                                stderr=err, cwd=tmp_path)
        try:
            deadline = time.monotonic() + 120
            while len(log.read_text().splitlines()) < 4:
                assert proc.poll() is None, log.read_text()
                assert time.monotonic() < deadline, log.read_text()
                time.sleep(0.2)
        finally:
            proc.send_signal(signal.SIGTERM)
            proc.wait(timeout=120)
    lines = log.read_text().splitlines()
    progress_lines = [line for line in lines if line.startswith("episode ")]
    assert len(progress_lines) >= 4
    matches = [LINE.match(line) for line in progress_lines]
    assert all(matches), progress_lines
    done = [int(m.group(1)) for m in matches]
    assert done == sorted(done) and done[-1] < 10_000_000 // PLAIN_MARKS
    assert all("\x1b" not in line and "\r" not in line for line in lines)  # plain text
