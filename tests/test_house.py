"""The house rules, read from the code: imports flow down the layers, docs/design.md's module
table is the code's, and no module, class or function outgrows one idea."""

from __future__ import annotations

import sys

import pytest
from support import ROOT

sys.path.insert(0, str(ROOT / "tools"))
import layers  # noqa: E402


def test_no_module_imports_a_higher_layer():
    bad = [u for name, (_, imported) in layers.modules().items()
           for u in layers.upward_imports(name, imported)]
    assert bad == []


@pytest.mark.parametrize("source", [
    "from navrl.run.train import Trainer",
    "from navrl.run import train",
    "import navrl.engine.env",
    "def f():\n    from navrl.agent.mlp import forward\n",
], ids=["from-module", "from-package", "import", "inside-a-function"])
def test_a_planted_upward_import_is_caught(source):
    imported = layers.imports_of(source, "navrl.kernels.geometry")
    assert layers.upward_imports("navrl.kernels.geometry", imported)


def test_imports_within_a_layer_and_downward_are_allowed():
    source = "from navrl.kernels import geometry\nfrom navrl.engine.sim import Sim\n"
    assert layers.upward_imports("navrl.engine.env", layers.imports_of(source,
                                                                       "navrl.engine.env")) == []


def test_every_module_is_in_a_layer():
    for name in layers.modules():
        layers.layer_of(name)  # raises for a module no layer owns


def test_design_md_module_table_is_the_codes():
    text = (ROOT / "docs" / "design.md").read_text()
    assert layers.design_section(text) == layers.table(), \
        "docs/design.md is stale: run python tools/layers.py --write"


def test_every_module_opens_with_a_line_saying_its_job():
    missing = [name for name, (doc, _) in layers.modules().items() if not doc]
    assert missing == []
