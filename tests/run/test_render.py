"""Text frames: a golden frame derived by hand, heading markers, replay of evaluation cases."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support import make_world, room_file, run_navrl

from navrl.agent.mlp import init_params
from navrl.agent.policies import LearnedPolicy
from navrl.agent.registry import make_policy
from navrl.engine.env import VecEnv
from navrl.run.evaluate import evaluate
from navrl.run.render import frame_rows, render_frame, replay
from navrl.spaces import OUTCOME_NAMES

# A 4 x 3 m arena drawn as 8 x 6 cells of 0.5 m; cell (col c, row r) holds x in
# [0.5c, 0.5c + 0.5), y in (3 - 0.5(r + 1), 3 - 0.5r], row 0 at the top.
TINY = {"arena": {"width": 4, "height": 3},
        "walls": [{"start": [3.75, 3.0], "end": [3.75, 2.2]}],
        "obstacles": [{"shape": "cylinder", "center": [2.75, 1.75], "radius": 0.55},
                      {"shape": "box", "center": [1.25, 2.5], "size": [1.2, 0.6]}],
        "robot": {"start": {"x": 0.75, "y": 0.75, "heading_deg": 0}},
        "sensors": {"range": 1.0, "rays_per_sector": 1},
        "thresholds": {"d_warn": 0.5, "d_cozy": 0.8},
        "missions": {"A": [[3.25, 0.75]]}}

# Derived by hand:
# - wall x = 3.75 from y = 3.0 to 2.2: col 7, rows 0 (y 3.0 -> row 0) and 1 (y 2.2 -> row 1.6).
# - box x in [0.65, 1.85], y in [2.2, 2.8]: cell centres x 0.75, 1.25, 1.75 (cols 1-3) and
#   y 2.75, 2.25 (rows 0-1) lie inside.
# - cylinder (2.75, 1.75) r 0.55 is the centre of cell (5, 2); its four neighbours' centres are
#   0.5 m away (inside), the diagonal ones 0.71 m (outside): a plus.
# - robot (0.75, 0.75) in cell (1, 4), heading 0: '>' in (2, 4); waypoint 1 (3.25, 0.75) is
#   current: '*' in (6, 4).
# - one ray per sector, range 1 m: -90 deg hits the floor wall at (0.75, 0) -> (1, 5)
#   (row 6 clipped into the grid); -60 deg hits it at (1.18, 0) -> (2, 5); -30, 0, 30, 60,
#   90 deg see nothing within 1 m (the cylinder's nearest approach to the 30 deg ray is 1.7 m
#   along it) and end at (1.62, 0.25) -> (3, 5), (1.75, 0.75) -> (3, 4), (1.62, 1.25) ->
#   (3, 3), (1.25, 1.62) -> (2, 2), (0.75, 1.75) -> (1, 2).
# - trail (0.25, 0.25) -> (0, 5) and (0.25, 0.75) -> (0, 4).
GOLDEN = """\
+--------+
| XXX   #|
| XXX O #|
| .. OOO |
|   . O  |
|,@>.  * |
|,...    |
+--------+"""


def test_golden_frame_of_a_tiny_world():
    env = VecEnv(make_world(base=TINY), 1)
    env.reset()
    text = render_frame(env, width=8, height=6, trail=[(0.25, 0.25), (0.25, 0.75)],
                        header={"step": 0, "waypoint": "1 of 1"})
    head, *rows = text.split("\n")
    assert head == "step 0  waypoint 1 of 1"
    assert "\n".join(rows) == GOLDEN


@pytest.mark.parametrize("heading_deg, dc, dr, ch", [
    (0, 1, 0, ">"), (45, 1, -1, "/"), (90, 0, -1, "^"), (135, -1, -1, "\\"), (180, -1, 0, "<"),
    (-135, -1, 1, "/"), (-90, 0, 1, "v"), (-40, 1, 1, "\\")])
def test_heading_marker_sits_in_the_neighbour_cell_it_points_to(heading_deg, dc, dr, ch):
    world = make_world({"robot.start": {"x": 2.25, "y": 1.25, "heading_deg": heading_deg},
                        "obstacles": [], "walls": []}, base=TINY)
    env = VecEnv(world, 1)
    env.reset()
    rows = frame_rows(env, width=8, height=6)[1:-1]
    c, r = 4, 3  # (2.25, 1.25)
    assert rows[r][1 + c] == "@"
    assert rows[r + dr][1 + c + dc] == ch


@pytest.mark.parametrize("cols, rows", [(8, 6), (20, 15)])
def test_a_rotated_box_fills_the_cells_whose_centres_are_inside(cols, rows):
    box = {"shape": "box", "center": [2.25, 1.25], "size": [2.0, 0.3], "heading_deg": 45}
    world = make_world({"obstacles": [box], "walls": [],
                        "robot.start": {"x": 0.5, "y": 2.6}}, base=TINY)
    env = VecEnv(world, 1)
    env.reset()
    grid = frame_rows(env, width=cols, height=rows)[1:-1]
    # slow reference: every cell centre rotated into the box frame by hand
    h, sx, sy = math.radians(45), 4 / cols, 3 / rows
    boxed = 0
    for r in range(rows):
        for c in range(cols):
            x, y = sx * (c + 0.5), 3 - sy * (r + 0.5)
            u = (x - 2.25) * math.cos(h) + (y - 1.25) * math.sin(h)
            v = -(x - 2.25) * math.sin(h) + (y - 1.25) * math.cos(h)
            inside = abs(u) <= 1.0 and abs(v) <= 0.15
            if grid[r][1 + c] in "X ":  # other layers (sensors, robot) may cover a cell
                assert (grid[r][1 + c] == "X") == inside, (r, c)
                boxed += inside
    assert boxed >= 3


@pytest.fixture(scope="module")
def room():
    return make_world()


def _policy(name, world):
    if name != "learned":
        return make_policy(name, world)
    # an untrained network acting everywhere (no Safe-State rule): every step is its argmax;
    # with these weights case 4 wanders 287 steps to the step cap, case 10 collides at 27
    rng = np.random.default_rng(1)
    return LearnedPolicy(init_params(16, 32, 6, "tanh", rng, "float32"), "tanh", hybrid=False)


@pytest.fixture(scope="module")
def room_eval(room):
    return {name: evaluate(room, _policy(name, room), 12, seed=4, worlds=5).records
            for name in ("random", "potential-field", "learned")}


@pytest.mark.slow
@pytest.mark.parametrize("name", ["random", "potential-field", "learned"])
@pytest.mark.parametrize("case", [4, 10])
def test_replaying_case_n_ends_as_evaluation_reported(room, room_eval, name, case):
    frames = list(replay(room, _policy(name, room), seed=4, case=case, every=25,
                         width=30, height=15))
    last = frames[-1]
    rec = room_eval[name]
    outcome = OUTCOME_NAMES[int(rec.outcome[case])]
    assert last.final and last.outcome == outcome
    assert last.step == int(rec.steps[case])
    assert f"episode ended: {outcome.upper()}" in last.text()
    assert f"after {int(rec.steps[case])} steps" in last.text()


def test_replay_yields_the_start_every_kth_step_and_the_end(room):
    frames = list(replay(room, make_policy("potential-field", room), seed=4, case=0, every=7,
                         width=30, height=15))
    steps = [f.step for f in frames]
    assert steps[0] == 0 and steps[-1] > steps[-2]
    assert steps[1:-1] == list(range(7, steps[-1], 7))
    assert not any(f.final for f in frames[:-1])


def test_replay_stops_after_steps_and_says_so(room):
    frames = list(replay(room, make_policy("goal", room), seed=4, case=0, steps=5, every=2,
                         width=30, height=15))
    assert [f.step for f in frames] == [0, 2, 4, 5]
    assert frames[-1].outcome is None and "stopped after 5 steps" in frames[-1].text()


def test_header_shows_step_class_action_reward_and_waypoint(room):
    frames = list(replay(room, make_policy("potential-field", room), seed=4, case=0, steps=3,
                         width=30, height=15))
    head = frames[1].header
    assert head[0].startswith("step 1/")
    for word in ("class ", "action ", "wheels ", "reward "):
        assert word in head[0]
    assert "d_min " in head[1] and "waypoint 1 of 3" in head[1]
    assert all(len(r) == 32 for r in frames[1].rows) and len(frames[1].rows) == 17


# --------------------------------------------------------------------------- the CLI


@pytest.mark.slow
def test_cli_render_of_case_n_ends_as_cli_eval_reported(tmp_path, capsys):
    import csv

    world = room_file(tmp_path)
    code, _, _ = run_navrl(["eval", world, "--policy", "potential-field", "--episodes", "6",
                         "--seed", "7", "--worlds", "4", "--csv", str(tmp_path / "e.csv")],
                        capsys)
    assert code == 0
    row = list(csv.DictReader((tmp_path / "e.csv").read_text().splitlines()))[5]
    code, out, _ = run_navrl(["render", world, "--policy", "potential-field", "--seed", "7",
                           "--case", "5", "--every", "1000", "--width", "30", "--height",
                           "15"], capsys)
    assert code == 0
    tail = out.rstrip().split("\n")
    assert f"episode ended: {row['outcome'].upper()}" in out
    assert f"after {row['steps']} steps" in out
    assert tail[-1].startswith("+---") and all(ord(c) < 128 for c in out)  # piped: plain ASCII


def test_cli_render_out_writes_the_frames(tmp_path, capsys):
    code, _, err = run_navrl(["render", room_file(tmp_path), "--policy", "goal", "--steps", "4",
                           "--every", "2", "--out", str(tmp_path / "f.txt")], capsys)
    assert code == 0 and "3 frames" in err
    text = (tmp_path / "f.txt").read_text()
    assert text.count("step ") == 3 and "stopped after 4 steps" in text


def test_cli_render_needs_a_policy_and_help_ends_with_an_example(tmp_path, capsys):
    code, _, err = run_navrl(["render", room_file(tmp_path)], capsys)
    assert code == 2 and "--weights PATH or --policy NAME" in err
    code, out, _ = run_navrl(["render", "--help"], capsys)
    assert code == 0 and out.strip().splitlines()[-1].strip().startswith("navrl render ")


@pytest.mark.parametrize("name", ["frames.txt", "frames"])
def test_render_out_of_a_non_picture_name_writes_the_text_frames(room, tmp_path, capsys, name):
    path = tmp_path / name
    code, _, err = run_navrl(["render", room_file(tmp_path), "--policy", "goal", "--seed", "4",
                              "--case", "2", "--every", "5", "--steps", "12", "--width", "30",
                              "--height", "15", "--out", str(path)], capsys)
    assert code == 0 and "frames)" in err
    frames = replay(room, make_policy("goal", room), seed=4, case=2, steps=12, every=5,
                    width=30, height=15)
    assert path.read_text() == "\n\n".join(f.text() for f in frames) + "\n"
