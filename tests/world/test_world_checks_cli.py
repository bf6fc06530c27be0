"""Checks at load time, through the command line: a moving obstacle over the robot's start, a
patrol route through a wall, integers too large for int64 or a float (in a file and in
``--set``): one line naming the file and the key, exit 2, no traceback."""

from __future__ import annotations

import pytest
import yaml
from support import WORLDS, run_navrl

CORRIDOR = yaml.safe_load((WORLDS / "corridor.yaml").read_text())
TINY = (WORLDS / "tiny.yaml").read_text()


def write(tmp_path, data) -> str:
    path = tmp_path / "w.yaml"
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data))
    return str(path)


def one_line_error(code: int, err: str) -> str:
    assert code == 2, err
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err
    return err


def test_a_dynamic_obstacle_over_the_start_is_refused_naming_it(tmp_path, capsys):
    data = yaml.safe_load(yaml.safe_dump(CORRIDOR))
    data["dynamic"]["obstacles"][2]["center"] = [1.6, 4]  # robot.start is (1.5, 4)
    path = write(tmp_path, data)
    err = one_line_error(*run_navrl(["check", path], capsys)[::2])
    assert path in err and "dynamic.obstacles[2].center" in err and "robot.start" in err


def test_a_patrol_route_through_a_wall_is_refused_naming_the_points(tmp_path, capsys):
    data = yaml.safe_load(yaml.safe_dump(CORRIDOR))
    data["dynamic"]["obstacles"][0]["motion"]["points"] = [[7, 3.6], [7, 2.0]]  # across walls[0]
    path = write(tmp_path, data)
    err = one_line_error(*run_navrl(["check", path], capsys)[::2])
    assert "dynamic.obstacles[0].motion.points[1]" in err and "walls[0]" in err


HUGE = [("arena: {width: 6", "arena: {width: " + str(10**400), "arena.width", "too large"),
        ("step_cap: 120", "step_cap: " + str(2**70), "episode.step_cap", "2^63"),
        ("step_cap: 120", "step_cap: " + "9" * 5000, "", "digits")]


@pytest.mark.parametrize("old, new, key, says", HUGE, ids=["float-1e400", "int-2e70", "5000"])
def test_huge_integers_in_a_world_file_are_one_line(tmp_path, capsys, old, new, key, says):
    assert old in TINY
    path = write(tmp_path, TINY.replace(old, new))
    err = one_line_error(*run_navrl(["check", path], capsys)[::2])
    assert path in err and key in err and says in err


@pytest.mark.parametrize("setting, key", [
    ("arena.width=" + str(10**400), "arena.width"),
    ("episode.step_cap=" + str(2**70), "episode.step_cap"),
    ("episode.step_cap=" + "9" * 5000, "episode.step_cap")], ids=["float-1e400", "int-2e70",
                                                                  "5000"])
def test_huge_integers_in_set_are_one_line(capsys, setting, key):
    code, _, err = run_navrl(["eval", "tiny", "--policy", "goal", "--episodes", "1",
                              "--set", setting], capsys)
    err = one_line_error(code, err)
    assert "--set" in err and key in err


@pytest.mark.parametrize("replay_steps", [1, 5])
def test_a_replay_grid_no_longer_than_the_n_step_window_is_refused(tmp_path, capsys,
                                                                  replay_steps):
    """The navigator profile's n-step window is 5 steps; a grid of 5 or fewer steps cannot hold
    a window and the state it bootstraps from, and is refused before anything is trained
    (the run's worlds are cut down so that, unrefused, it would reach its first update)."""
    code, _, err = run_navrl(["train", "tiny", "--profile", "navigator", "--steps", "200",
                              "--out", str(tmp_path / "run"),
                              "--set", f"navigator.replay_steps={replay_steps}",
                              "--set", "navigator.slot_worlds=2",
                              "--set", "navigator.slots_room=0",
                              "--set", "navigator.slots_generated=0",
                              "--set", "agent.learning_starts=0"], capsys)
    err = one_line_error(code, err)
    assert "--set" in err and "navigator.replay_steps" in err and "agent.n_step = 5" in err
    assert not (tmp_path / "run").exists()
