"""The scripts beside the package: benchmarks/ (speed measurements) and studies/ (learning
results) keep the house's size limits, each script answers --help without running, and the
studies' shared writer puts a part of a document between its markers and nothing else."""

from __future__ import annotations

import subprocess
import sys

import pytest
from support import ROOT
from test_house import oversized

FOLDERS = ("benchmarks", "studies")
FILES = sorted(p for folder in FOLDERS for p in (ROOT / folder).glob("*.py"))
SCRIPTS = [p for p in FILES if 'if __name__ == "__main__":' in p.read_text()]


def test_both_folders_hold_scripts():
    for folder in FOLDERS:
        assert any(p.parent.name == folder for p in SCRIPTS), folder


def test_no_script_or_helper_outgrows_the_house_limits():
    too_big = [line for p in FILES
               for line in oversized(p.read_text(), f"{p.parent.name}/{p.name}")]
    assert too_big == []


@pytest.mark.parametrize("script", SCRIPTS, ids=[f"{p.parent.name}/{p.name}" for p in SCRIPTS])
def test_each_script_prints_its_usage_for_help_and_stops(script):
    proc = subprocess.run([sys.executable, str(script), "--help"], capture_output=True,
                          text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage: ")
    assert proc.stdout.count("\n") < 60  # the help text, not a measurement's table


@pytest.fixture
def study_common(monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT / "studies"))
    import study_common

    return study_common


def test_a_section_replaces_only_what_stands_between_its_markers(study_common, tmp_path):
    begin, end = "<!-- part -->", "<!-- /part -->"
    head, tail = "# Title\n\nintro  \n\n", "\n\n## After\ntext\n"
    doc = tmp_path / "results.md"
    doc.write_text(f"{head}{begin}\nold table\n{end}{tail}")
    study_common.write_section(doc, begin, end, f"{begin}\nnew\n{end}")
    assert doc.read_text() == f"{head}{begin}\nnew\n{end}{tail}"
    assert study_common.section_of(doc.read_text(), begin, end) == f"{begin}\nnew\n{end}"


def test_a_section_a_document_lacks_is_appended_after_a_blank_line(study_common):
    section = "<!-- part -->\nnew\n<!-- /part -->"
    got = study_common.with_section("# Title\n\ntext\n\n\n", "<!-- part -->", "<!-- /part -->",
                                    section)
    assert got == f"# Title\n\ntext\n\n{section}\n"
    assert study_common.section_of("# Title\n", "<!-- part -->", "<!-- /part -->") == ""


@pytest.mark.parametrize("rates, text", [
    ([0.975], "97.5%"),
    ([0.97, 0.98], "97.5 ± 0.7%"),  # sd of (97, 98) = 1 / sqrt(2) = 0.707
    ([1.0, 1.0, 1.0], "100.0 ± 0.0%"),
])
def test_rates_over_seeds_read_as_mean_and_sample_sd(study_common, rates, text):
    assert study_common.pct_mean_sd(rates) == text


@pytest.mark.parametrize("pad, clear", [(3, True), (0, False)])
def test_barn_worlds_with_a_pad_start_where_every_first_step_keeps_d_col(monkeypatch, tmp_path,
                                                                         pad, clear):
    """studies/barn_worlds.py's worlds with --pad 3: the start is at least d_col + a step from
    the clutter and the map's edge, so a first step of any action stays clear of both; the
    start strip alone leaves it 0.375 m from them, where a first step cannot."""
    monkeypatch.syspath_prepend(str(ROOT / "studies"))
    import barn_worlds
    import numpy as np

    from navrl.errors import NavrlError
    from navrl.world.layout import static_layout
    from navrl.world.loader import load_world

    assert barn_worlds.main([str(tmp_path), "--seeds", "6000-6011", "--pad", str(pad)]) == 0
    loaded = 0
    for seed in range(6000, 6012):
        try:
            world = load_world(tmp_path / f"barn{seed}.yaml")
        except NavrlError:  # no way across for the robot: refused, as the tables count it
            continue
        loaded += 1
        s = world.robot.start
        near = float(static_layout(world).distance(np.array([[s.x, s.y]]))[0])
        arena = min(s.x, s.y, world.arena.width - s.x, world.arena.height - s.y)
        need = world.thresholds.d_col + world.robot.step_length
        assert (min(near, arena) >= need - 1e-9) == clear, (seed, near, arena)
    assert loaded >= 6
