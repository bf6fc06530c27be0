"""What a run leaves when it is killed (-9, the OOM killer) or when its files are changed under
it: the next command in the folder clears it and says so; episodes.csv is never left padded
with NUL bytes or cut."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import pytest
from support import WORLDS, run_navrl, small_room

from navrl.atomic import temporary_of
from navrl.run.train import Trainer

TINY_FILE = str(WORLDS / "tiny.yaml")
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}


def tiny(**over):
    return small_room(**over)


# --------------------------------------------------------------------------- episodes.csv
def change(path, how: str) -> None:
    size = path.stat().st_size
    if how == "deleted":
        path.unlink()
    elif how == "truncated":
        path.write_bytes(b"")  # the same file, emptied
    elif how == "shortened":
        os.truncate(path, size // 2)
    else:  # another, longer file renamed over it (an editor's save)
        other = path.with_name("other.csv")
        other.write_bytes(b"x" * (size + 100))
        os.replace(other, path)


@pytest.mark.parametrize("how", ["deleted", "truncated", "shortened", "replaced"])
@pytest.mark.parametrize("worlds", [1, 3])
def test_episodes_csv_changed_during_a_run_is_written_again_whole(tmp_path, capsys, how,
                                                                   worlds):
    world = tiny(**{"train.worlds": worlds})
    Trainer(world, tmp_path / "alone").run()
    expected = (tmp_path / "alone" / "episodes.csv").read_bytes()
    out = tmp_path / "run"
    trainer = Trainer(world, out)

    def meddle(progress):  # between the checkpoints after episodes 2 and 4
        if progress.episodes_done >= 3 and not meddle.done:
            meddle.done = True
            change(out / "episodes.csv", how)
    meddle.done = False
    trainer.callback = meddle
    capsys.readouterr()
    trainer.run()
    assert meddle.done
    assert (out / "episodes.csv").read_bytes() == expected  # whole, as if never touched
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"note: {out / 'episodes.csv'}: "), err


def test_a_run_interrupted_after_episodes_csv_was_deleted_resumes_to_the_same_file(tmp_path):
    world = tiny(**{"train.worlds": 3})
    Trainer(world, tmp_path / "alone").run()
    out = tmp_path / "run"
    trainer = Trainer(world, out, should_stop=lambda: len(trainer.rows) >= 5)

    def delete_once(progress):
        if progress.episodes_done >= 3 and (out / "episodes.csv").exists() and \
                not delete_once.done:
            delete_once.done = True
            (out / "episodes.csv").unlink()
    delete_once.done = False
    trainer.callback = delete_once
    assert trainer.run().interrupted and delete_once.done
    assert b"\0" not in (out / "episodes.csv").read_bytes()
    Trainer(world, out, resume=True).run()
    assert (out / "episodes.csv").read_bytes() == \
        (tmp_path / "alone" / "episodes.csv").read_bytes()


# --------------------------------------------------------------------------- killed runs
# navrl's CLI in a process that kills itself (SIGKILL: no clean-up runs) when ``where`` is
# first called with arguments for which ``when`` holds
KILLED = """
import os, signal, sys, shutil
import navrl.run.rundir
from navrl.cli import main
owner, name = {where}
real = getattr(owner, name)
def die(*a, **k):
    if {when}:
        os.kill(os.getpid(), signal.SIGKILL)
    return real(*a, **k)
setattr(owner, name, die)
main(sys.argv[1:])
"""


def killed(where: str, when: str, *argv: str) -> None:
    proc = subprocess.run([sys.executable, "-c", KILLED.format(where=where, when=when), *argv],
                          env=ENV, capture_output=True, text=True, timeout=120)
    assert proc.returncode == -9, proc.stderr


BEFORE_FIRST_CHECKPOINT = ("navrl.run.rundir.RunDir, 'save_checkpoint'", "True")
RENAMING_CHECKPOINT = ("os, 'replace'", "os.path.basename(a[1]) == 'checkpoint.npz'")
MOVING_ASIDE = ("os, 'replace'",
                "'.replacing' in str(a[1]) and str(a[1]).endswith('episodes.csv')")
DROPPING = ("shutil, 'rmtree'", "str(a[0]).endswith('.discarded')")
NEW_RUN = ["train", TINY_FILE, "--episodes", "4", "--seed", "9", "--checkpoint-every", "2",
           "-q"]


def files(folder) -> dict[str, bytes]:
    """A run folder's files (not its lock, nor what varies by the clock)."""
    return {p.name: p.read_bytes() for p in folder.iterdir()
            if p.name not in ("lock", "timing.json")}


@pytest.fixture(scope="module")
def previous(tmp_path_factory):
    """A finished run of 2 episodes, trained once for the module."""
    out = tmp_path_factory.mktemp("previous") / "r"
    proc = subprocess.run([sys.executable, "-m", "navrl.cli", "train", TINY_FILE, "--episodes",
                           "2", "--checkpoint-every", "1", "--out", str(out), "-q"], env=ENV,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return out


@pytest.fixture
def copy(previous, tmp_path):
    out = tmp_path / "r"
    shutil.copytree(previous, out)
    return out


def temporary(folder) -> list[str]:
    return [n for n in os.listdir(folder) if temporary_of(n)]


def test_temporary_files_of_killed_writes_do_not_pile_up(copy):
    for _ in range(3):  # killed as it renames its checkpoint into place: the whole file stays
        killed(*RENAMING_CHECKPOINT, "train", "--out", str(copy), "--resume", "-q")
        assert len(temporary(copy)) == 1  # each start cleared the one before it


@pytest.mark.parametrize("then", ["resume", "force", "eval"])
def test_the_next_command_removes_a_killed_writes_temporary_file_and_says_so(copy, capsys,
                                                                             then):
    mine = [".notes.tmp", "x.tmp", ".mine.abcdefgh.tmp"]  # not navrl's: they stay
    for name in mine:
        (copy / name).write_text("mine\n")
    killed(*RENAMING_CHECKPOINT, "train", "--out", str(copy), "--resume", "-q")
    left = [n for n in temporary(copy) if n not in mine]
    assert len(left) == 1 and temporary_of(left[0]) == "checkpoint.npz"
    argv = {"resume": ["train", "--out", str(copy), "--resume", "-q"],
            "force": ["train", TINY_FILE, "--episodes", "2", "--out", str(copy), "--force",
                      "-q"],
            "eval": ["eval", TINY_FILE, "--weights", str(copy / "weights.npz"), "--episodes",
                     "2"]}[then]
    code, _, err = run_navrl(argv, capsys)
    assert code == 0, err
    assert not (copy / left[0]).exists()
    assert all((copy / n).read_text() == "mine\n" for n in mine)
    assert f"note: {copy}: removed 1 temporary file left by a run that was killed " \
           f"({left[0]})" in err.splitlines(), err


@pytest.fixture
def killed_force(copy):
    """``copy`` after a --force run over it was killed before its first checkpoint."""
    killed(*BEFORE_FIRST_CHECKPOINT, *NEW_RUN, "--out", str(copy), "--force")
    assert (copy / ".replaced" / "weights.npz").is_file()  # the previous run, aside
    return copy


@pytest.mark.parametrize("then", ["eval", "resume", "train", "render"])
def test_a_force_run_killed_before_its_first_checkpoint_is_undone_by_the_next_command(
        previous, killed_force, capsys, tmp_path, then):
    out = killed_force
    argv = {"eval": ["eval", TINY_FILE, "--weights", str(out / "weights.npz"), "--episodes",
                     "2"],
            "render": ["render", TINY_FILE, "--weights", str(out / "weights.npz"), "--out",
                       str(tmp_path / "case.png")],
            "resume": ["train", "--out", str(out), "--resume", "-q"],
            "train": ["train", TINY_FILE, "--episodes", "2", "--out", str(out), "-q"]}[then]
    code, _, err = run_navrl(argv, capsys)
    # it had written its config.yaml and the rows of its first checkpoint
    note = f"note: {out}: put back the previous run from .replaced/ (a --force run ended " \
           "before its first checkpoint; removed its episodes.csv, config.yaml)"
    assert err.splitlines()[0] == note, err
    if then == "train":  # the previous run is back: a new run into it needs --force
        assert code == 2 and "run folder exists" in err.splitlines()[-1], err
    else:
        assert code == 0, err
    assert files(out) == files(previous)  # the previous run, byte for byte


def test_a_force_run_killed_while_moving_the_previous_run_aside_is_undone(previous, copy,
                                                                           capsys):
    killed(*MOVING_ASIDE, *NEW_RUN, "--out", str(copy), "--force")
    assert not (copy / "weights.npz").exists()  # moved, with episodes.csv not yet
    code, _, err = run_navrl(["eval", TINY_FILE, "--weights", str(copy / "weights.npz"),
                              "--episodes", "2"], capsys)
    assert code == 0, err
    assert f"note: {copy}: put back the previous run's files from .replacing/" in err
    assert files(copy) == files(previous)


def test_a_force_run_killed_while_dropping_the_previous_run_is_finished_by_the_next(
        copy, capsys, tmp_path):
    code, _, err = run_navrl(NEW_RUN + ["--out", str(tmp_path / "alone")], capsys)
    assert code == 0, err
    killed(*DROPPING, *NEW_RUN, "--out", str(copy), "--force")
    assert (copy / ".discarded").is_dir() and (copy / "checkpoint.npz").is_file()
    code, _, err = run_navrl(["train", "--out", str(copy), "--resume", "-q"], capsys)
    assert code == 0, err
    assert f"note: {copy}: removed {copy / '.discarded'}" in err
    assert not (copy / ".discarded").exists()
    # the new run, resumed from its first checkpoint, is the run that was never killed
    assert files(copy) == files(tmp_path / "alone")
