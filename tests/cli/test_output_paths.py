"""--csv and --out: a path that cannot be written is refused before the work, in one line; the
CSV and the text frames stream into a temporary file renamed at the end; --weights that no
chosen policy uses is refused."""

from __future__ import annotations

import csv
import os

import pytest
from support import WORLDS, run_navrl

from navrl.run import evaluate as evaluate_module
from navrl.run import picture as picture_module  # imported before render.walk is patched:
from navrl.run import render as render_module  # its own walk must not be the patched one

TINY = str(WORLDS / "tiny.yaml")


def bad_path(tmp_path, kind: str):
    if kind == "missing-folder":
        return tmp_path / "nope" / "x.txt"
    if kind == "a-folder":
        (tmp_path / "x.txt").mkdir()
        return tmp_path / "x.txt"
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    return ro / "x.txt"


@pytest.fixture
def read_only(monkeypatch):
    """Root writes into a folder of mode 0500 anyway: refuse it as the kernel would."""
    import tempfile

    real = tempfile.mkstemp

    def mkstemp(*args, dir=None, **kwargs):
        if dir is not None and os.path.basename(dir) == "ro":
            raise PermissionError(13, "Permission denied")
        return real(*args, dir=dir, **kwargs)

    if os.geteuid() == 0:
        monkeypatch.setattr(tempfile, "mkstemp", mkstemp)


def no_work(*args, **kwargs):
    raise AssertionError("the work started before the output path was checked")


KINDS = ["missing-folder", "a-folder", "read-only"]


def one_line(code: int, err: str, target) -> None:
    assert code == 2
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert err.startswith(f"error: {target}: cannot write (")


@pytest.mark.parametrize("kind", KINDS)
def test_eval_csv_that_cannot_be_written_is_refused_before_evaluating(tmp_path, capsys,
                                                                     monkeypatch, read_only,
                                                                     kind):
    target = bad_path(tmp_path, kind)
    monkeypatch.setattr(evaluate_module.CaseRun, "run", no_work)
    code, out, err = run_navrl(["eval", TINY, "--policy", "goal", "--episodes", "2", "--csv",
                                str(target)], capsys)
    one_line(code, err, target)
    assert out == ""


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("suffix", [".txt", ".png"])
def test_render_out_that_cannot_be_written_is_refused_before_the_episode(tmp_path, capsys,
                                                                         monkeypatch,
                                                                         read_only, kind,
                                                                         suffix):
    target = bad_path(tmp_path, kind).with_suffix(suffix)
    if kind == "a-folder":
        target.mkdir(exist_ok=True)
    monkeypatch.setattr(render_module, "walk", no_work)
    monkeypatch.setattr(render_module, "replay", no_work)
    monkeypatch.setattr(picture_module, "walk", no_work)
    code, _, err = run_navrl(["render", TINY, "--policy", "goal", "--out", str(target)],
                             capsys)
    one_line(code, err, target)


def test_eval_csv_streams_into_a_temporary_file(tmp_path, capsys, monkeypatch):
    """When the second policy starts, the first one's rows are in the temporary file (flushed
    at the end of each policy) and the CSV itself does not exist yet."""
    target = tmp_path / "e.csv"
    real = evaluate_module.CaseRun.run
    seen = []

    def watching(self, *args, **kwargs):
        temps = [p for p in tmp_path.iterdir() if p.name.startswith(".e.csv.")]
        seen.append((target.exists(), [len(p.read_text().splitlines()) for p in temps]))
        return real(self, *args, **kwargs)

    monkeypatch.setattr(evaluate_module.CaseRun, "run", watching)
    code, _, err = run_navrl(["eval", TINY, "--policy", "goal", "--policy", "random",
                              "--episodes", "3", "--csv", str(target)], capsys)
    assert code == 0, err
    assert seen == [(False, [0]), (False, [1 + 3])]  # then the header and the goal rows
    rows = list(csv.DictReader(target.read_text().splitlines()))
    assert [r["policy"] for r in rows] == ["goal"] * 3 + ["random"] * 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["e.csv"]


def test_streamed_csv_is_csv_text(room):
    import io

    from navrl.agent.registry import make_policy

    results = [evaluate_module.evaluate(room, make_policy(n, room, None), 5)
               for n in ("goal", "random")]
    buf = io.BytesIO()
    stream = evaluate_module.CsvStream(buf)
    stream.FLUSH = 50
    for r in results:
        stream.write(r)
    stream.flush()
    legacy = io.StringIO()
    writer = csv.DictWriter(legacy, fieldnames=evaluate_module.CSV_FIELDS, lineterminator="\n")
    writer.writeheader()
    for r in results:
        writer.writerows(evaluate_module.eval_rows(r))
    assert buf.getvalue().decode() == legacy.getvalue() == evaluate_module.csv_text(results)


def test_render_text_frames_stream_into_a_temporary_file(tmp_path, capsys, monkeypatch):
    target = tmp_path / "f.txt"
    real = render_module.replay

    def watching(*args, **kwargs):
        for i, frame in enumerate(real(*args, **kwargs)):
            if i == 3:
                temps = [p for p in tmp_path.iterdir() if p.name.startswith(".f.txt.")]
                assert not target.exists() and len(temps) == 1  # written as they come
            yield frame

    monkeypatch.setattr(render_module, "replay", watching)
    code, _, err = run_navrl(["render", TINY, "--policy", "goal", "--out", str(target)],
                             capsys)
    assert code == 0, err
    text = target.read_text()
    assert text.endswith("\n") and not text.endswith("\n\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.txt"]


@pytest.mark.parametrize("argv", [
    ["eval", TINY, "--policy", "goal", "--weights", "a-shaped"],
    ["eval", TINY, "--policy", "goal", "--policy", "random", "--weights", "a-shaped"],
    ["render", TINY, "--policy", "potential-field", "--weights", "a-shaped"]],
    ids=["eval", "eval-two", "render"])
def test_weights_that_no_chosen_policy_uses_are_refused(capsys, monkeypatch, argv):
    monkeypatch.setattr(evaluate_module.CaseRun, "run", no_work)
    monkeypatch.setattr(render_module, "replay", no_work)
    code, out, err = run_navrl(argv, capsys)
    assert code == 2 and out == ""
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert err.startswith("error: --weights:") and "learned" in err
