"""`navrl check`: summaries for good worlds, one error line per bad one, exit codes 0 and 2."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from click.testing import CliRunner
from support import ROOT

from navrl import cli
from navrl.errors import NavrlError

WORLDS = sorted(str(p) for p in (ROOT / "worlds").glob("*.yaml"))
BROKEN = "missions: {A: [[5, 5]]}\nobstacles:\n  - {shape: cylinder, center: [3, 3], radius: -0.3}\n"


def navrl(*args: str) -> subprocess.CompletedProcess:
    """Run the real entry point in a fresh interpreter, as the console script does."""
    return subprocess.run([sys.executable, "-c", "from navrl.cli import main; main()", *args],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)


def test_check_all_bundled_worlds_exits_0():
    result = CliRunner().invoke(cli.cli, ["check", *WORLDS])
    assert result.exit_code == 0, result.output
    assert "mission A: 16 waypoints, optimal tour 204.00 m" in result.output
    assert "mission B: 14 waypoints, optimal tour 166.00 m" in result.output
    for path in WORLDS:
        assert f"{path}: ok" in result.output


def test_summary_counts_walls_and_obstacles():
    result = CliRunner().invoke(cli.cli, ["check", str(ROOT / "worlds" / "a.yaml")])
    # a.yaml: 4 interior walls + 4 boundary, 1 cylinder and 1 box, 7 random obstacles;
    # step cap = ceil(3 x 204 / 0.2) = 3060
    assert "8 walls (4 boundary)" in result.output
    assert "(1 cylinders, 1 boxes)" in result.output
    assert "(0 listed, 7 random)" in result.output
    assert "step cap 3060" in result.output


@pytest.mark.slow
def test_broken_world_is_one_line_naming_file_and_key(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(BROKEN)
    proc = navrl("check", str(bad))
    assert proc.returncode == 2
    lines = proc.stderr.splitlines()
    assert lines == [f"error: {bad}: obstacles[0].radius: must be > 0 (got -0.3)"]
    assert "Traceback" not in proc.stderr + proc.stdout


@pytest.mark.slow
def test_bad_files_do_not_stop_the_others(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(BROKEN)
    syntax = tmp_path / "syntax.yaml"
    syntax.write_text("missions: {A: [[5, 5]]\n")
    good = str(ROOT / "worlds" / "tiny.yaml")
    proc = navrl("check", str(bad), good, str(syntax), str(tmp_path / "missing.yaml"))
    assert proc.returncode == 2
    errors = proc.stderr.splitlines()
    assert len(errors) == 3
    assert all(line.startswith("error: ") for line in errors)
    assert str(syntax) in errors[1] and "line" in errors[1]
    assert "missing.yaml: no such file" in errors[2]
    assert f"{good}: ok" in proc.stdout
    assert "Traceback" not in proc.stderr


def test_json_prints_one_object_per_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(BROKEN)
    result = CliRunner().invoke(cli.cli, ["check", "--json", str(ROOT / "worlds" / "a.yaml"),
                                          str(bad)])
    assert result.exit_code == 2
    objects = [json.loads(line) for line in result.stdout.splitlines()]
    assert [o["valid"] for o in objects] == [True, False]
    lengths = {m["name"]: m["optimal_length_m"] for m in objects[0]["missions"]}
    assert lengths == pytest.approx({"A": 204.0, "B": 166.0}, abs=1e-6)
    assert "obstacles[0].radius" in objects[1]["error"]


def test_help_ends_with_an_example():
    result = CliRunner().invoke(cli.cli, ["check", "--help"])
    assert result.exit_code == 0
    assert result.output.strip().splitlines()[-1].strip().startswith("navrl check")
    assert "Example" in result.output


def test_check_needs_a_file():
    result = CliRunner().invoke(cli.cli, ["check"])
    assert result.exit_code == 2


def test_main_turns_navrl_error_into_one_line(monkeypatch, capsys):
    def boom(*args, **kwargs):
        raise NavrlError("something the user can fix")

    monkeypatch.setattr(cli.cli, "main", boom)
    with pytest.raises(SystemExit) as info:
        cli.main(["check", "x"])
    assert info.value.code == 2
    assert capsys.readouterr().err == "error: something the user can fix\n"
