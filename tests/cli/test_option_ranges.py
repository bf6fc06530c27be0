"""Options out of range are refused by click before any work: --delay / --fps that are NaN,
infinite or huge, a --case or --seed past 2^63 - 1."""

from __future__ import annotations

import pytest
from support import run_navrl


def refused(code: int, err: str, option: str) -> None:
    assert code == 2
    assert "Traceback" not in err
    errors = [line for line in err.splitlines() if line.startswith("Error:")]
    assert len(errors) == 1 and option in errors[0], err


@pytest.mark.parametrize("value", ["nan", "NaN", "inf", "-inf", "1e10", "-1"])
def test_render_live_delay_must_be_a_finite_number_of_seconds(capsys, value):
    code, _, err = run_navrl(["render", "tiny", "--policy", "goal", "--live", "--steps", "1",
                              "--delay", value], capsys)
    refused(code, err, "--delay")


@pytest.mark.parametrize("value", ["nan", "inf", "1e10"])
def test_render_fps_must_be_finite(tmp_path, capsys, value):
    code, _, err = run_navrl(["render", "tiny", "--policy", "goal", "--out",
                              str(tmp_path / "x.gif"), "--fps", value], capsys)
    refused(code, err, "--fps")
    assert not (tmp_path / "x.gif").exists()


@pytest.mark.parametrize("argv, option", [
    (["render", "tiny", "--policy", "goal", "--case", "99999999999999999999"], "--case"),
    (["render", "tiny", "--policy", "goal", "--case", str(2**63)], "--case"),
    (["render", "tiny", "--policy", "goal", "--seed", str(2**63)], "--seed"),
    (["eval", "tiny", "--policy", "goal", "--episodes", "1", "--seed", "9" * 30], "--seed"),
    (["eval", "tiny", "--policy", "goal", "--episodes", "1", "--seed", "9" * 5000], "--seed"),
])
def test_an_index_past_2_63_is_refused(capsys, argv, option):
    refused(*run_navrl(argv, capsys)[::2], option)


def test_the_largest_case_still_renders(capsys):
    code, _, err = run_navrl(["render", "tiny", "--policy", "goal", "--steps", "1",
                                "--plain", "--case", str(2**63 - 1)], capsys)
    assert code == 0, err


@pytest.mark.parametrize("argv, option", [
    (["--worlds", "4", "--sim-processes", "5"], "--sim-processes"),
    (["--sim-processes", "0"], "--sim-processes"),
    (["--profile", "crowd", "--sim-processes", "2"], "--sim-processes"),
], ids=["more-processes-than-worlds", "zero", "crowd"])
def test_sim_processes_that_cannot_run_are_refused_before_any_folder(tmp_path, capsys, argv,
                                                                      option):
    out = tmp_path / "run"
    refused(*run_navrl(["train", "tiny", "--out", str(out), *argv], capsys)[::2], option)
    assert not out.exists()


def test_more_processes_than_the_navigators_groups_are_refused_before_any_folder(tmp_path,
                                                                                capsys):
    out = tmp_path / "run"
    code, _, err = run_navrl(["train", "tiny", "--profile", "navigator", "--out", str(out),
                              "--sim-processes", "9"], capsys)
    assert code == 2 and "Traceback" not in err
    assert err.strip().splitlines() == ["error: --sim-processes 9 for a mix of 8 groups of "
                                        "worlds (navigator.slots_*): at most one process per "
                                        "group"]
    assert not out.exists()


@pytest.mark.parametrize("worlds, cores, expected", [
    (2048, 2, 2), (2047, 2, 1), (8192, 1, 1), (4096, 4, 2)],
    ids=["from-2048-on-two-cores", "below-2048", "one-core", "four-cores"])
def test_sim_processes_default_to_two_from_2048_worlds_on_two_cores(monkeypatch, worlds, cores,
                                                                    expected):
    from navrl.cli import train
    from navrl.engine import shards

    monkeypatch.setattr(shards, "usable_cores", lambda: cores)
    monkeypatch.setattr(shards, "can_fork", lambda: True)
    assert train._sim_processes(None, worlds) == expected
    assert train._sim_processes(3, worlds) == 3  # asked for: as asked
    # a learner making its own worlds (None: the navigator's groups) splits them on two cores
    assert train._sim_processes(None, None) == (2 if cores >= 2 else 1)
