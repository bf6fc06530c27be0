"""Bundled worlds and weights by name: where the package keeps them, and what a name resolves to.

A wheel installs the repository's ``worlds/`` as the package ``navrl.bundled`` (pyproject's
package-dir), a checkout or an editable install reads ``worlds/`` beside the package: one
source either way. The command line and the gymnasium adapter resolve a world or weights
argument through ``world_path`` / ``weights_path``: an existing path always wins; otherwise a
bare name (``a``, ``a.yaml``; ``a-shaped``, ``a-shaped.npz``) is looked up among the bundled
files, and an unknown name is one error line with the closest names.
"""

from __future__ import annotations

import difflib
import errno
import os
from pathlib import Path

from navrl.errors import WeightsError, WorldError

WORLD_SUFFIX, WEIGHTS_SUFFIX = ".yaml", ".npz"


def bundled_root(package: Path) -> Path:
    """The bundled worlds' folder for the ``navrl`` package folder ``package``:
    ``navrl/bundled`` when installed from a wheel, else the checkout's ``worlds/`` beside it."""
    installed = package / "bundled"
    return installed if installed.is_dir() else package.parent / "worlds"


#: The folder of the bundled world files; their weights are in its ``weights/``.
ROOT = bundled_root(Path(__file__).resolve().parent.parent)


def _names(folder: Path, suffix: str) -> list[str]:
    return sorted(p.name[: -len(suffix)] for p in folder.glob(f"*{suffix}") if p.is_file())


def world_names(root: Path = ROOT) -> list[str]:
    """Names of the bundled worlds (``a`` for ``a.yaml``), sorted."""
    return _names(root, WORLD_SUFFIX)


def weights_names(root: Path = ROOT) -> list[str]:
    """Names of the bundled weights files (``a-shaped`` for ``weights/a-shaped.npz``), sorted:
    whatever the folder holds."""
    return _names(root / "weights", WEIGHTS_SUFFIX)


def _bare_name(arg: str, suffix: str) -> str | None:
    """``arg`` as a bundled name, or None when it reads as a path (a folder part, another
    suffix)."""
    if not arg or os.sep in arg or (os.altsep and os.altsep in arg) or arg in (".", ".."):
        return None
    if arg.endswith(suffix):
        return arg[: -len(suffix)]
    return None if Path(arg).suffix else arg


def _unknown(arg: str, kind: str, names: list[str]) -> str:
    close = difflib.get_close_matches(arg, names, n=3, cutoff=0.5)
    hint = (" (did you mean " + " or ".join(f"'{c}'" for c in close) + "?)") if close else ""
    listed = ", ".join(names) if names else "none in this install"
    return f"no such file, and no bundled {kind} of that name{hint}; bundled: {listed}"


def _resolve(arg: str | os.PathLike[str], suffix: str, folder: Path, names: list[str],
             kind: str) -> tuple[Path, str | None]:
    """(the path ``arg`` names, None) or (arg as given, the error message)."""
    text = os.fspath(arg)
    path = Path(text)
    try:
        os.stat(path)
        return path, None
    except OSError as e:
        if e.errno == errno.ENAMETOOLONG:
            return path, None  # its loader says so
    name = _bare_name(text, suffix)
    if name is None:
        return path, None  # a path: its loader says what is wrong with it
    if name in names:
        return folder / f"{name}{suffix}", None
    return path, _unknown(name, kind, names)


def world_path(arg: str | os.PathLike[str], root: Path = ROOT) -> Path:
    """The world file ``arg`` names: an existing path, else a bundled world's name (``a`` or
    ``a.yaml``). A path that does not exist is returned as it is (the loader refuses it); an
    unknown bare name raises WorldError with the closest bundled names."""
    path, error = _resolve(arg, WORLD_SUFFIX, root, world_names(root), "world")
    if error:
        raise WorldError(os.fspath(arg), "", error)
    return path


def weights_path(arg: str | os.PathLike[str], root: Path = ROOT) -> Path:
    """The weights file ``arg`` names: an existing path, else a bundled weights file's name
    (``a-shaped`` or ``a-shaped.npz``); as ``world_path`` otherwise (WeightsError)."""
    path, error = _resolve(arg, WEIGHTS_SUFFIX, root / "weights", weights_names(root),
                           "weights")
    if error:
        raise WeightsError(os.fspath(arg), error)
    return path


__all__ = ["ROOT", "bundled_root", "world_names", "weights_names", "world_path",
           "weights_path"]
