"""What navrl promises at its edges, through the real command line: bad weights files, failed
writes, Ctrl-C / SIGTERM at random points, divergence, and byte-identical reruns."""

from __future__ import annotations

import json
import os
import random
import signal
import struct
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from agent.test_weights import _breakers
from support import ROOT

from navrl import cli
from navrl.agent.weights import load_weights
from navrl.cli import common
from navrl.engine.shards import can_fork
from navrl.errors import OutputError, TrainingDiverged, WeightsError
from navrl.run.train import Trainer
from navrl.world.loader import apply_overrides, load_world

TINY = str(ROOT / "worlds" / "tiny.yaml")
RUN_FILES = ("weights.npz", "episodes.csv", "summary.json", "config.yaml")


def navrl(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "navrl.cli", *args], capture_output=True,
                          text=True, timeout=120, cwd=cwd)


def run_main(capsys, monkeypatch, *args: str) -> tuple[int, str]:
    """``navrl ARGS`` in-process: (exit code, stderr). Signal handlers are left alone."""
    monkeypatch.setattr(common.StopFlag, "install", lambda self: None)
    with pytest.raises(SystemExit) as info:
        cli.main(list(args))
    return info.value.code or 0, capsys.readouterr().err


def assert_one_error_line(err: str, *fragments: str) -> None:
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("error: ") and "Traceback" not in err
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])


def tiny(*sets: str):
    world = load_world(TINY)
    return apply_overrides(world, ["train.episodes=6", "train.checkpoint_every=2", *sets])


# --------------------------------------------------------------------------- weights files
@pytest.fixture(scope="module")
def onehot_weights(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("onehot") / "run"
    Trainer(tiny("perception.encoding=onehot", "train.episodes=2"), out).run()
    return out / "weights.npz"


@pytest.mark.parametrize("breaker", [b for b in _breakers() if b.__name__ != "missing"],
                         ids=lambda b: b.__name__)
@pytest.mark.parametrize("command", ["eval", "train-init"])
def test_bad_weights_file_exits_2_naming_the_file_and_the_reason(tmp_path, capsys, monkeypatch,
                                                                 breaker, command):
    bad, fragment = breaker(tmp_path)
    if command == "eval":
        args = ["eval", TINY, "--weights", str(bad), "--episodes", "2"]
    else:
        args = ["train", TINY, "--init", str(bad), "--episodes", "2", "--out",
                str(tmp_path / "run"), "-q"]
    code, err = run_main(capsys, monkeypatch, *args)
    assert code == 2
    assert_one_error_line(err, f"error: {bad}: ", fragment)
    assert not (tmp_path / "run" / "weights.npz").exists()


def test_init_from_weights_of_another_encoding_is_refused(tmp_path, capsys, monkeypatch,
                                                          onehot_weights):
    code, err = run_main(capsys, monkeypatch, "train", TINY, "--init", str(onehot_weights),
                         "--episodes", "2", "--out", str(tmp_path / "run"), "-q")
    assert code == 2
    assert_one_error_line(err, str(onehot_weights), "state encoding 'onehot' (24 inputs)",
                          "'scaled' (16)")


@pytest.mark.slow
def test_bad_weights_through_the_console_script_have_no_traceback(tmp_path):
    bad = tmp_path / "w.npz"
    bad.write_bytes(b"PK\x03\x04 truncated")
    proc = navrl("eval", TINY, "--weights", str(bad), "--episodes", "2")
    assert proc.returncode == 2
    assert_one_error_line(proc.stderr, str(bad), "not a valid .npz")


# --------------------------------------------------------------------------- failed writes
def failing_replace(name: str, errno_: int = 28, after: int = 0):
    """os.replace that fails with ``errno_`` for target ``name`` after ``after`` successes."""
    real, seen = os.replace, {"n": 0}

    def replace(src, dst):
        if Path(dst).name == name:
            seen["n"] += 1
            if seen["n"] > after:
                raise OSError(errno_, os.strerror(errno_))
        return real(src, dst)
    return replace


def failing_fsync(name: str, errno_: int = 28):
    """os.fsync that fails with ``errno_`` on a file named ``name`` (appends end in fsync)."""
    real = os.fsync

    def fsync(fd):
        if Path(os.readlink(f"/proc/self/fd/{fd}")).name == name:
            raise OSError(errno_, os.strerror(errno_))
        return real(fd)
    return fsync


@pytest.mark.slow
def test_failed_checkpoint_write_keeps_the_previous_files_and_says_so(tmp_path, monkeypatch):
    out = tmp_path / "run"
    trainer = Trainer(tiny(), out, should_stop=lambda: False)
    monkeypatch.setattr(os, "replace", failing_replace("checkpoint.npz", after=1))
    with pytest.raises(OutputError) as info:
        trainer.run()
    monkeypatch.undo()
    assert str(info.value) == (f"{out / 'checkpoint.npz'}: cannot write (No space left on "
                               "device); the previous file is unchanged (free some space and "
                               "run it again)")
    assert info.value.exit_code == 1  # the machine's failure, not the input's
    _, meta, extra = load_checkpoint_meta(out / "checkpoint.npz")
    assert logged(meta) == 2  # the first checkpoint, after episode 2, intact
    assert not [p for p in os.listdir(out) if p.endswith(".tmp")]
    # and the run resumes from it to the end
    res = Trainer(tiny(), out, resume=True).run()
    assert len(res.rows) == 6 and (out / "weights.npz").is_file()


def load_checkpoint_meta(path: Path):
    with np.load(path, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    return data, json.loads(data.pop("meta").tobytes().decode()), None


def logged(meta: dict) -> int:
    """How many episodes a checkpoint's metadata says are logged."""
    return sum(last - first + 1 for first, last in meta["episode_ranges"])


@pytest.mark.parametrize("target", ["config.yaml", "episodes.csv", "summary.json",
                                    "weights.npz"])
def test_cli_train_write_failure_is_one_line_and_exit_2(tmp_path, capsys, monkeypatch, target):
    out = tmp_path / "run"
    if target == "episodes.csv":  # appended, not replaced
        monkeypatch.setattr(os, "fsync", failing_fsync(target, errno_=13))
    else:
        monkeypatch.setattr(os, "replace", failing_replace(target, errno_=13))
    code, err = run_main(capsys, monkeypatch, "train", TINY, "--episodes", "2", "--out",
                         str(out), "-q")
    assert code == 2
    assert_one_error_line(err, f"{out / target}: cannot write (Permission denied)")


@pytest.mark.parametrize("where", ["directory", "missing-folder", "no-space"])
def test_cli_eval_csv_that_cannot_be_written_is_one_line(tmp_path, capsys, monkeypatch, where):
    target = {"directory": tmp_path, "missing-folder": tmp_path / "nope" / "e.csv",
              "no-space": tmp_path / "e.csv"}[where]
    if where == "no-space":
        target.write_text("previous\n")
        monkeypatch.setattr(os, "replace", failing_replace("e.csv"))
    code, err = run_main(capsys, monkeypatch, "eval", TINY, "--policy", "goal", "--episodes",
                         "2", "--csv", str(target))
    assert code == (1 if where == "no-space" else 2)  # a full disk is the machine's failure
    assert_one_error_line(err, f"{target}: cannot write (")
    if where == "no-space":
        assert target.read_text() == "previous\n" and "previous file is unchanged" in err


def test_cli_render_out_that_cannot_be_written_is_one_line(tmp_path, capsys, monkeypatch):
    code, err = run_main(capsys, monkeypatch, "render", TINY, "--policy", "goal", "--steps",
                         "2", "--out", str(tmp_path))
    assert code == 2
    assert_one_error_line(err, f"{tmp_path}: cannot write (Is a directory)")


def test_an_existing_run_folder_needs_resume_or_force_from_the_cli(tmp_path, capsys,
                                                                    monkeypatch):
    out = tmp_path / "run"
    args = ["train", TINY, "--episodes", "2", "--out", str(out), "-q"]
    assert run_main(capsys, monkeypatch, *args)[0] == 0
    before = {n: (out / n).read_bytes() for n in RUN_FILES}
    code, err = run_main(capsys, monkeypatch, *args, "--seed", "9")
    assert code == 2
    assert_one_error_line(err, "--resume", "--force")
    assert {n: (out / n).read_bytes() for n in RUN_FILES} == before
    assert run_main(capsys, monkeypatch, *args, "--seed", "9", "--force")[0] == 0
    assert (out / "episodes.csv").read_bytes() != before["episodes.csv"]


def test_no_module_writes_files_except_through_atomic():
    import re

    pattern = re.compile(r"open\([^)]*['\"][wax]b?\+?['\"]|\.write_(text|bytes)\(|np\.save"
                         r"|savez|\.tofile\(|yaml\.dump\(|json\.dump\(")
    offenders = []
    for path in (ROOT / "navrl").rglob("*.py"):
        if path.name == "atomic.py":
            continue
        for i, line in enumerate(path.read_text().splitlines(), 1):
            if pattern.search(line):
                offenders.append(f"{path.relative_to(ROOT)}:{i}: {line.strip()}")
    assert offenders == []


# --------------------------------------------------------------------------- interrupts
# 150 episodes train for about a second: the interrupts below (up to 0.3 s in) must land while
# the run is still going (40 episodes, 0.3 s with the one-world engine, did not always)
TRAIN = ["train", TINY, "--episodes", "150", "--seed", "1", "--checkpoint-every", "5", "-q"]


@pytest.fixture(scope="module")
def whole_run(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("whole")
    proc = navrl(*TRAIN, "--out", str(folder / "run"))
    assert proc.returncode == 0, proc.stderr
    return folder / "run"


def interrupted_train(out: Path, sig: signal.Signals, delay: float) -> subprocess.CompletedProcess:
    """Start `navrl train`, wait until its handlers are in (config.yaml is written after them),
    sleep ``delay`` and send ``sig``."""
    proc = subprocess.Popen([sys.executable, "-m", "navrl.cli", *TRAIN, "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not (out / "config.yaml").exists() and proc.poll() is None:
        assert time.monotonic() < deadline
        time.sleep(0.002)
    time.sleep(delay)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=60)
    return subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr)


_POINTS = random.Random(7)  # the test's own randomness: fixed, so a failure can be replayed
INTERRUPTS = [(signal.SIGINT, 0.0)] + [
    (sig, round(_POINTS.uniform(0.02, 0.3), 3)) for sig in
    (signal.SIGTERM, signal.SIGINT, signal.SIGTERM)]


@pytest.mark.slow
@pytest.mark.parametrize("sig, delay", INTERRUPTS,
                         ids=[f"{s.name}-{d}s" for s, d in INTERRUPTS])
def test_interrupted_then_resumed_equals_the_uninterrupted_run(tmp_path, whole_run, sig, delay):
    out = tmp_path / "run"
    proc = interrupted_train(out, sig, delay)
    assert proc.returncode == 130, proc.stderr
    assert f"interrupted by {sig.name}" in proc.stderr and "--resume" in proc.stderr
    assert (out / "checkpoint.npz").is_file() and not (out / "weights.npz").exists()
    proc = navrl(*TRAIN, "--out", str(out), "--resume")
    assert proc.returncode == 0, proc.stderr
    for name in RUN_FILES:
        assert (out / name).read_bytes() == (whole_run / name).read_bytes(), name


@pytest.mark.slow
@pytest.mark.skipif(not can_fork(), reason="shards need the fork start method")
def test_a_run_in_two_processes_stopped_by_ctrl_c_resumes_to_the_same_files(tmp_path):
    # Ctrl-C reaches the whole process group: the worker ignores it, the run checkpoints
    train = ["train", TINY, "--episodes", "300", "--seed", "1", "--checkpoint-every", "5",
             "--worlds", "2", "-q"]
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "navrl.cli", *train, "--out", str(out),
                             "--sim-processes", "2"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 60
    while not (out / "config.yaml").exists() and proc.poll() is None:
        assert time.monotonic() < deadline
        time.sleep(0.002)
    time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    proc = navrl(*train, "--out", str(out), "--resume", "--sim-processes", "2")
    assert proc.returncode == 0, proc.stderr
    whole = tmp_path / "whole"
    assert navrl(*train, "--out", str(whole)).returncode == 0
    for name in RUN_FILES:
        assert (out / name).read_bytes() == (whole / name).read_bytes(), name


def test_resume_from_a_corrupt_checkpoint_is_one_line_naming_it(tmp_path):
    # a flipped byte inside the checkpoint's data: its CRC no longer matches (the old bare
    # np.load let zipfile's BadZipFile out as a traceback)
    out = tmp_path / "run"
    calls = iter(range(10**6))
    Trainer(tiny(), out, should_stop=lambda: next(calls) > 60).run()
    path = out / "checkpoint.npz"
    with zipfile.ZipFile(path) as z:  # a byte in the middle of the weights' array data
        info = z.getinfo("learner.params.W1.npy")
    raw = bytearray(path.read_bytes())
    name_len, extra_len = struct.unpack("<HH", raw[info.header_offset + 26:
                                                    info.header_offset + 30])
    raw[info.header_offset + 30 + name_len + extra_len + info.compress_size // 2] ^= 0xFF
    path.write_bytes(bytes(raw))
    with pytest.raises(WeightsError) as info:
        Trainer(tiny(), out, resume=True)
    assert "\n" not in str(info.value)
    assert str(path) in str(info.value) and "corrupt" in str(info.value)


def test_resume_without_a_checkpoint_says_what_to_do(tmp_path, capsys, monkeypatch):
    out = tmp_path / "run"
    out.mkdir()
    code, err = run_main(capsys, monkeypatch, *TRAIN, "--out", str(out), "--resume")
    assert code == 2
    assert_one_error_line(err, "nothing to resume", "without --resume")


# --------------------------------------------------------------------------- divergence
def poison_after(monkeypatch, n_observes: int) -> None:
    """Make the paper learner's weights NaN once it has observed ``n_observes`` steps."""
    from navrl.agent.qlearning import PaperLearner

    real, calls = PaperLearner.observe, {"n": 0}

    def observe(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == n_observes:
            self.params["W2"][0, 0] = np.nan
        return real(self, *args, **kwargs)
    monkeypatch.setattr(PaperLearner, "observe", observe)


@pytest.mark.slow
def test_divergence_names_the_episode_keeps_the_last_good_checkpoint(tmp_path, capsys,
                                                                     monkeypatch):
    out = tmp_path / "run"
    poison_after(monkeypatch, 300)  # tiny episodes last 10-120 steps: well past episode 2
    code, err = run_main(capsys, monkeypatch, "train", TINY, "--episodes", "30",
                         "--checkpoint-every", "2", "--out", str(out), "-q")
    assert code == 2
    assert_one_error_line(err, "training diverged in episode ", "last good checkpoint",
                          str(out))
    episode = int(err.split("training diverged in episode ")[1].split(":")[0])
    assert 3 <= episode <= 30
    assert not (out / "weights.npz").exists()
    data, meta, _ = load_checkpoint_meta(out / "checkpoint.npz")
    assert 2 <= logged(meta) < episode
    for k, v in data.items():
        if v.dtype.kind == "f":
            assert np.isfinite(v).all(), k
    monkeypatch.undo()
    # the kept checkpoint is usable: resuming it runs to the end
    res = Trainer(apply_overrides(load_world(TINY), ["train.episodes=30",
                                                      "train.checkpoint_every=2"]),
                  out, resume=True).run()
    assert len(res.rows) == 30
    load_weights(out / "weights.npz")


def test_nan_that_the_learner_has_not_seen_yet_is_never_checkpointed(tmp_path, monkeypatch):
    # the learner scans its weights every CHECK_EVERY updates; a NaN that slipped in between
    # two scans must not replace the last good checkpoint (here: the one after episode 2)
    from navrl.agent import qlearning

    monkeypatch.setattr(qlearning, "CHECK_EVERY", 10**9)
    out = tmp_path / "run"
    trainer = Trainer(tiny(), out)

    def poison(progress):
        if progress.episodes_done == 3:
            trainer.learner.params["b1"][0] = np.inf  # tanh(inf) = 1: the targets stay finite

    trainer.callback = poison
    with pytest.raises(TrainingDiverged, match="network weights b1 at a checkpoint") as info:
        trainer.run()
    assert str(info.value).startswith("training diverged in episode ")
    data, meta, _ = load_checkpoint_meta(out / "checkpoint.npz")
    assert logged(meta) == 2
    assert np.isfinite(data["learner.params.b1"]).all()


# --------------------------------------------------------------------------- reproducibility
@pytest.mark.slow
def test_same_command_twice_gives_byte_identical_files_but_timing(tmp_path, whole_run):
    proc = navrl(*TRAIN, "--out", str(tmp_path / "again"))
    assert proc.returncode == 0, proc.stderr
    names = sorted(p.name for p in whole_run.iterdir())
    assert sorted(p.name for p in (tmp_path / "again").iterdir()) == names
    differ = [n for n in names
              if (whole_run / n).read_bytes() != (tmp_path / "again" / n).read_bytes()]
    assert set(differ) <= {"timing.json"}, differ
    assert {"weights.npz", "checkpoint.npz", "episodes.csv"} <= set(names) - set(differ)


@pytest.mark.slow
def test_same_eval_twice_gives_identical_json_and_csv(tmp_path, whole_run):
    outs = []
    for i in range(2):
        csv_path = tmp_path / f"e{i}.csv"
        proc = navrl("eval", TINY, "--weights", str(whole_run / "weights.npz"), "--policy",
                     "learned", "--policy", "random", "--episodes", "6", "--seed", "4",
                     "--json", "--csv", str(csv_path))
        assert proc.returncode == 0, proc.stderr
        summaries = [json.loads(line) for line in proc.stdout.splitlines()]
        assert all("elapsed_s" in s for s in summaries)
        outs.append(([{k: v for k, v in s.items() if k != "elapsed_s"} for s in summaries],
                     csv_path.read_bytes()))
    # the CSV byte for byte; the JSON but for the one wall-time field
    assert outs[0] == outs[1]
    assert len(outs[0][0]) == 2


@pytest.mark.slow
def test_worlds_b_changes_training_results(tmp_path):
    # documented in docs/guarantees.md: B is part of the experiment (the worlds feed one network)
    a = tmp_path / "b1"
    b = tmp_path / "b2"
    Trainer(tiny(), a).run()
    Trainer(tiny("train.worlds=2"), b).run()
    assert (a / "weights.npz").read_bytes() != (b / "weights.npz").read_bytes()
