"""Bundled names: a path always wins, a bare name finds the bundled file, an unknown name is one
line with the closest names; whatever the folders hold is listed."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from support import WEIGHTS, WORLDS

from navrl.errors import WeightsError, WorldError
from navrl.world import bundled


@pytest.fixture
def root(tmp_path) -> Path:
    """A bundled folder of its own: two worlds, one weights file."""
    folder = tmp_path / "bundled"
    (folder / "weights").mkdir(parents=True)
    for name in ("a", "tiny"):
        shutil.copy(WORLDS / f"{name}.yaml", folder / f"{name}.yaml")
    shutil.copy(WEIGHTS / "a-paper.npz", folder / "weights" / "a-paper.npz")
    return folder


def test_the_package_reads_the_repositorys_worlds_folder():
    # a checkout: the one source is worlds/ itself, not a copy
    assert bundled.ROOT.resolve() == WORLDS.resolve()
    assert bundled.world_names() == sorted(p.stem for p in WORLDS.glob("*.yaml"))
    assert bundled.weights_names() == sorted(p.stem for p in WEIGHTS.glob("*.npz"))


def test_listing_picks_up_whatever_the_folders_hold(root):
    assert bundled.world_names(root) == ["a", "tiny"]
    assert bundled.weights_names(root) == ["a-paper"]
    shutil.copy(WEIGHTS / "a-shaped.npz", root / "weights" / "navigator.npz")
    (root / "weights" / "notes.txt").write_text("not weights")
    assert bundled.weights_names(root) == ["a-paper", "navigator"]


@pytest.mark.parametrize("arg", ["a", "a.yaml"])
def test_a_bare_name_is_the_bundled_world(root, arg, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert bundled.world_path(arg, root) == root / "a.yaml"


@pytest.mark.parametrize("arg", ["a-paper", "a-paper.npz"])
def test_a_bare_name_is_the_bundled_weights_file(root, arg, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert bundled.weights_path(arg, root) == root / "weights" / "a-paper.npz"


def test_an_existing_path_wins_over_a_name(root, tmp_path, monkeypatch):
    here = tmp_path / "here"
    here.mkdir()
    monkeypatch.chdir(here)
    (here / "a").write_text("mine")
    (here / "a-paper.npz").write_text("mine too")
    assert bundled.world_path("a", root) == Path("a")
    assert bundled.weights_path("a-paper.npz", root) == Path("a-paper.npz")
    assert bundled.world_path("tiny", root) == root / "tiny.yaml"  # no file of that name here


@pytest.mark.parametrize("arg", ["runs/missing.yaml", "missing.yml", "./a", "a/"])
def test_a_missing_path_is_left_to_the_loader(root, arg, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert bundled.world_path(arg, root) == Path(arg)


def test_an_unknown_world_name_is_one_line_with_the_closest_names(root, tmp_path,
                                                                   monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(WorldError) as exc:
        bundled.world_path("tinny", root)
    message = str(exc.value)
    assert "\n" not in message
    assert message.startswith("tinny: no such file, and no bundled world of that name")
    assert "did you mean 'tiny'?" in message and message.endswith("bundled: a, tiny")


def test_an_unknown_weights_name_is_one_line_with_the_closest_names(root, tmp_path,
                                                                     monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(WeightsError) as exc:
        bundled.weights_path("a-papr", root)
    assert "did you mean 'a-paper'?" in str(exc.value) and "\n" not in str(exc.value)
    with pytest.raises(WeightsError, match="bundled: none in this install"):
        bundled.weights_path("x", root / "elsewhere")
