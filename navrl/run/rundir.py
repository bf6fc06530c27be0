"""A training run's folder: what is in it, and how each file is written and read back.

``config.yaml`` (the resolved world and settings), ``episodes.csv`` (one row per episode),
``weights.npz`` (the final network), ``best.npz`` (the best network on the validation cases),
``validation.csv`` (one row per validation and mission), ``checkpoint.npz`` (everything needed
to continue bit-exactly), ``summary.json`` and ``timing.json`` (wall time: the one file that
is not a pure function of the command and its seed).

Whole files are written atomically (temporary file, fsync, rename). episodes.csv grows by
appending the rows finished since the last checkpoint; the checkpoint records how many bytes
of it are valid, and ``--resume`` cuts anything after that (rows written past a checkpoint
by a run that was then killed).

One run writes a folder at a time: ``lock`` holds the writer's pid while it runs; a second
writer is refused, naming that pid, and a lock left by a process that is gone is taken over.
``--force`` moves the previous run's files aside (``.replaced/``) and deletes them only once
the new run has saved its first checkpoint; a new run that fails before that puts them back.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import shutil
import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import yaml

from navrl.agent import weights as wfile
from navrl.atomic import append_at, atomic_save_npz, atomic_write_text, create_exclusive
from navrl.errors import RunDirError, WeightsError
from navrl.world.loader import parse_world, world_to_dict
from navrl.world.schema import World

CHECKPOINT_FORMAT = 3  # 3: episodes.csv is appended; the checkpoint holds its valid length
# the files a run writes, which --force clears before a new run starts
RUN_FILES = ("checkpoint.npz", "weights.npz", "best.npz", "episodes.csv", "validation.csv",
             "summary.json", "timing.json")
_INT_FIELDS = {"episode", "seed", "world", "steps", "waypoints_reached", "waypoints_total",
               "near_miss_steps", "updates", "env_steps", "cases"}
_TEXT_FIELDS = {"mission", "outcome"}


LOCK = "lock"
REPLACED = ".replaced"


def next_free_dir(base: Path) -> Path:
    """``base`` if it does not exist, else ``base-2``, ``base-3``, ...: created here (one
    atomic mkdir each), so two runs started together never pick the same folder."""
    base = Path(base)
    base.parent.mkdir(parents=True, exist_ok=True)
    i = 1
    while True:
        path = base if i == 1 else Path(f"{base}-{i}")
        try:
            path.mkdir()
            return path
        except FileExistsError:
            i += 1
        except OSError as e:
            raise RunDirError(f"{path}: cannot create the run folder ({e.strerror})") from e


@contextlib.contextmanager
def removed_if_left_empty(path: Path, existed: bool):
    """Run the body; if it fails and ``path``, a folder this run created (``existed`` False),
    holds nothing but its lock, remove it (a refused start leaves no empty run behind)."""
    try:
        yield
    except BaseException:
        path = Path(path)
        if not existed and path.is_dir():
            left = list(path.iterdir())
            if all(p.name == LOCK and p.is_file() for p in left):
                for p in left:
                    p.unlink(missing_ok=True)
                with contextlib.suppress(OSError):
                    path.rmdir()
        raise


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process: alive
        return True
    except OSError:
        return False
    return True


def world_diff(a: World, b: World) -> list[str]:
    """The dotted keys whose values differ between two worlds' settings."""
    def leaves(data, prefix=""):
        if isinstance(data, dict):
            out = {}
            for k, v in data.items():
                out.update(leaves(v, f"{prefix}.{k}" if prefix else str(k)))
            return out
        return {prefix: data}
    la, lb = leaves(world_to_dict(a)), leaves(world_to_dict(b))
    return sorted(k for k in la.keys() | lb.keys() if la.get(k) != lb.get(k))


def csv_lines(rows: list[dict], fields: list[str], header: bool) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=fields, lineterminator="\n")
    if header:
        w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


class RunDir:
    """The files of one run folder; every method names the file in its errors."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.locked = False
        self.replacing = False  # the previous run's files wait in .replaced/

    def file(self, name: str) -> Path:
        return self.path / name

    # ------------------------------------------------------------------ the lock
    def lock(self) -> None:
        """Hold the folder for this process; RunDirError when another live one holds it."""
        path = self.file(LOCK)
        for _ in range(3):
            if create_exclusive(path, f"{os.getpid()}\n".encode()):
                self.locked = True
                return
            try:
                pid = int(path.read_text().split()[0])
            except (OSError, ValueError, IndexError):
                pid = None  # being written, or garbage: judge it by its age below
            if pid == os.getpid():
                self.locked = True  # this process already holds it
                return
            if pid is not None and _alive(pid):
                raise RunDirError(f"{self.path}: in use by another navrl run (pid {pid}); "
                                  "wait for it to finish, or use another --out")
            path.unlink(missing_ok=True)  # left by a process that is gone: take it over
        raise RunDirError(f"{self.path}: cannot take the run folder's lock ({path})")

    def unlock(self) -> None:
        if self.locked:
            self.file(LOCK).unlink(missing_ok=True)
            self.locked = False

    # ------------------------------------------------------------------ opening
    def prepare(self, force: bool) -> None:
        """A folder for a new run, locked: refuses to overwrite a run without ``force``;
        with it, the previous run's files move aside until ``commit`` (or back, ``abandon``)."""
        p = self.path
        if p.exists() and not p.is_dir():
            raise RunDirError(f"{p}: exists and is not a folder")
        try:
            p.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise RunDirError(f"{p}: cannot create the run folder ({e.strerror})") from e
        self.lock()
        present = [q for q in p.iterdir() if q.name not in (LOCK, REPLACED)]
        if present and not force:
            self.unlock()
            raise RunDirError(f"{p}: run folder exists; use --resume to continue it, "
                              "--force to overwrite it, or another --out")
        if force and present:
            self._check_replaceable()
            self._move_aside()

    def _check_replaceable(self) -> None:
        """--force replaces a run's own files only: a folder (or a link, a pipe ...) where one
        of them belongs is not a run's, and the new run would delete it."""
        for name in RUN_FILES + ("config.yaml",):
            q = self.file(name)
            if q.is_symlink() or (q.exists() and not q.is_file()):
                what = "a folder" if q.is_dir() and not q.is_symlink() else "not a regular file"
                self.unlock()
                raise RunDirError(f"{q}: is {what}, not a file of a navrl run; --force replaces "
                                  "only a run's own files: move it away, or use another --out")

    def _move_aside(self) -> None:
        aside = self.file(REPLACED)
        try:
            if aside.exists():  # left by a forced run that died before its first checkpoint
                self._restore_from(aside)
            aside.mkdir()
            for name in RUN_FILES + ("config.yaml",):
                if self.file(name).exists():
                    os.replace(self.file(name), aside / name)
        except OSError as e:
            kept = "the previous run is unchanged"
            try:  # put back what was moved: the previous run stays as it was
                if aside.is_dir():
                    self._restore_from(aside)
            except OSError:  # what is left waits in .replaced/, where a later --force finds it
                kept = f"the previous run's files are in {aside}"
            self.unlock()
            raise RunDirError(f"{self.path}: cannot move the previous run aside "
                              f"({e.strerror}); {kept}") from e
        self.replacing = True

    def _restore_from(self, aside: Path) -> None:
        for q in aside.iterdir():
            os.replace(q, self.file(q.name))
        aside.rmdir()

    def commit(self) -> None:
        """The new run stands on its own (it has a checkpoint): drop the previous one's files."""
        if self.replacing:
            shutil.rmtree(self.file(REPLACED), ignore_errors=True)
            self.replacing = False

    @contextlib.contextmanager
    def held(self):
        """The body of a run: on failure the previous run goes back (abandon); the lock is
        released whatever happens."""
        try:
            yield
        except BaseException:
            self.abandon()
            raise
        finally:
            self.unlock()

    def abandon(self) -> None:
        """The new run failed before its first checkpoint: put the previous run back."""
        if self.replacing:
            try:
                for name in RUN_FILES + ("config.yaml",):
                    self.file(name).unlink(missing_ok=True)
                self._restore_from(self.file(REPLACED))
            except OSError:
                pass  # the previous files stay in .replaced/, where a later --force finds them
            self.replacing = False

    def stored_world(self, source: str | None = None) -> World:
        """The resolved world of the run being resumed (config.yaml), with ``source`` (default:
        the one it was trained from)."""
        ck, cfg = self.file("checkpoint.npz"), self.file("config.yaml")
        if not ck.is_file() or not cfg.is_file():
            raise RunDirError(f"{self.path}: nothing to resume (no checkpoint.npz and "
                              "config.yaml); start a new run without --resume")
        try:
            data = yaml.safe_load(cfg.read_text())
        except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
            raise RunDirError(f"{cfg}: unreadable ({' '.join(str(e).split())[:200]}); the run "
                              "folder was changed: start a new run") from None
        stored = parse_world(data, str(cfg))
        return replace(stored, source=source or stored.source)

    def write_config(self, world: World) -> None:
        atomic_write_text(self.file("config.yaml"),
                          yaml.safe_dump(world_to_dict(world), sort_keys=False))

    # ------------------------------------------------------------------ episodes.csv
    def append_rows(self, rows: list[dict], fields: list[str], valid_bytes: int) -> int:
        """Append ``rows`` to episodes.csv (with the header when it is new) after its first
        ``valid_bytes`` bytes; returns the new valid length."""
        text = csv_lines(rows, fields, header=valid_bytes == 0).encode()
        return append_at(self.file("episodes.csv"), valid_bytes, text)

    def rewrite_rows(self, rows: list[dict], fields: list[str]) -> int:
        """Replace episodes.csv with ``rows`` in the given order; returns its length."""
        text = csv_lines(rows, fields, header=True)
        atomic_write_text(self.file("episodes.csv"), text)
        return len(text.encode())

    def read_rows(self, valid_bytes: int, episodes: list[int]) -> list[dict]:
        """The rows of ``episodes`` (in that order) from episodes.csv's first ``valid_bytes``
        bytes, typed as the trainer made them: what the CSV writes reads back to the same
        value. Anything past ``valid_bytes`` came after the checkpoint and is ignored."""
        path = self.file("episodes.csv")
        try:
            with open(path, "rb") as fh:
                data = fh.read(valid_bytes)
            reader = csv.DictReader(io.StringIO(data.decode()))
            rows = {}
            for r in reader:
                row = {k: (int(v) if k in _INT_FIELDS else v if k in _TEXT_FIELDS
                           else float(v)) for k, v in r.items()}
                rows[row["episode"]] = row
            return [rows[e] for e in episodes]
        except KeyError as e:
            raise RunDirError(f"{path}: episode {e} of the checkpoint is missing; the run "
                              "folder was changed: start a new run without --resume") from None
        except (OSError, ValueError, TypeError, UnicodeDecodeError) as e:
            raise RunDirError(f"{path}: unreadable ({' '.join(str(e).split())}); the run "
                              "folder was changed: start a new run without --resume") from None

    def append_validation(self, rows: list[dict], fields: list[str]) -> None:
        """Add rows to validation.csv (small: rewritten whole)."""
        path = self.file("validation.csv")
        old = path.read_text() if path.exists() else csv_lines([], fields, header=True)
        atomic_write_text(path, old + csv_lines(rows, fields, header=False))

    def read_validation(self) -> str:
        path = self.file("validation.csv")
        return path.read_text() if path.exists() else ""

    def restore_validation(self, text: str) -> None:
        """Put validation.csv back as a checkpoint knew it (rows past it came after)."""
        if text:
            atomic_write_text(self.file("validation.csv"), text)
        else:
            self.file("validation.csv").unlink(missing_ok=True)

    # ------------------------------------------------------------------ checkpoint
    def save_checkpoint(self, arrays: dict[str, np.ndarray], meta: dict) -> None:
        arrays = dict(arrays)
        arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
        atomic_save_npz(self.file("checkpoint.npz"), arrays)

    def load_checkpoint(self) -> tuple[dict[str, np.ndarray], dict]:
        """(arrays, meta) of checkpoint.npz; one line naming the file if it is missing,
        truncated, corrupt or of another format."""
        path = self.file("checkpoint.npz")
        data = wfile.read_npz(path)
        try:
            meta = json.loads(data.pop("meta").tobytes().decode())
        except (ValueError, KeyError, UnicodeDecodeError) as e:
            raise WeightsError(str(path), f"unreadable checkpoint metadata ({e})") from None
        if not isinstance(meta, dict) or meta.get("format") != CHECKPOINT_FORMAT:
            got = meta.get("format") if isinstance(meta, dict) else None
            raise WeightsError(str(path), f"checkpoint format {got} is not supported (this "
                                          f"navrl reads {CHECKPOINT_FORMAT})")
        return data, meta

    def trained_from(self) -> str | None:
        """The world file the run was trained from (the checkpoint's ``world_source``), read
        without its arrays; None when the checkpoint cannot say (``load_checkpoint`` names the
        fault)."""
        try:
            with np.load(self.file("checkpoint.npz"), allow_pickle=False) as npz:
                meta = json.loads(npz["meta"].tobytes().decode())
            return str(meta["world_source"])
        except (OSError, EOFError, ValueError, KeyError, TypeError, UnicodeDecodeError,
                zipfile.BadZipFile):
            return None

    # ------------------------------------------------------------------ results
    def write_timing(self, elapsed: float, env_steps: int) -> None:
        timing = {"elapsed_s": round(elapsed, 3), "env_steps": env_steps,
                  "env_steps_per_s": round(env_steps / max(elapsed, 1e-9), 1)}
        atomic_write_text(self.file("timing.json"), json.dumps(timing, indent=2) + "\n")

    def read_elapsed(self) -> float:
        """The wall time a resumed run had already spent (0 when timing.json is unreadable:
        it is informative only)."""
        try:
            value = float(json.loads(self.file("timing.json").read_text())["elapsed_s"])
        except (OSError, ValueError, KeyError, TypeError):
            return 0.0
        return value if np.isfinite(value) and value >= 0 else 0.0

    def write_summary(self, summary: dict) -> None:
        atomic_write_text(self.file("summary.json"), json.dumps(summary, indent=2) + "\n")
