"""studies/navigator_study.py keeps the ablations' part of docs/results.md when a run of the
study does not rerun them: the part between its own markers."""

from __future__ import annotations

import importlib.util
import sys

from support import ROOT


def _study():
    studies = str(ROOT / "studies")
    if studies not in sys.path:  # where the study's own modules are (as when run as a script)
        sys.path.insert(0, studies)
    spec = importlib.util.spec_from_file_location(
        "navigator_study", ROOT / "studies" / "navigator_study.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_ablations_part_is_kept_between_its_markers():
    s = _study()
    body = "\n\nSeeds 0, 1.\n\n| variant | success |\n|---|---|\n| no-x | 90% |\n"
    part = f"{s.ABL_BEGIN}\n{s.ABL_HEAD}{body}{s.ABL_END}"
    assert s.kept_ablations_of(f"intro\n\n{part}\n\n{s.END}\nafter") == part
    assert s.kept_ablations_of(part) == part  # a fixed point
    assert s.kept_ablations_of("intro\n\nno table yet\n" + s.END) == ""


def test_the_navigator_section_in_results_md_has_its_ablations_part_once():
    s = _study()
    text = (ROOT / "docs" / "results.md").read_text().split(s.BEGIN, 1)[1].split(s.END, 1)[0]
    assert text.count(s.ABL_BEGIN) == text.count(s.ABL_END) == text.count(s.ABL_HEAD) == 1
