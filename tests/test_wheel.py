"""The wheel as a user gets it: built from the repository, installed in a new virtual
environment, run from an empty folder by bundled names; the gym ids find their worlds."""

from __future__ import annotations

import json
import os
import re
import shutil
import site
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from support import ROOT, WEIGHTS, WORLDS

pytestmark = pytest.mark.slow

SOURCES = ("pyproject.toml", "README.md", "navrl", "worlds")


def _run(argv, **kwargs) -> subprocess.CompletedProcess:
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=600, **kwargs)
    assert proc.returncode == 0, f"{argv}: {proc.stdout}\n{proc.stderr}"
    return proc


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel of a copy of the repository's sources (the build leaves no files in it)."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    src.mkdir()
    for name in SOURCES:
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, src / name,
                            ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            shutil.copy(ROOT / name, src / name)
    out = tmp / "dist"
    pip = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", str(out)]
    # offline when the environment has the build backend; else pip fetches it (from PyPI)
    proc = subprocess.run(pip + ["--no-build-isolation", str(src)], capture_output=True,
                          text=True, timeout=600)
    if proc.returncode != 0:
        _run(pip + [str(src)])
    wheels = list(out.glob("navrl-*.whl"))
    assert len(wheels) == 1
    return wheels[0]


@pytest.fixture(scope="module")
def venv(tmp_path_factory, wheel) -> Path:
    """A new venv with the wheel installed; navrl's dependencies come from this environment's
    site-packages (a .pth after the venv's own), so nothing is downloaded."""
    root = tmp_path_factory.mktemp("venv") / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(root)])
    python = root / "bin" / "python"
    purelib = Path(_run([str(python), "-c", "import sysconfig; "
                         "print(sysconfig.get_paths()['purelib'])"]).stdout.strip())
    outer = [p for p in site.getsitepackages() if Path(p).is_dir()]
    (purelib / "zz_outer_env.pth").write_text("\n".join(outer) + "\n")
    _run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps",
          "--quiet", str(wheel)])
    return root


def test_the_wheel_carries_the_repositorys_worlds_and_weights(wheel):
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        for path in [*WORLDS.glob("*.yaml"), *WEIGHTS.glob("*.npz")]:
            inside = "navrl/bundled/" + path.relative_to(WORLDS).as_posix()
            assert inside in names, inside
            assert z.read(inside) == path.read_bytes()  # the same bytes: one source


def _navrl(venv: Path, cwd: Path, *args: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    return _run([str(venv / "bin" / "navrl"), *args], cwd=cwd, env=env)


def test_the_installed_tool_works_by_bundled_names_from_any_folder(venv, tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    where = _run([str(venv / "bin" / "python"), "-c", "import navrl; print(navrl.__file__)"],
                 cwd=tmp_path, env=env).stdout.strip()
    assert Path(where).is_relative_to(venv), where  # the wheel's navrl, not the checkout's

    listing = json.loads(_navrl(venv, tmp_path, "worlds", "--json").stdout)
    assert Path(listing["folder"]).is_relative_to(venv)
    assert {w["name"] for w in listing["worlds"]} >= {"a", "b", "tiny"}
    assert {w["name"] for w in listing["weights"]} >= {"a-paper", "a-shaped"}
    assert re.search(r"a-shaped +trained on a", _navrl(venv, tmp_path, "worlds").stdout)

    check = _navrl(venv, tmp_path, "check", "a").stdout
    assert "mission A: 16 waypoints, optimal tour 204.00 m" in check
    evaluated = json.loads(_navrl(venv, tmp_path, "eval", "a", "--weights", "a-shaped",
                                  "--profile", "shaped", "--episodes", "2", "--json").stdout)
    assert evaluated["policy"] == "learned" and evaluated["episodes"] == 2
    _navrl(venv, tmp_path, "train", "tiny", "--episodes", "2", "--out", "X", "-q")
    assert (tmp_path / "X" / "weights.npz").is_file()
    assert (tmp_path / "X" / "episodes.csv").read_text().count("\n") == 3  # header + 2


def test_gym_make_finds_the_bundled_world_from_the_wheel(venv, tmp_path):
    pytest.importorskip("gymnasium")
    code = ("import gymnasium as gym, navrl, navrl.gym\n"
            "env = gym.make('navrl/A-v0')\n"
            "obs, info = env.reset(seed=0)\n"
            "print(navrl.__file__, env.unwrapped.world.source, obs.shape[0], info['mission'])")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    out = _run([str(venv / "bin" / "python"), "-c", code], cwd=tmp_path, env=env).stdout
    package, source, size, mission = out.split()
    assert Path(package).is_relative_to(venv)
    assert Path(source) == Path(package).parent / "bundled" / "a.yaml"
    assert (size, mission) == ("16", "A")
