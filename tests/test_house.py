"""The house rules, read from the code: imports flow down the layers, docs/design.md's module
table is the code's, no module, class or function outgrows one idea, and no module reads
another object's private attributes."""

from __future__ import annotations

import ast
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


def test_no_modules_import_each_other_round_a_circle():
    graph = {name: imported for name, (_, imported) in layers.modules().items()}
    assert layers.import_cycles(graph) == []


@pytest.mark.parametrize("graph, expected", [
    ({"a": {"b"}, "b": {"a"}}, [["a", "b"]]),
    ({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}, [["a", "b", "c"]]),
    ({"a": {"b"}, "b": {"c"}, "c": set(), "d": {"c"}}, []),
    ({"a": {"b"}, "b": {"a"}, "c": {"d"}, "d": {"c", "e"}, "e": set()}, [["a", "b"], ["c", "d"]]),
], ids=["two", "three-and-a-tail", "a-tree", "two-circles"])
def test_a_planted_circle_is_found(graph, expected):
    assert layers.import_cycles(graph) == expected


def test_a_circle_through_an_import_inside_a_function_is_found():
    a = layers.imports_of("def f():\n    from navrl.engine import sim\n", "navrl.engine.placement")
    b = layers.imports_of("from navrl.engine.placement import place\n", "navrl.engine.sim")
    assert layers.import_cycles({"navrl.engine.placement": a, "navrl.engine.sim": b}) == [
        ["navrl.engine.placement", "navrl.engine.sim"]]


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


# ----------------------------------------------------------------------------- sizes
MAX_MODULE_LINES, MAX_CLASS_LINES, MAX_FUNCTION_LINES = 600, 400, 100


def oversized(source: str, name: str, tree: ast.Module | None = None) -> list[str]:
    """What in ``source`` (module ``name``; ``tree`` if already parsed) is over the house's
    limits, as 'name: n lines'."""
    out = []
    n = len(source.splitlines())
    if n > MAX_MODULE_LINES:
        out.append(f"{name}: {n} lines (module, at most {MAX_MODULE_LINES})")
    for node in ast.walk(tree or ast.parse(source)):
        if isinstance(node, ast.ClassDef):
            kind, limit = "class", MAX_CLASS_LINES
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            kind, limit = "function", MAX_FUNCTION_LINES
        else:
            continue
        size = node.end_lineno - node.lineno + 1
        if size > limit:
            out.append(f"{name}.{node.name}: {size} lines ({kind}, at most {limit})")
    return out


def test_no_module_class_or_function_outgrows_one_idea():
    too_big = [line for name, (source, tree) in layers.sources().items()
               for line in oversized(source, name, tree)]
    assert too_big == []


def test_the_size_limits_catch_a_long_module_class_and_function():
    body = "\n".join(f"        x{i} = {i}" for i in range(120))
    source = "class Big:\n" + "\n".join(
        f"    def f{k}(self):\n{body}\n" for k in range(5)) + "\n" * 100
    found = oversized(source, "planted")
    assert any(f.startswith("planted: ") and "(module" in f for f in found)
    assert any(f.startswith("planted.Big: ") and "(class" in f for f in found)
    assert any(f.startswith("planted.f0: ") and "(function" in f for f in found)


# ----------------------------------------------------------------------------- surfaces
def private_reads(source: str | ast.Module) -> list[str]:
    """Attributes ``obj._name`` that ``source`` (text or parsed tree) reads or writes on anything but ``self`` /
    ``cls`` (dunders and module-level functions such as ``os._exit`` excepted), as
    'line: expression'."""
    out = []
    for node in ast.walk(ast.parse(source) if isinstance(source, str) else source):
        if not isinstance(node, ast.Attribute):
            continue
        name = node.attr
        if not name.startswith("_") or name.startswith("__"):
            continue
        owner = node.value
        if isinstance(owner, ast.Name) and owner.id in {"self", "cls", "os", "sys"}:
            continue
        out.append(f"{node.lineno}: {ast.unparse(node)}")
    return out


def test_no_module_reaches_into_another_objects_private_attributes():
    found = {name: hits for name, (_, tree) in layers.sources().items()
             if (hits := private_reads(tree))}
    assert found == {}


@pytest.mark.parametrize("source", [
    "def f(sim):\n    return sim._dx\n",
    "def f(env):\n    env._terms[0] = 1.0\n",
    "class A:\n    def f(self):\n        return self.sim._walls\n",
], ids=["read", "write", "through-self"])
def test_a_planted_private_read_is_caught(source):
    assert private_reads(source)


def test_every_package_folder_is_in_the_wheel():
    # pyproject.toml lists the packages (the bundled worlds are mapped in as navrl.bundled): a
    # folder missing there installs without its modules
    tomllib = pytest.importorskip("tomllib")  # Python 3.11 on

    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
                 ["packages"])
    folders = {".".join(p.parent.relative_to(ROOT).parts)
               for p in (ROOT / "navrl").rglob("__init__.py")}
    assert folders - listed == set()
