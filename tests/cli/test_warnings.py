"""NumPy's warnings (overflow, invalid value) never print before a command's one-line error; a
command that succeeds shows them after its output."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from support import ROOT, run_navrl

from navrl.errors import TrainingDiverged
from navrl.run import evaluate as evaluate_module
from navrl.run import train as train_module

TINY = str(ROOT / "worlds" / "tiny.yaml")


def overflow_then(exc):
    def run(*args, **kwargs):
        np.array([1e308]) * 10  # RuntimeWarning: overflow encountered in multiply
        np.array([np.inf]) - np.inf  # RuntimeWarning: invalid value encountered
        if exc is not None:
            raise exc
        raise AssertionError("unreachable")
    return run


@pytest.mark.parametrize("module, name, argv", [
    (train_module.Trainer, "run", ["train", TINY, "--episodes", "2", "-q", "--out", "{tmp}"]),
    (evaluate_module.CaseRun, "run", ["eval", TINY, "--policy", "goal", "--episodes", "2"]),
], ids=["train", "eval"])
def test_a_failing_command_prints_its_line_and_no_warning(tmp_path, capsys, monkeypatch,
                                                          module, name, argv):
    monkeypatch.setattr("navrl.cli.common.StopFlag.install", lambda self: None)
    monkeypatch.setattr(module, name, overflow_then(TrainingDiverged(
        "training diverged in episode 3: non-finite values")))
    code, _, err = run_navrl([a.format(tmp=tmp_path / "r") for a in argv], capsys)
    assert code == 2
    assert err.splitlines() == ["error: training diverged in episode 3: non-finite values"]


@pytest.mark.slow  # a Python subprocess
def test_through_the_console_script_stderr_is_one_line(tmp_path):
    """In a real process (Python's own warning filters, no pytest): the diverged-run case."""
    script = (
        "import numpy as np, sys\n"
        "from navrl.run import evaluate\n"
        "from navrl.errors import TrainingDiverged\n"
        "def run(*a, **k):\n"
        "    np.array([1e308]) * 10\n"
        "    raise TrainingDiverged('training diverged in episode 3')\n"
        "evaluate.CaseRun.run = run\n"
        "from navrl.cli import main\n"
        f"main(['eval', {TINY!r}, '--policy', 'goal', '--episodes', '2'])\n")
    res = subprocess.run([sys.executable, "-c", script], check=False, capture_output=True,
                         text=True, timeout=120, cwd=tmp_path)
    assert res.returncode == 2
    assert res.stderr.splitlines() == ["error: training diverged in episode 3"]


@pytest.mark.slow  # a Python subprocess
def test_a_command_that_succeeds_shows_its_warnings_after_it(tmp_path):
    script = (
        "import numpy as np, warnings\n"
        "from navrl.run import evaluate\n"
        "real = evaluate.CaseRun.run\n"
        "def run(*a, **k):\n"
        "    np.array([1e308]) * 10\n"
        "    return real(*a, **k)\n"
        "evaluate.CaseRun.run = run\n"
        "from navrl.cli import main\n"
        f"main(['eval', {TINY!r}, '--policy', 'goal', '--episodes', '2', '--json'])\n")
    res = subprocess.run([sys.executable, "-c", script], check=False, capture_output=True,
                         text=True, timeout=120, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert "overflow" in res.stderr and res.stdout.startswith("{")
