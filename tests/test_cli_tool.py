"""The command line as an installed tool: bundled names, `navrl worlds`, --version, completion."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner
from support import ROOT, WEIGHTS, WORLDS, run_navrl

from navrl.cli import cli


def invoke(*args: str):
    return CliRunner().invoke(cli, list(args))


@pytest.mark.slow
def test_worlds_lists_every_bundled_world_and_weights_file():
    out = invoke("worlds").output
    lines = out.splitlines()
    for path in WORLDS.glob("*.yaml"):
        assert any(line.split()[:1] == [path.stem] for line in lines), path.stem
    for path in WEIGHTS.glob("*.npz"):
        assert any(line.split()[:1] == [path.stem] for line in lines), path.stem
    # a.yaml: 20 x 20 m, 2 static and 7 random obstacles, tours of 204 m and 166 m (README)
    a = next(line for line in lines if line.split()[:1] == ["a"])
    assert "20 x 20 m" in a and "2 static + 7 moving" in a
    assert "A (16 waypoints, 204.0 m)" in a and "B (14 waypoints, 166.0 m)" in a
    shaped = next(line for line in lines if line.split()[:1] == ["a-shaped"])
    assert "--profile shaped" in shaped and "onehot" in shaped and "hidden 32" in shaped


@pytest.mark.slow
def test_worlds_json_is_one_object_with_worlds_and_weights():
    data = json.loads(invoke("worlds", "--json").output)
    assert [w["name"] for w in data["worlds"]] == sorted(p.stem for p in WORLDS.glob("*.yaml"))
    assert [w["name"] for w in data["weights"]] == sorted(p.stem for p in WEIGHTS.glob("*.npz"))
    a = next(w for w in data["worlds"] if w["name"] == "a")
    assert [(m["name"], m["optimal_length_m"]) for m in a["missions"]] == [("A", 204.0),
                                                                          ("B", 166.0)]


def test_check_by_name_is_check_by_path(tmp_path, monkeypatch):
    by_path = invoke("check", "--json", str(WORLDS / "tiny.yaml")).output
    monkeypatch.chdir(tmp_path)
    by_name = invoke("check", "--json", "tiny").output
    assert json.loads(by_name) == json.loads(by_path)


def test_a_file_in_the_folder_wins_over_the_bundled_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "a").write_text((WORLDS / "tiny.yaml").read_text())
    summary = json.loads(invoke("check", "--json", "a").output)
    assert summary["file"] == "a" and [m["name"] for m in summary["missions"]] == ["hop"]


@pytest.mark.slow
def test_an_unknown_name_is_one_line_with_the_closest_and_exit_2(tmp_path, capsys,
                                                                  monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run_navrl(["eval", "tiyn", "--policy", "goal"], capsys)
    assert code == 2 and out == ""
    assert err.splitlines() == [err.strip()] and "did you mean 'tiny'?" in err
    code, _, err = run_navrl(["eval", "a", "--weights", "a-shapd"], capsys)
    assert code == 2 and len(err.splitlines()) == 1
    assert err.startswith("error: a-shapd: no such file, and no bundled weights")
    assert "'a-shaped'" in err


@pytest.mark.slow
def test_eval_by_names_is_eval_by_paths(tmp_path, monkeypatch):
    args = ["--profile", "shaped", "--episodes", "3", "--json", "--worlds", "3", "--set",
            "episode.step_cap=80"]
    by_path = invoke("eval", str(WORLDS / "a.yaml"), "--weights",
                     str(WEIGHTS / "a-shaped.npz"), *args).output
    monkeypatch.chdir(tmp_path)
    by_name = invoke("eval", "a", "--weights", "a-shaped", *args).output
    strip = lambda text: {k: v for k, v in json.loads(text).items() if k != "elapsed_s"}  # noqa
    assert strip(by_name) == strip(by_path)


def test_version_names_numpy_and_python(capsys):
    code, out, _ = run_navrl(["--version"], capsys)
    assert code == 0
    assert out.startswith("navrl 0.1.0 ")
    assert f"NumPy {np.__version__}" in out and f"Python {platform.python_version()}" in out


def _complete(env: dict) -> str:
    code = "from navrl.cli import main; main()"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**os.environ, **env, "PYTHONPATH": str(ROOT)}, timeout=60)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


@pytest.mark.slow
@pytest.mark.parametrize("shell", ["bash", "zsh", "fish"])
def test_the_completion_script_is_produced(shell):
    script = _complete({"_NAVRL_COMPLETE": f"{shell}_source"})
    assert "_NAVRL_COMPLETE" in script and "navrl" in script
    if shell == "bash":
        assert "complete -o nosort -F _navrl_completion navrl" in script


@pytest.mark.slow
def test_completion_offers_commands_and_bundled_names():
    commands = _complete({"_NAVRL_COMPLETE": "bash_complete", "COMP_WORDS": "navrl wo",
                          "COMP_CWORD": "1"})
    assert commands.split() == ["plain,worlds"]
    weights = _complete({"_NAVRL_COMPLETE": "bash_complete",
                         "COMP_WORDS": "navrl eval a --weights a-", "COMP_CWORD": "4"})
    offered = [line.split(",", 1)[1] for line in weights.split() if line.startswith("plain,")]
    assert offered == sorted(p.stem for p in WEIGHTS.glob("a-*.npz"))
