"""Run folders that --resume or --force cannot use: a broken config.yaml or timing.json, a read-only
folder, a folder where weights.npz belongs. One line naming the file, exit 2, nothing lost."""

from __future__ import annotations

import os
import shutil

import pytest
from support import WORLDS, run_navrl

from navrl.cli import common
from navrl.errors import OutputError
from navrl.run import folderlock

TINY = str(WORLDS / "tiny.yaml")


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A run folder of 2 episodes, trained once for the module."""
    out = tmp_path_factory.mktemp("trained") / "r"
    from navrl.cli import main

    with pytest.MonkeyPatch.context() as mp, pytest.raises(SystemExit) as exc:
        mp.setattr(common.StopFlag, "install", lambda self: None)
        main(["train", TINY, "--episodes", "2", "--checkpoint-every", "1", "--out", str(out),
              "-q"])
    assert exc.value.code in (0, None)
    return out


@pytest.fixture
def finished(trained, tmp_path, monkeypatch):
    """A copy of the trained run folder, for one test to break."""
    monkeypatch.setattr(common.StopFlag, "install", lambda self: None)
    out = tmp_path / "r"
    shutil.copytree(trained, out)
    return out


def snapshot(folder):
    return {p.name: (p.read_bytes() if p.is_file() else "dir") for p in folder.iterdir()
            if p.name != "lock"}


def one_line(code, err, *fragments):
    assert code == 2
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    for f in fragments:
        assert f in err, err


@pytest.mark.parametrize("text", ["a: [\n", "arena: 5\n", b"\xff\xfe", "- 1\n- 2\n", ""],
                         ids=["yaml", "shape", "utf8", "list", "empty"])
def test_resume_with_a_broken_config_yaml_names_it(finished, capsys, text):
    cfg = finished / "config.yaml"
    cfg.write_bytes(text if isinstance(text, bytes) else text.encode())
    code, _, err = run_navrl(["train", "--out", str(finished), "--resume", "-q"], capsys)
    one_line(code, err, str(cfg))


@pytest.mark.parametrize("text", ["{bad", "[1, 2]", '{"elapsed_s": "x"}', b"\xff"],
                         ids=["json", "list", "type", "utf8"])
def test_resume_with_a_broken_timing_json_is_no_traceback(finished, capsys, text):
    (finished / "timing.json").write_bytes(text if isinstance(text, bytes) else text.encode())
    code, _, err = run_navrl(["train", "--out", str(finished), "--resume", "-q"], capsys)
    assert "Traceback" not in err
    assert code == 0 or (code == 2 and "timing.json" in err and len(err.splitlines()) == 1), err


@pytest.mark.parametrize("name", ["weights.npz", "episodes.csv", "config.yaml"])
def test_force_where_a_run_file_is_a_folder_is_refused_and_keeps_it(finished, capsys, name):
    target = finished / name
    target.unlink()
    target.mkdir()
    (target / "keep.txt").write_text("mine\n")
    before = snapshot(finished)
    code, _, err = run_navrl(["train", TINY, "--episodes", "2", "--out", str(finished),
                              "--force", "-q"], capsys)
    one_line(code, err, str(target), "folder")
    assert (target / "keep.txt").read_text() == "mine\n"
    assert snapshot(finished) == before


def test_force_into_a_read_only_folder_is_one_line_and_keeps_the_run(finished, capsys,
                                                                      monkeypatch):
    """The lock cannot be created (as in a read-only folder, which root would write anyway)."""
    def denied(self):
        raise OutputError(str(self.path), PermissionError(13, "Permission denied"), False)

    monkeypatch.setattr(folderlock.FolderLock, "_open", denied)
    before = snapshot(finished)
    code, _, err = run_navrl(["train", TINY, "--episodes", "2", "--out", str(finished),
                              "--force", "-q"], capsys)
    one_line(code, err, "Permission denied")
    assert snapshot(finished) == before


def test_force_when_moving_aside_fails_midway_puts_everything_back(finished, capsys,
                                                                    monkeypatch):
    real, moved = os.replace, []

    def flaky(src, dst):
        if ".replacing" in str(dst):
            moved.append(src)
            if len(moved) == 3:
                raise PermissionError(13, "Permission denied")
        return real(src, dst)

    monkeypatch.setattr(os, "replace", flaky)
    before = snapshot(finished)
    code, _, err = run_navrl(["train", TINY, "--episodes", "2", "--out", str(finished),
                              "--force", "-q"], capsys)
    one_line(code, err, "cannot move the previous run aside", "unchanged")
    assert snapshot(finished) == before
    assert not (finished / ".replaced").exists() and not (finished / ".replacing").exists()


def test_read_only_folder_really_refused_when_not_root(finished, capsys):
    if os.geteuid() == 0:
        pytest.skip("root writes into a read-only folder")
    before = snapshot(finished)
    finished.chmod(0o555)
    try:
        code, _, err = run_navrl(["train", TINY, "--episodes", "2", "--out", str(finished),
                                  "--force", "-q"], capsys)
    finally:
        finished.chmod(0o755)
    one_line(code, err)
    assert snapshot(finished) == before


def test_a_refused_start_leaves_no_empty_run_folder(tmp_path, capsys, monkeypatch):
    # --init of another hidden size is refused after the folder was claimed: it goes again
    monkeypatch.chdir(tmp_path)
    code, _, err = run_navrl(["train", "tiny", "--episodes", "1", "--set", "agent.hidden=8",
                              "--init", "a-paper", "-q"], capsys)
    assert code == 2 and err.startswith("error: ")
    assert not (tmp_path / "runs" / "tiny").exists()
    code, _, _ = run_navrl(["train", "tiny", "--episodes", "1", "--set", "agent.hidden=8",
                            "--init", "a-paper", "--out", str(tmp_path / "mine"), "-q"], capsys)
    assert code == 2 and not (tmp_path / "mine").exists()
    (tmp_path / "kept").mkdir()  # a folder the user made stays, empty or not
    code, _, _ = run_navrl(["train", "tiny", "--episodes", "1", "--set", "agent.hidden=8",
                            "--init", "a-paper", "--out", str(tmp_path / "kept"), "-q"], capsys)
    assert code == 2 and (tmp_path / "kept").is_dir()
