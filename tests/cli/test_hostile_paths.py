"""Hostile paths, a full disk, a full or closed stdout, empty and contradictory options, a
Ray runtime that does not start: one line each, never a traceback. Exit code 2 for input
the user can change, 1 for a failure of the machine (a full disk or stdout, Ray)."""

from __future__ import annotations

import errno
import json
import os
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest
import yaml
from support import WORLDS, run_navrl

from navrl.cli import common

TINY = str(WORLDS / "tiny.yaml")
LONG = "x" * 4096  # past PATH_MAX (4,096 bytes with its NUL) and NAME_MAX (255)


def navrl(*args: str, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "navrl.cli", *args], timeout=120, **kwargs)


def run_main(capsys, monkeypatch, *args: str) -> tuple[int, str, str]:
    """``navrl ARGS`` in-process, its signal handlers left alone: (exit code, stdout, stderr)."""
    monkeypatch.setattr(common.StopFlag, "install", lambda self: None)
    return run_navrl(list(args), capsys)


def one_error_line(err: str, *fragments: str) -> str:
    lines = err.splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("error: "), err
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])
    return lines[0]


def usage_error(err: str, *fragments: str) -> None:
    """click's refusal: a usage line, then exactly one Error: line naming the problem."""
    errors = [line for line in err.splitlines() if line.startswith("Error:")]
    assert len(errors) == 1 and "Traceback" not in err, err
    for fragment in fragments:
        assert fragment in errors[0], (fragment, errors[0])


# --------------------------------------------------------------------- names past the limit
def long_argv(tmp_path, command: str) -> list[str]:
    run = tmp_path / "run"
    run.mkdir(exist_ok=True)
    (run / "episodes.csv").write_text("episode,total_reward,outcome\n1,0.5,success\n")
    return {"check": ["check", LONG],
            "train --out": ["train", TINY, "--episodes", "1", "--out", LONG],
            "train --out inside": ["train", TINY, "--episodes", "1", "--out",
                                   str(tmp_path / LONG)],
            "eval --csv": ["eval", TINY, "--policy", "goal", "--episodes", "1", "--csv", LONG],
            "eval --weights": ["eval", TINY, "--weights", LONG],
            "render --out": ["render", TINY, "--policy", "goal", "--steps", "1", "--out", LONG],
            "plot --out": ["plot", str(run), "--out", LONG + ".png"],
            "plot RUN": ["plot", LONG, "--out", str(tmp_path / "p.png")]}[command]


@pytest.mark.parametrize("command", ["check", "train --out", "train --out inside", "eval --csv",
                                     "eval --weights", "render --out", "plot --out", "plot RUN"])
def test_a_name_past_the_system_limit_is_one_line_with_the_path_cut(tmp_path, capsys,
                                                                   monkeypatch, command):
    if command.startswith("plot"):
        pytest.importorskip("matplotlib")
    monkeypatch.chdir(tmp_path)
    code, _, err = run_main(capsys, monkeypatch, *long_argv(tmp_path, command))
    assert code == 2
    line = one_error_line(err, "File name too long")
    assert len(line) < 600  # the 4,096-character name is cut, so the reason stays in view
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # nothing left behind


def test_a_name_near_the_limit_is_written(tmp_path, capsys):
    """A 250-byte name is a valid name: its temporary file's name must fit NAME_MAX too."""
    target = tmp_path / ("y" * 250)
    code, _, err = run_navrl(["eval", TINY, "--policy", "goal", "--episodes", "2", "--csv",
                              str(target)], capsys)
    assert code == 0, err
    assert target.read_text().startswith("case,policy,")
    assert [p.name for p in tmp_path.iterdir()] == [target.name]


# --------------------------------------------------------------------- a full disk
@pytest.fixture
def small_disk(tmp_path):
    """A 2 MB tmpfs, to be filled: a real ENOSPC from the kernel, wherever navrl writes."""
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs needs root (the writes' failures are also "
                    "simulated in tests/test_hardening.py)")
    disk = tmp_path / "disk"
    disk.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(disk)],
                          capture_output=True, text=True)
    if done.returncode:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
    yield disk
    subprocess.run(["umount", "-l", str(disk)], check=False)


def fill(disk: Path, leave: int) -> None:
    """Take all the free space of ``disk`` but ``leave`` bytes."""
    with open(disk / "filler", "ab", buffering=0) as fh:  # unbuffered: nothing left to flush
        while True:
            st = os.statvfs(disk)
            free = st.f_bavail * st.f_frsize - leave
            if free <= 0:
                return
            try:
                fh.write(b"\0" * min(free, 1 << 20))
            except OSError as e:
                assert e.errno == errno.ENOSPC
                return


def files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


TRAIN = ["train", TINY, "--episodes", "6", "--checkpoint-every", "2", "-q"]


def test_a_new_run_on_a_full_disk_is_one_line_exit_1_and_leaves_nothing(small_disk, capsys,
                                                                       monkeypatch):
    fill(small_disk, 0)
    code, _, err = run_main(capsys, monkeypatch, *TRAIN, "--out", str(small_disk / "R"))
    assert code == 1
    one_error_line(err, "No space left on device", "free some space")
    assert sorted(p.name for p in small_disk.iterdir()) == ["filler"]


@pytest.mark.parametrize("leave_kb", [0, 4, 8, 16])
def test_force_on_a_full_disk_keeps_the_previous_run(small_disk, capsys, monkeypatch,
                                                     leave_kb):
    """Wherever the new run's writes fail (the lock, config.yaml, episodes.csv, the first
    checkpoint), the previous run's files stand as they were, with nothing beside them."""
    out = small_disk / "R"
    code, _, err = run_main(capsys, monkeypatch, *TRAIN, "--out", str(out))
    assert code == 0, err
    before = files(out)
    fill(small_disk, leave_kb * 1024)
    code, _, err = run_main(capsys, monkeypatch, *TRAIN, "--seed", "5", "--out", str(out),
                            "--force")
    assert code == 1, err
    one_error_line(err, "No space left on device")
    assert sorted(p.name for p in out.iterdir()) == sorted(before)  # no .tmp, lock, .replaced
    assert files(out) == before


def test_eval_csv_on_a_full_disk_keeps_the_previous_file(small_disk, capsys):
    target = small_disk / "e.csv"
    target.write_text("previous\n")
    fill(small_disk, 0)
    code, _, err = run_navrl(["eval", TINY, "--policy", "goal", "--episodes", "200", "--csv",
                              str(target)], capsys)
    assert code == 1
    one_error_line(err, f"{target}: cannot write (No space left on device); the previous file "
                        "is unchanged")
    assert target.read_text() == "previous\n"
    assert sorted(p.name for p in small_disk.iterdir()) == ["e.csv", "filler"]


# --------------------------------------------------------------------- the default run folder
def test_a_read_only_working_folder_without_out_is_one_line(tmp_path, capsys, monkeypatch):
    """(Simulated: root writes anywhere, so the kernel's refusal is what mkdir raises.)"""
    real = os.mkdir

    def mkdir(path, *args, **kwargs):
        if os.path.basename(os.fspath(path)) == "runs":
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), os.fspath(path))
        return real(path, *args, **kwargs)

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(os, "mkdir", mkdir)
    code, _, err = run_main(capsys, monkeypatch, "train", TINY, "--episodes", "1", "-q")
    assert code == 2
    one_error_line(err, "runs: cannot create the folder for runs (Read-only file system)",
                   "--out")


def test_a_file_named_runs_is_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "runs").write_text("not a folder\n")
    code, _, err = run_main(capsys, monkeypatch, "train", TINY, "--episodes", "1", "-q")
    assert code == 2
    one_error_line(err, "runs: cannot create the folder for runs (exists and is not a folder)")
    assert (tmp_path / "runs").read_text() == "not a folder\n"


def test_resume_where_config_yaml_is_a_folder_says_so(tmp_path, capsys, monkeypatch):
    out = tmp_path / "R"
    out.mkdir()
    (out / "checkpoint.npz").write_bytes(b"")
    (out / "config.yaml").mkdir()
    code, _, err = run_main(capsys, monkeypatch, "train", "--out", str(out), "--resume")
    assert code == 2
    one_error_line(err, f"{out / 'config.yaml'}: is a folder, not a file of a navrl run")


def test_a_checkpoint_format_that_is_a_string_says_so(tmp_path):
    from navrl.errors import WeightsError
    from navrl.run.rundir import CHECKPOINT_FORMAT, RunDir

    meta = json.dumps({"format": str(CHECKPOINT_FORMAT)}).encode()
    np.savez(tmp_path / "checkpoint.npz", meta=np.frombuffer(meta, np.uint8))
    with pytest.raises(WeightsError) as info:
        RunDir(tmp_path).load_checkpoint()
    assert f"format '{CHECKPOINT_FORMAT}' is not an integer format number" in str(info.value)


# --------------------------------------------------------------------- world files
@pytest.mark.parametrize("key, value, expected", [
    ("train.episodes", "9" * 5000, "must be an integer below 2^63 in size (got an integer of "
                                   "5000 digits)"),
    ("train.seed", "-" + "9" * 5000, "must be an integer below 2^63 in size (got an integer "
                                     "of 5000 digits)"),
    ("arena.width", "1_" + "0" * 5000, "must be a finite number; an integer of 5001 digits is "
                                       "too large for a float"),
])
def test_an_integer_past_pythons_digit_limit_names_the_file_and_key(tmp_path, capsys, key,
                                                                    value, expected):
    """Python refuses to read a decimal integer of more than 4,300 digits; the message must
    still name the file and the key, like any other value too large for its field."""
    data = yaml.safe_load(Path(TINY).read_text())
    section, name = key.split(".")
    data.setdefault(section, {})[name] = "PLACEHOLDER"
    world = tmp_path / "w.yaml"
    world.write_text(yaml.safe_dump(data).replace("PLACEHOLDER", value))
    code, _, err = run_navrl(["check", str(world)], capsys)
    assert code == 2
    one_error_line(err, f"{world}: {key}: {expected}")
    code, _, err = run_navrl(["eval", TINY, "--episodes", "1", "--policy", "goal", "--set",
                              f"{key}={value}"], capsys)
    assert code == 2
    one_error_line(err, f"--set: {key}: {expected}")


def test_check_quotes_control_characters_in_a_file_name(tmp_path, capsys):
    named = tmp_path / "a\nb\x1b[31m.yaml"
    named.write_text(Path(TINY).read_text())
    code, out, _ = run_navrl(["check", str(named)], capsys)
    assert code == 0
    first = out.splitlines()[0]
    assert first == f"{tmp_path}/a\\nb\\x1b[31m.yaml: ok"
    assert out.splitlines()[1].startswith("  arena ")  # the name did not break the line


# --------------------------------------------------------------------- options
@pytest.mark.parametrize("argv, option", [
    (["eval", TINY, "--weights", ""], "--weights"),
    (["eval", TINY, "--policy", "goal", "--episodes", "1", "--csv", ""], "--csv"),
    (["render", TINY, "--policy", "goal", "--steps", "1", "--out", ""], "--out"),
    (["plot", "run", "--out", ""], "--out"),
    (["train", TINY, "--episodes", "1", "--init", ""], "--init"),
    (["train", TINY, "--episodes", "1", "--out", ""], "--out"),
    (["sweep", "smoke", "--episodes", "1", "--cases", "1", "--out", ""], "--out"),
], ids=["eval --weights", "eval --csv", "render --out", "plot --out", "train --init",
        "train --out", "sweep --out"])
def test_an_empty_path_is_refused(tmp_path, capsys, monkeypatch, argv, option):
    monkeypatch.chdir(tmp_path)
    code, out, err = run_main(capsys, monkeypatch, *argv)
    assert code == 2
    usage_error(err, option, "an empty value names no file")
    assert list(tmp_path.iterdir()) == []  # nothing trained or written anywhere


@pytest.mark.parametrize("flags, named", [
    (["--episodes", "3", "--steps", "100"], ("--episodes", "--steps")),
    (["--resume", "--force"], ("--resume", "--force")),
    (["--resume", "--init", "a-paper"], ("--resume", "--init")),
], ids=["episodes-and-steps", "resume-and-force", "resume-and-init"])
def test_contradictory_train_flags_are_refused(tmp_path, capsys, monkeypatch, flags, named):
    out = tmp_path / "R"
    code, _, err = run_main(capsys, monkeypatch, "train", TINY, "--out", str(out), *flags)
    assert code == 2
    usage_error(err, *named)
    assert not out.exists()


def test_plot_window_past_int64_is_refused(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    run = tmp_path / "run"
    run.mkdir()
    (run / "episodes.csv").write_text("episode,total_reward,outcome\n1,0.5,success\n")
    code, _, err = run_navrl(["plot", str(run), "--out", str(tmp_path / "p.png"), "--window",
                              "99999999999999999999"], capsys)
    assert code == 2
    usage_error(err, "--window")
    assert not (tmp_path / "p.png").exists()


def test_a_window_longer_than_the_run_is_the_whole_run():
    """The rolling rate over more episodes than the run has is the running mean."""
    from navrl.run.plot import rolling_rate

    hits = np.array([1, 0, 0, 1, 1, 0, 1], bool)
    running = np.cumsum(hits) / np.arange(1, hits.size + 1)
    np.testing.assert_array_equal(rolling_rate(hits, 2**63 - 1), running)
    np.testing.assert_array_equal(rolling_rate(hits, 10**30), running)


# --------------------------------------------------------------------- stdout
@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full (Linux)")
@pytest.mark.parametrize("argv", [
    ["worlds"],
    ["eval", TINY, "--policy", "goal", "--episodes", "2"],
    ["render", TINY, "--policy", "goal", "--steps", "3"],
    ["eval", TINY, "--policy", "goal", "--episodes", "2", "--csv", "-"],
    ["train", TINY, "--episodes", "2", "--out", "R"],
], ids=["worlds", "eval", "render", "eval --csv -", "train"])
def test_a_full_stdout_is_one_line_and_exit_1(tmp_path, argv):
    with open("/dev/full", "w") as full:
        proc = navrl(*argv, stdout=full, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    assert proc.returncode == 1
    assert proc.stderr.splitlines()[-1] == ("error: cannot write to standard output (No space "
                                            "left on device)")
    assert "Traceback" not in proc.stderr


def test_a_closed_pipe_ends_quietly(tmp_path):
    """`navrl eval --csv - | head -0`: no traceback, no message, and no file named "-"."""
    proc = subprocess.Popen([sys.executable, "-m", "navrl.cli", "eval", TINY, "--policy", "goal",
                             "--episodes", "300", "--csv", "-"], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1
    assert err == b""
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------- Ray
def test_a_ray_runtime_that_does_not_start_is_one_line_naming_the_way_out(tmp_path, capsys,
                                                                          monkeypatch):
    """Whatever Ray raises while starting (here a RuntimeError, as on a loaded machine whose
    GCS does not come up in time), one line: the cause, and local processes instead."""
    fake = types.ModuleType("ray")
    fake.is_initialized = lambda: False
    fake.shutdown = lambda: None

    def init(**kwargs):
        raise RuntimeError("Failed to start the GCS server.\nCheck /tmp/ray/session_latest")

    fake.init = init
    monkeypatch.setitem(sys.modules, "ray", fake)
    code, _, err = run_main(capsys, monkeypatch, "sweep", "smoke", "--out", str(tmp_path / "o"),
                            "--episodes", "1", "--cases", "1", "--ray", "local", "-q")
    assert code == 1
    one_error_line(err, "--ray local: the Ray runtime did not start (RuntimeError: Failed to "
                        "start the GCS server. Check /tmp/ray/session_latest)", "drop --ray",
                   "--jobs")
