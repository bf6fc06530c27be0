"""Run folders that --resume or --force cannot use: a broken config.yaml or timing.json, a read-only
folder, a folder where weights.npz belongs. One line naming the file, exit 2, nothing lost."""

from __future__ import annotations

import json
import os
import resource
import shutil
import subprocess
import sys

import numpy as np
import pytest
from support import WORLDS, run_navrl

from navrl.cli import common
from navrl.errors import OutputError, RunDirError
from navrl.run import folderlock, rundir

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


# --------------------------------------------------------------------------- not regular files
def navrl_process(argv, cwd, timeout=90) -> subprocess.CompletedProcess:
    """navrl in its own process, with 1 GiB of address space (a read of /dev/zero ends in
    MemoryError there, not in the machine's swap) and a timeout (a blocked open ends too)."""
    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (2**30, 2**30))

    return subprocess.run([sys.executable, "-m", "navrl.cli", *argv], cwd=cwd, text=True,
                          capture_output=True, timeout=timeout, preexec_fn=limit)


def test_resume_with_a_fifo_for_timing_json_is_refused_without_waiting_on_it(finished):
    # opening a FIFO for reading blocks until a writer comes, and one cannot be replaced by a
    # write: the run refuses it in one line before any work, and leaves the folder as it was
    (finished / "timing.json").unlink()
    os.mkfifo(finished / "timing.json")
    before = {p.name: p.read_bytes() for p in finished.iterdir() if p.is_file()}
    try:
        done = navrl_process(["train", "--out", str(finished), "--resume", "-q"], finished)
    except subprocess.TimeoutExpired:
        pytest.fail("--resume blocked on the FIFO at timing.json")
    assert done.returncode == 2, done.stderr
    assert "timing.json: not a regular file" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
    assert {p.name: p.read_bytes() for p in finished.iterdir() if p.is_file()} == before


def test_resume_refuses_a_fifo_for_episodes_csv_without_waiting_on_it(finished):
    (finished / "episodes.csv").unlink()
    os.mkfifo(finished / "episodes.csv")
    try:
        done = navrl_process(["train", "--out", str(finished), "--resume", "-q"], finished)
    except subprocess.TimeoutExpired:
        pytest.fail("--resume blocked on the FIFO at episodes.csv")
    one_line(done.returncode, done.stderr, "episodes.csv", "not a regular file")


def test_read_run_file_refuses_devices_and_caps_the_size(tmp_path):
    link = tmp_path / "config.yaml"
    link.symlink_to("/dev/zero")
    with pytest.raises(RunDirError, match="character device, not a regular file"):
        rundir.read_run_file(link)
    big = tmp_path / "summary.json"
    with open(big, "wb") as fh:  # sparse: nothing to read, only its size
        fh.truncate(rundir.RUN_FILE_BYTES + 1)
    with pytest.raises(RunDirError, match=f"limited to {rundir.RUN_FILE_BYTES} bytes"):
        rundir.read_run_file(big)
    with pytest.raises(FileNotFoundError):
        rundir.read_run_file(tmp_path / "timing.json")


def test_the_largest_config_yaml_a_world_file_resolves_to_fits_the_run_file_limit():
    # the world-file limit of text, spent on the shortest waypoints ("[1,1],"), dumps at
    # about 3.4 times the size as block YAML: a run's own config.yaml must read back
    import yaml

    from navrl.world.loader import MAX_FILE_BYTES, parse_world, world_to_dict

    head = "arena: {width: 100, height: 100}\nmissions: {"
    per = 9999  # waypoints a mission may list
    text, i = head, 0
    while len(text) + 6 * per + 20 < MAX_FILE_BYTES:
        text += f"M{i}: [" + "[1,1]," * per + "], "
        i += 1
    text += "Z: [[1, 1]]}\n"
    world = parse_world(yaml.safe_load(text), "w.yaml")
    dumped = yaml.safe_dump(world_to_dict(world), sort_keys=False)
    assert len(text) <= MAX_FILE_BYTES < len(dumped) < rundir.RUN_FILE_BYTES


# --------------------------------------------------------------------------- hand-edited checkpoints
def edit_checkpoint(folder, meta=None, arrays=None) -> None:
    """Rewrite folder's checkpoint.npz with ``meta`` keys set and ``arrays`` replaced."""
    path = folder / "checkpoint.npz"
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    info = json.loads(data["meta"].tobytes())
    info.update(meta or {})
    data.update(arrays(data) if arrays else {})
    data["meta"] = np.frombuffer(json.dumps(info).encode(), np.uint8)
    np.savez(path, **data)


@pytest.mark.parametrize("meta, arrays, fragment", [
    ({"csv_bytes": 1e300}, None, "csv_bytes = 1e+300"),
    ({"next_episode": 10**30}, None, "next_episode = 1000000000000000000000000000000"),
    ({"next_episode": -1}, None, "next_episode = -1"),
    ({"batched_steps": 2.5}, None, "batched_steps = 2.5"),
    ({"best": "high"}, None, 'best = "high"'),
    ({"world_source": None}, None, "world_source = null"),
    ({"csv_bytes": 10**12}, None, "checkpoint counts 1000000000000 valid"),
    (None, lambda d: {"trainer.obs": d["trainer.obs"].reshape(-1, 1)}, "'trainer.obs'"),
    (None, lambda d: {"env.obs": d["env.obs"].astype(np.float32)}, "'env.obs' is float32"),
    (None, lambda d: {"env.sim.center": np.zeros((1, 9, 2))}, "'env.sim.center'"),
    (None, lambda d: {"learner.params.W1": d["learner.params.W1"][:, :5]},
     "'learner.params.W1'"),
    (None, lambda d: {"extra": np.zeros(3)}, "'extra', which this run does not save"),
    (None, lambda d: {"env.zone": np.full(1, 99)}, "'env.zone' holds 99"),
    (None, lambda d: {"env.mission": np.full(1, 5)}, "'env.mission' holds 5"),
], ids=["csv-bytes-huge", "next-episode-huge", "next-episode-negative", "steps-float",
        "best-text", "source-null", "csv-bytes-past-file", "obs-reshaped", "obs-dtype",
        "obstacles-grown", "weights-cut", "extra-array", "zone", "mission"])
def test_resume_refuses_a_hand_edited_checkpoint_naming_the_field(finished, capsys, meta,
                                                                  arrays, fragment):
    edit_checkpoint(finished, meta, arrays)
    before = snapshot(finished)
    code, _, err = run_navrl(["train", "--out", str(finished), "--resume", "-q"], capsys)
    one_line(code, err, fragment)
    assert snapshot(finished) == before


def test_an_untouched_checkpoint_rewritten_the_same_way_still_resumes(finished, capsys):
    # the edit helper itself changes nothing a resume minds
    edit_checkpoint(finished)
    code, _, err = run_navrl(["train", "--out", str(finished), "--resume", "-q"], capsys)
    assert code == 0, err
