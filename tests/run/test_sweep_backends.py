"""A sweep's results do not depend on where its trials ran: in this process, in local worker
processes, or on a local Ray runtime the same sweep gives the same rows (timing aside) and the
same run-folder bytes. Ctrl-C on the command line keeps the finished trials."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import pytest
from run.test_sweep import read_csv, sweep_file, untimed

from navrl.cli import common
from navrl.run.sweep import run_sweep
from navrl.run.sweepfile import load_sweep


def trial_files(out):
    """{trial folder/file: bytes} of every trial, wall times left out (timing.json, and the
    timing entry of trial.json)."""
    files = {}
    for folder in sorted((out / "trials").iterdir()):
        for p in sorted(folder.iterdir()):
            if p.name == "timing.json":
                continue
            data = p.read_bytes()
            if p.name == "trial.json":
                record = json.loads(data)
                record.pop("timing")
                data = json.dumps(record, sort_keys=True).encode()
            files[f"{folder.name}/{p.name}"] = data
    return files


@pytest.fixture(autouse=True)
def keep_pytests_signal_handlers(monkeypatch):
    """navrl sweep run in-process would install its Ctrl-C handler into pytest's process."""
    monkeypatch.setattr(common.StopFlag, "install", lambda self: None)


@pytest.fixture(scope="module")
def in_process(tmp_path_factory):
    folder = tmp_path_factory.mktemp("serial")
    result = run_sweep(load_sweep(sweep_file(folder)), folder / "out", jobs=1)
    assert (result.ran, result.failed) == (5, 0)
    return folder / "out"


@pytest.mark.slow
def test_local_processes_give_the_same_rows_and_files_as_this_process(tmp_path, in_process):
    result = run_sweep(load_sweep(sweep_file(tmp_path)), tmp_path / "out", jobs=2)
    assert (result.ran, result.failed) == (5, 0)
    assert untimed(read_csv(tmp_path / "out" / "sweep.csv")) == \
        untimed(read_csv(in_process / "sweep.csv"))
    assert trial_files(tmp_path / "out") == trial_files(in_process)


@pytest.mark.slow
def test_a_local_ray_runtime_gives_the_same_rows_and_files(tmp_path, in_process):
    pytest.importorskip("ray", reason="Ray is an optional extra: pip install 'navrl[ray]'")
    result = run_sweep(load_sweep(sweep_file(tmp_path)), tmp_path / "out", jobs=2, ray="local")
    assert (result.ran, result.failed) == (5, 0)
    assert untimed(read_csv(tmp_path / "out" / "sweep.csv")) == \
        untimed(read_csv(in_process / "sweep.csv"))
    assert trial_files(tmp_path / "out") == trial_files(in_process)


@pytest.mark.slow
def test_ctrl_c_keeps_finished_trials_and_a_rerun_finishes_the_rest(tmp_path):
    # trials of 40 episodes (seconds each): the interrupt lands while the second one runs
    path = sweep_file(tmp_path, train={"episodes": 40})
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "navrl.cli", "sweep", str(path), "--out", str(out),
            "--jobs", "2"]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not any((out / "trials").glob("*/trial.json")) and proc.poll() is None:
        assert time.monotonic() < deadline
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted by SIGINT" in err and "Traceback" not in err
    kept = {p.parent.name: p.read_bytes() for p in (out / "trials").glob("*/trial.json")}
    assert 1 <= len(kept) < 5
    rows = read_csv(out / "sweep.csv")
    assert sorted(f"{r['variant']}-s{r['seed']}" if r["seed"] else r["variant"]
                  for r in rows) == sorted(k.rsplit("-", 1)[0] for k in kept)
    assert not (out / ".partial").exists() and not (out / "lock").exists()
    done = subprocess.run(argv, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert f"{5 - len(kept)} run now, {len(kept)} finished before" in done.stderr
    assert len(read_csv(out / "sweep.csv")) == 5
    for name, data in kept.items():  # skipped, not redone
        assert (out / "trials" / name / "trial.json").read_bytes() == data


@pytest.mark.slow
def test_ray_address_where_no_cluster_answers_is_one_line_at_once(tmp_path, capsys):
    import socket

    from support import run_navrl

    pytest.importorskip("ray", reason="Ray is an optional extra: pip install 'navrl[ray]'")
    with socket.socket() as s:  # a loopback port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.monotonic()
    code, _, err = run_navrl(["sweep", str(sweep_file(tmp_path)), "--out", str(tmp_path / "o"),
                              "--ray", f"127.0.0.1:{port}"], capsys)
    assert code == 2 and time.monotonic() - t0 < 30
    assert err.startswith(f"error: --ray 127.0.0.1:{port}: no Ray cluster answers there")
    assert len(err.strip().splitlines()) == 1
