"""MemoryError anywhere in a command: one line saying what to try, exit 2, no traceback."""

from __future__ import annotations

import pytest
from support import WORLDS, run_navrl

from navrl.run import evaluate, render, train


def out_of_memory(*args, **kwargs):
    raise MemoryError


@pytest.mark.parametrize("module, name, argv", [
    (evaluate.CaseRun, "run", ["eval", "tiny", "--policy", "goal", "--episodes", "2"]),
    (render, "replay", ["render", "tiny", "--policy", "goal"]),
    (train.Trainer, "run", ["train", "tiny", "--episodes", "1", "-q", "--out", "{tmp}/r"]),
], ids=["eval", "render", "train"])
def test_memory_error_is_one_line_and_exit_2(tmp_path, capsys, monkeypatch, module, name, argv):
    monkeypatch.setattr(module, name, out_of_memory)
    monkeypatch.setattr("navrl.cli.common.StopFlag.install", lambda self: None)
    code, _, err = run_navrl([a.format(tmp=tmp_path) for a in argv], capsys)
    assert code == 2
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert err.startswith(f"error: out of memory while running navrl {argv[0]}")
    assert "--worlds" in err and "--episodes" in err


def test_memory_error_while_loading_a_world_is_one_line(capsys, monkeypatch):
    monkeypatch.setattr("navrl.world.loader.load_world", out_of_memory)
    monkeypatch.setattr("navrl.cli.common.load_world", out_of_memory)
    code, _, err = run_navrl(["eval", str(WORLDS / "tiny.yaml"), "--policy", "goal"], capsys)
    assert code == 2 and err.startswith("error: out of memory") and "Traceback" not in err
