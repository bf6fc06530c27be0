"""What stands at an output path is respected: a symlink is written through to its target
(atomically, beside the target), ``-`` is standard output, a FIFO or a character device is
streamed to, and anything else that is not a regular file is refused in one line. Every
device here is reached through a link in the test's own folder, so no test can replace a
node of /dev."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from support import WORLDS, run_navrl

TINY = str(WORLDS / "tiny.yaml")
EVAL = ["eval", TINY, "--policy", "goal", "--episodes", "3"]
RENDER = ["render", TINY, "--policy", "goal", "--steps", "4"]


def reference(tmp_path, capsys, argv: list[str], option: str, name: str) -> bytes:
    """The bytes the command writes to a plain new file: what every other target must get."""
    ref = tmp_path / "reference" / name
    ref.parent.mkdir(exist_ok=True)
    code, _, err = run_navrl(argv + [option, str(ref)], capsys)
    assert code == 0, err
    return ref.read_bytes()


def no_temporary_files(*folders: Path) -> None:
    for folder in folders:
        assert not [p.name for p in folder.iterdir() if p.name.endswith(".tmp")]


def make_run(folder: Path) -> Path:
    """A run folder as far as `navrl plot` reads it: episodes.csv with its three columns."""
    folder.mkdir()
    rows = ["episode,total_reward,outcome,mission"] + [
        f"{i},{(-1) ** i * i / 3:.3f},{'success' if i % 3 else 'collision'},A"
        for i in range(1, 31)]
    (folder / "episodes.csv").write_text("\n".join(rows) + "\n")
    return folder


def commands(tmp_path):
    run = str(make_run(tmp_path / "run"))
    return {"eval --csv": (EVAL, "--csv", "e.csv"),
            "render --out text": (RENDER, "--out", "f.txt"),
            "render --out png": (RENDER, "--out", "f.png"),
            "plot --out": (["plot", run], "--out", "p.png")}


@pytest.mark.parametrize("command", ["eval --csv", "render --out text", "render --out png",
                                     "plot --out"])
def test_a_symlink_is_written_through_to_its_target(tmp_path, capsys, command):
    """The link stays a link and its target, in another folder, gets what a plain file would:
    the temporary file went beside the target (a rename cannot cross folders otherwise)."""
    argv, option, name = commands(tmp_path)[command]
    if "png" in name:
        pytest.importorskip("matplotlib")
    expected = reference(tmp_path, capsys, argv, option, name)
    real = tmp_path / "real"
    real.mkdir()
    target = real / name
    target.write_bytes(b"previous")
    links = tmp_path / "links"
    links.mkdir()
    link = links / name
    link.symlink_to(target)
    code, _, err = run_navrl(argv + [option, str(link)], capsys)
    assert code == 0, err
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert target.read_bytes() == expected
    no_temporary_files(real, links)


def test_a_dangling_symlink_creates_its_target(tmp_path, capsys):
    expected = reference(tmp_path, capsys, EVAL, "--csv", "e.csv")
    link = tmp_path / "link.csv"
    link.symlink_to(tmp_path / "new.csv")
    code, _, err = run_navrl(EVAL + ["--csv", str(link)], capsys)
    assert code == 0, err
    assert link.is_symlink() and (tmp_path / "new.csv").read_bytes() == expected


def test_a_loop_of_links_is_one_line(tmp_path, capsys):
    (tmp_path / "a.csv").symlink_to(tmp_path / "b.csv")
    (tmp_path / "b.csv").symlink_to(tmp_path / "a.csv")
    code, out, err = run_navrl(EVAL + ["--csv", str(tmp_path / "a.csv")], capsys)
    assert code == 2 and len(err.splitlines()) == 1, err
    assert err.startswith(f"error: {tmp_path / 'a.csv'}: cannot write (")
    assert (tmp_path / "a.csv").is_symlink() and (tmp_path / "b.csv").is_symlink()


@pytest.mark.parametrize("command, option", [(EVAL, "--csv"), (RENDER, "--out")],
                         ids=["eval --csv -", "render --out -"])
def test_dash_is_standard_output(tmp_path, capsys, monkeypatch, command, option):
    """``-`` writes to stdout the bytes a file gets (and no file named "-"); eval's table goes
    to stderr then, so stdout is the CSV alone."""
    expected = reference(tmp_path, capsys, command, option, "x.txt")
    monkeypatch.chdir(tmp_path)
    code, out, err = run_navrl(command + [option, "-"], capsys)
    assert code == 0, err
    assert out.encode() == expected
    assert not os.path.lexists(tmp_path / "-")
    if command is EVAL:
        assert "success [95% CI]" in err


def test_csv_to_stdout_with_json_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run_navrl(EVAL + ["--csv", "-", "--json"], capsys)
    assert code == 2 and out == ""
    assert [line for line in err.splitlines() if line.startswith("Error:")] == [
        "Error: --csv to standard output and --json would share it: give --csv a file"]
    assert not os.path.lexists(tmp_path / "-")


@contextmanager
def fifo_reader(fifo: Path, limit: int | None = None) -> Iterator[list[bytes]]:
    """A reader of ``fifo``, open before the command starts (so there is one when it opens
    the FIFO), reading to the end, or ``limit`` bytes and then closing it. A writer of the
    test's own holds the FIFO open meanwhile (else the reader would see its end at once);
    what was read is in the list once the block ends."""
    fd = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)
    held = os.open(fifo, os.O_WRONLY | os.O_NONBLOCK)
    os.set_blocking(fd, True)
    got: list[bytes] = []

    def read():
        with os.fdopen(fd, "rb") as fh:
            got.append(fh.read() if limit is None else fh.read(limit))

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        yield got
    finally:
        os.close(held)
        reader.join(60)


def test_a_fifo_is_streamed_to_and_stays_a_fifo(tmp_path, capsys):
    expected = reference(tmp_path, capsys, EVAL, "--csv", "e.csv")
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with fifo_reader(fifo) as got:
        code, _, err = run_navrl(EVAL + ["--csv", str(fifo)], capsys)
    assert code == 0, err
    assert got == [expected]
    assert fifo.is_fifo()


def test_a_fifo_whose_reader_leaves_is_one_line(tmp_path, capsys):
    """The reader takes 10 bytes and closes: more than a pipe holds (64 KiB) is still to be
    written, so the write fails, and says so (not taken for a closed stdout, which ends
    quietly)."""
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with fifo_reader(fifo, limit=10) as got:
        code, _, err = run_navrl(["eval", TINY, "--policy", "goal", "--episodes", "600",
                                  "--csv", str(fifo)], capsys)
    assert code == 1
    assert err.splitlines() == [f"error: {fifo}: cannot write (its reader closed it); what was "
                                "written before stays written"]
    assert got == [b"case,polic"]


def test_a_fifo_nobody_reads_is_refused_at_once(tmp_path, capsys):
    """Opening it for writing would wait for a reader for good: refused instead."""
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    code, _, err = run_navrl(EVAL + ["--csv", str(fifo)], capsys)
    assert code == 2 and len(err.splitlines()) == 1, err
    assert err.startswith(f"error: {fifo}: cannot write (no process reads from this FIFO)")
    assert fifo.is_fifo()


def test_a_character_device_is_written_to_not_replaced(tmp_path, capsys):
    link = tmp_path / "null"
    link.symlink_to(os.devnull)
    code, _, err = run_navrl(EVAL + ["--csv", str(link)], capsys)
    assert code == 0, err
    assert link.is_symlink() and Path(os.devnull).is_char_device()


def test_a_socket_is_refused_in_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a short relative name: AF_UNIX paths are limited to ~100
    with socket.socket(socket.AF_UNIX) as sock:
        sock.bind("s")
        code, _, err = run_navrl(EVAL + ["--csv", "s"], capsys)
    assert code == 2 and len(err.splitlines()) == 1, err
    assert err.startswith("error: s: cannot write (it is a socket, not a regular file)")
    assert (tmp_path / "s").is_socket()


@pytest.mark.skipif(not Path("/proc/self/fd/1").exists(), reason="needs /proc (Linux)")
def test_a_link_to_this_process_stdout_writes_stdout(tmp_path):
    """As /dev/stdout does (a link to /proc/self/fd/1), here through a link of the test's own,
    in a child whose stdout is a pipe: the CSV arrives there, the link stays."""
    expected = subprocess.run([sys.executable, "-m", "navrl.cli", *EVAL, "--csv", "-"],
                              capture_output=True, timeout=120).stdout
    link = tmp_path / "stdout"
    link.symlink_to("/proc/self/fd/1")
    proc = subprocess.run([sys.executable, "-m", "navrl.cli", *EVAL, "--csv", str(link)],
                          capture_output=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == expected and expected.startswith(b"case,policy,")
    assert link.is_symlink()
