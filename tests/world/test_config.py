"""The world loader: bundled worlds load, every class of bad input gets its one-line message."""

from __future__ import annotations

import json
import tracemalloc
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from support import WORLDS

from navrl.errors import NavrlError, WorldError
from navrl.world import loader
from navrl.world.loader import (
    MAX_FILE_BYTES,
    apply_overrides,
    load_world,
    parse_world,
    world_to_dict,
)
from navrl.world.schema import REQUIRED, Robot, World, f

WORLD_FILES = sorted(WORLDS.glob("*.yaml")) + sorted((WORLDS / "heldout").glob("*.yaml")) \
    + sorted((WORLDS / "validation").glob("*.yaml"))
BASE = "missions: {A: [[5, 5], [8, 5]]}\n"


def load_text(tmp_path: Path, text: str | bytes) -> World:
    path = tmp_path / "w.yaml"
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return load_world(path)


# --------------------------------------------------------------------------- good files
@pytest.mark.parametrize("path", WORLD_FILES,
                         ids=[str(p.relative_to(WORLDS)) for p in WORLD_FILES])
def test_bundled_world_loads(path):
    world = load_world(path)
    assert world.source == str(path)
    assert world.missions


def test_bundled_worlds_exist():
    names = {p.name for p in WORLD_FILES}
    assert {"a.yaml", "b.yaml", "empty.yaml", "corridor.yaml", "crowded.yaml",
            "tiny.yaml"} <= names


def test_paper_world_protocol():
    a = load_world(WORLDS / "a.yaml")
    assert [m.name for m in a.missions] == ["A", "B"]
    assert [(e.mission, e.from_episode) for e in a.train.schedule] == [("A", 1), ("B", 201)]
    assert a.train.episodes == 400
    assert a.dynamic.random.count == 7
    b = load_world(WORLDS / "b.yaml")
    assert b.mission().name == "B" and b.train.schedule == () and b.train.episodes == 200
    # same room in both files
    assert (a.arena, a.walls, a.obstacles, a.dynamic) == (b.arena, b.walls, b.obstacles,
                                                          b.dynamic)


def test_minimal_world_takes_defaults(tmp_path):
    world = load_text(tmp_path, BASE)
    assert world.arena.width == 20.0 and world.agent.hidden == 32
    assert world.missions[0].waypoints == ((5.0, 5.0), (8.0, 5.0))
    assert isinstance(world.arena.width, float)


def test_ints_accepted_for_floats_and_integral_floats_for_ints(tmp_path):
    world = load_text(tmp_path, BASE + "arena: {width: 12}\nagent: {hidden: 64.0}\n")
    assert world.arena.width == 12.0 and isinstance(world.arena.width, float)
    assert world.agent.hidden == 64 and isinstance(world.agent.hidden, int)


def test_exponent_numbers_are_numbers(tmp_path):
    world = load_text(tmp_path, BASE + "agent: {lr: 1e-3}\n")
    assert world.agent.lr == pytest.approx(0.001)


def test_missions_keep_file_order(tmp_path):
    world = load_text(tmp_path, "missions: {Z: [[5, 5]], A: [[6, 6]], M: [[7, 7]]}\n")
    assert [m.name for m in world.missions] == ["Z", "A", "M"]


# --------------------------------------------------------------------------- bad values
BAD = [
    # id, YAML, dotted key, text the message must contain
    ("unknown-top", "missons: {A: [[5, 5]]}\n" + BASE, "missons",
     "unknown key (did you mean 'missions'?)"),
    ("unknown-nested", BASE + "sensors: {rnage: 3}\n", "sensors.rnage",
     "unknown key (did you mean 'range'?)"),
    ("unknown-deep", BASE + "dynamic: {random: {cuont: 3}}\n", "dynamic.random.cuont",
     "did you mean 'count'?"),
    ("unknown-in-list", BASE + "obstacles: [{shape: box, center: [3, 3], sise: [1, 1]}]\n",
     "obstacles[0].sise", "did you mean 'size'?"),
    ("unknown-no-match", BASE + "zzzz: 1\n", "zzzz", "allowed: arena, walls, obstacles"),
    ("negative", BASE + "robot: {radius: -0.3}\n", "robot.radius", "must be > 0 (got -0.3)"),
    ("zero", BASE + "episode: {dt: 0}\n", "episode.dt", "must be > 0 (got 0)"),
    ("above-max", BASE + "agent: {gamma: 1.0}\n", "agent.gamma", "must be < 1 (got 1.0)"),
    ("nan", BASE + "agent: {alpha: .nan}\n", "agent.alpha", "finite"),
    ("inf", BASE + "agent: {lr: .inf}\n", "agent.lr", "finite"),
    ("minus-inf-in-point", "missions: {A: [[5, -.inf]]}\n", "missions.A[0]", "finite"),
    ("bool-for-float", BASE + "robot: {radius: true}\n", "robot.radius",
     "must be a number (got true)"),
    ("bool-for-int", BASE + "agent: {hidden: false}\n", "agent.hidden",
     "must be an integer (got false)"),
    ("string-for-number", BASE + "robot: {radius: abc}\n", "robot.radius",
     "must be a number (got 'abc')"),
    ("fraction-for-int", BASE + "agent: {hidden: 1.5}\n", "agent.hidden",
     "must be an integer (got 1.5)"),
    ("number-for-bool", BASE + "agent: {hybrid: 1}\n", "agent.hybrid", "true or false"),
    ("point-too-long", BASE + "walls: [{start: [1, 2, 3], end: [4, 4]}]\n", "walls[0].start",
     "must be a list of 2 numbers"),
    ("waypoint-too-short", "missions: {A: [[5, 5], [5]]}\n", "missions.A[1]",
     "must be a list of 2 numbers"),
    ("point-not-list", BASE + "obstacles: [{shape: box, center: 3}]\n", "obstacles[0].center",
     "must be a list of 2 numbers"),
    ("section-not-mapping", BASE + "robot: 3\n", "robot", "must be a mapping"),
    ("list-not-list", BASE + "walls: {start: [1, 1]}\n", "walls", "must be a list"),
    ("missing-required", BASE + "walls: [{start: [1, 1]}]\n", "walls[0].end",
     "missing required key"),
    ("missing-missions", "arena: {width: 10}\n", "missions", "missing required key"),
    ("missions-empty", "missions: {}\n", "missions", "at least 1"),
    ("mission-no-waypoints", "missions: {A: []}\n", "missions.A", "at least 1"),
    ("missions-as-list", "missions: [[5, 5]]\n", "missions", "must be a mapping"),
    ("mission-name-number", "missions: {1: [[5, 5]]}\n", "missions.1", "quote it"),
    ("wrong-choice", BASE + "obstacles: [{shape: cube, center: [3, 3]}]\n",
     "obstacles[0].shape", "must be one of cylinder, box (got 'cube')"),
    ("wrong-choice-in-list", BASE + "dynamic: {random: {shapes: [box, cube]}}\n",
     "dynamic.random.shapes[1]", "must be one of cylinder, box (got 'cube')"),
    ("empty-choice-list", BASE + "dynamic: {random: {shapes: []}}\n", "dynamic.random.shapes",
     "at least 1"),
    ("source-not-settable", BASE + "source: x.yaml\n", "source", "unknown key"),
    # cross-field checks
    ("start-inside-obstacle", BASE + "obstacles: [{shape: cylinder, center: [1, 1], "
     "radius: 0.5}]\n", "robot.start", "inside obstacles[0]"),
    ("start-inside-box", BASE + "obstacles: [{shape: box, center: [1.2, 1], size: [1, 1]}]\n",
     "robot.start", "inside obstacles[0]"),
    ("start-too-close-to-wall", BASE + "walls: [{start: [0, 1.1], end: [4, 1.1]}]\n",
     "robot.start", "0.1 m from walls[0]"),
    ("start-outside-arena", BASE + "robot: {start: {x: 30, y: 1}}\n", "robot.start",
     "inside the arena"),
    ("waypoint-outside-arena", "missions: {A: [[5, 5], [25, 5]]}\n", "missions.A[1]",
     "inside the arena"),
    ("waypoint-on-boundary", "missions: {A: [[0.1, 5]]}\n", "missions.A[0]",
     "robot.radius"),
    ("waypoint-inside-obstacle", BASE + "obstacles: [{shape: cylinder, center: [8, 5]}]\n",
     "missions.A[1]", "inside obstacles[0]"),
    ("d_col-ge-d_warn", BASE + "thresholds: {d_col: 0.6}\n", "thresholds.d_col",
     "must be < thresholds.d_warn"),
    ("d_cozy-ge-range", BASE + "thresholds: {d_cozy: 2.5}\n", "thresholds.d_cozy",
     "must be < sensors.range"),
    ("d_col-below-radius", BASE + "thresholds: {d_col: 0.15}\n", "thresholds.d_col",
     "must be >= robot.radius"),
    ("levels-not-whole", BASE + "thresholds: {level_width: 0.3}\n", "thresholds.level_width",
     "whole number"),
    ("tunnelling-robot", BASE + "robot: {step_length: 0.5}\n", "robot.step_length",
     "pass through a wall"),
    ("tunnelling-obstacle", BASE + "dynamic: {random: {count: 2, speed: [0.1, 1.0]}}\n",
     "dynamic.random.speed", "pass through a wall"),
    ("tunnelling-listed", BASE + "dynamic: {obstacles: [{shape: box, center: [3, 8], "
     "motion: {kind: wander, speed: 2}}]}\n", "dynamic.obstacles[0].motion.speed",
     "pass through a wall"),
    ("schedule-unknown-mission", BASE + "train: {schedule: [{mission: C}]}\n",
     "train.schedule[0].mission", "unknown mission 'C'"),
    ("schedule-typo", "missions: {Alpha: [[5, 5]]}\ntrain: {schedule: [{mission: Alpah}]}\n",
     "train.schedule[0].mission", "did you mean 'Alpha'?"),
    ("schedule-not-from-1", BASE + "train: {schedule: [{mission: A, from_episode: 5}]}\n",
     "train.schedule[0].from_episode", "must start at episode 1"),
    ("schedule-not-increasing", "missions: {A: [[5, 5]], B: [[6, 6]]}\ntrain: {schedule: "
     "[{mission: A}, {mission: B, from_episode: 1}]}\n", "train.schedule[1].from_episode",
     "must be > the previous"),
    ("static-obstacle-moving", BASE + "obstacles: [{shape: box, center: [3, 8], "
     "motion: {kind: bounce, speed: 0.2}}]\n", "obstacles[0].motion.kind", "dynamic.obstacles"),
    ("dynamic-obstacle-static", BASE + "dynamic: {obstacles: [{shape: box, center: [3, 8]}]}\n",
     "dynamic.obstacles[0].motion.kind", "(got 'static')"),
    ("moving-without-speed", BASE + "dynamic: {obstacles: [{shape: box, center: [3, 8], "
     "motion: {kind: wander}}]}\n", "dynamic.obstacles[0].motion.speed", "must be > 0"),
    ("patrol-one-point", BASE + "dynamic: {obstacles: [{shape: box, center: [3, 8], "
     "motion: {kind: patrol, speed: 0.2, points: [[3, 8]]}}]}\n",
     "dynamic.obstacles[0].motion.points", "at least 2 points"),
    ("obstacle-outside-arena", BASE + "obstacles: [{shape: box, center: [30, 8]}]\n",
     "obstacles[0].center", "inside the arena"),
    ("box-size-zero", BASE + "obstacles: [{shape: box, center: [3, 8], size: [0, 1]}]\n",
     "obstacles[0].size", "> 0"),
    ("wall-zero-length", BASE + "walls: [{start: [3, 3], end: [3, 3]}]\n", "walls[0]",
     "zero length"),
    ("wall-outside-arena", BASE + "walls: [{start: [3, 3], end: [3, 21]}]\n", "walls[0].end",
     "inside the arena"),
    ("random-range-reversed", BASE + "dynamic: {random: {radius: [0.5, 0.2]}}\n",
     "dynamic.random.radius", "low <= high"),
    ("random-size-nonpositive", BASE + "dynamic: {random: {width: [0, 0.2]}}\n",
     "dynamic.random.width", "low must be > 0"),
    ("random-does-not-fit", "arena: {width: 3, height: 3}\nmissions: {A: [[2, 2]]}\n"
     "dynamic: {random: {count: 1, shapes: [cylinder], radius: [0.2, 1.2]}}\n",
     "dynamic.random", "does not fit"),
]


@pytest.mark.parametrize("text, key, message", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_value_names_key_and_problem(tmp_path, text, key, message):
    with pytest.raises(WorldError) as info:
        load_text(tmp_path, text)
    err = info.value
    assert err.key == key
    assert message in err.message
    assert err.file == str(tmp_path / "w.yaml")
    assert "\n" not in str(err)
    assert str(err) == f"{err.file}: {key}: {err.message}"


# --------------------------------------------------------------------------- bad files
FILE_BAD = [
    ("not-a-mapping", "- a\n- b\n", "top level must be a mapping"),
    ("scalar-root", "42\n", "top level must be a mapping"),
    ("syntax-error", "missions: {A: [[5, 5]]}\narena: {width: 10\nrobot: {}\n",
     "YAML syntax error at line 3"),
    ("bad-indent", BASE + "arena:\n  width: 10\n   height: 3\n", "YAML syntax error at line 4"),
    ("tab-indent", BASE + "arena:\n\twidth: 10\n", "at line 3"),
    ("duplicate-key", BASE + "robot: {radius: 0.2}\nrobot: {radius: 0.3}\n",
     "duplicate key 'robot' (first at line 2)"),
    ("duplicate-mission", "missions:\n  A: [[5, 5]]\n  A: [[6, 6]]\n",
     "line 3, column 3: duplicate key 'A' (first at line 2)"),
    ("duplicate-nested", BASE + "agent:\n  hidden: 3\n  lr: 0.1\n  hidden: 4\n",
     "at line 5, column 3: duplicate key 'hidden'"),
    ("alias", "p: &x [5, 5]\nmissions: {A: [*x]}\n", "aliases (*name) are not supported"),
    ("empty", "", "empty file"),
    ("only-comments", "# nothing\n\n", "empty file"),
    ("not-utf8", b"missions: {A: [[5, 5]]}\n# caf\xe9\n", "not UTF-8"),
    ("utf16", "missions: {A: [[5, 5]]}\n".encode("utf-16"), "not UTF-8"),
]


@pytest.mark.parametrize("text, message", [b[1:] for b in FILE_BAD], ids=[b[0] for b in FILE_BAD])
def test_bad_file_is_one_line_error(tmp_path, text, message):
    with pytest.raises(WorldError) as info:
        load_text(tmp_path, text)
    assert info.value.key == ""
    assert message in info.value.message
    assert str(info.value).startswith(str(tmp_path / "w.yaml") + ": ")
    assert "\n" not in str(info.value)


def test_alias_bomb_refused_quickly(tmp_path):
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, 10)]
    # refused at the first alias, before any expansion: a few MB at most, not 10^9 nodes
    tracemalloc.start()
    try:
        with pytest.raises(WorldError, match="aliases"):
            load_text(tmp_path, "\n".join(lines) + "\n" + BASE)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 5e6


def test_huge_file_refused_before_parsing(tmp_path):
    path = tmp_path / "huge.yaml"
    # not even valid YAML after the first line: a parse would report a syntax error instead
    path.write_bytes(BASE.encode() + b"[" * (MAX_FILE_BYTES + 1))
    with pytest.raises(WorldError, match="limited to") as info:
        load_world(path)
    assert "syntax" not in str(info.value)


def test_missing_file(tmp_path):
    with pytest.raises(WorldError, match="no such file") as info:
        load_world(tmp_path / "nope.yaml")
    assert info.value.file == str(tmp_path / "nope.yaml")


def test_directory(tmp_path):
    with pytest.raises(WorldError, match="directory"):
        load_world(tmp_path)


def test_world_error_is_navrl_error(tmp_path):
    with pytest.raises(NavrlError):
        load_world(tmp_path / "nope.yaml")


def test_parse_world_rejects_non_mapping():
    with pytest.raises(WorldError, match="top level must be a mapping"):
        parse_world([1, 2], "<x>")


# --------------------------------------------------------------------------- overrides
@pytest.fixture
def world(tmp_path):
    return load_text(tmp_path, BASE + "obstacles: [{shape: cylinder, center: [3, 8]}]\n")


def test_overrides_set_nested_values(world):
    new = apply_overrides(world, ["agent.hidden=64", "reward.r6=-0.6",
                                  "train.schedule=[{mission: A}]", "robot.start.x=2.5",
                                  "obstacles[0].radius=0.45", "agent.grad_clip=1e1"])
    assert new.agent.hidden == 64
    assert new.reward.r6 == -0.6
    assert [(e.mission, e.from_episode) for e in new.train.schedule] == [("A", 1)]
    assert new.robot.start.x == 2.5 and new.robot.start.y == world.robot.start.y
    assert new.obstacles[0].radius == 0.45
    assert new.agent.grad_clip == 10.0
    assert new.source == world.source
    # the original is untouched (frozen) and everything else kept
    assert world.agent.hidden == 32
    assert new.missions == world.missions and new.sensors == world.sensors


def test_override_null_and_new_mission(world):
    new = apply_overrides(world, ["agent.grad_clip=1", "agent.grad_clip=null",
                                  "missions.C=[[6, 6], [7, 7]]"])
    assert new.agent.grad_clip is None
    assert new.mission("C").waypoints == ((6.0, 6.0), (7.0, 7.0))


OVERRIDE_BAD = [
    ("unknown-nested", "agent.hiden=3", "agent.hiden", "did you mean 'hidden'?"),
    ("unknown-section", "agnt.hidden=3", "agnt", "did you mean 'agent'?"),
    ("bad-int", "agent.hidden=1.5", "agent.hidden", "must be an integer (got 1.5)"),
    ("bad-string", "agent.lr=fast", "agent.lr", "must be a number (got 'fast')"),
    ("bad-choice", "agent.activation=gelu", "agent.activation", "must be one of"),
    ("cross-field", "thresholds.d_col=0.7", "thresholds.d_col", "thresholds.d_warn"),
    ("unknown-mission", "train.schedule=[{mission: Q}]", "train.schedule[0].mission",
     "unknown mission 'Q'"),
    ("no-equals", "agent.hidden", "agent.hidden", "expected dotted.key=value"),
    ("bad-yaml", "agent.hidden=[1", "agent.hidden", "YAML syntax error"),
    ("not-a-section", "agent.hidden.x=1", "agent.hidden", "not a section"),
    ("index-out-of-range", "obstacles[3].radius=1", "obstacles[3]", "out of range"),
]


@pytest.mark.parametrize("assignment, key, message", [b[1:] for b in OVERRIDE_BAD],
                         ids=[b[0] for b in OVERRIDE_BAD])
def test_bad_override_names_set_and_key(world, assignment, key, message):
    with pytest.raises(WorldError) as info:
        apply_overrides(world, [assignment])
    assert info.value.file == "--set"
    assert info.value.key == key
    assert message in info.value.message


def test_no_overrides_returns_same_world(world):
    assert apply_overrides(world, []) is world


# --------------------------------------------------------------------------- round trip
@pytest.mark.parametrize("path", WORLD_FILES,
                         ids=[str(p.relative_to(WORLDS)) for p in WORLD_FILES])
def test_bundled_world_round_trips_through_yaml_and_json(path):
    world = load_world(path)
    data = world_to_dict(world)
    assert parse_world(json.loads(json.dumps(data)), "x") == world
    # mission order is meaningful (the first is the default): keep the mapping's order
    assert parse_world(yaml.safe_load(yaml.safe_dump(data, sort_keys=False)), "x") == world


finite = st.floats(allow_nan=False, allow_infinity=False)
inside = st.floats(0.5, 9.5, allow_nan=False)


@pytest.mark.slow
@settings(max_examples=60, deadline=None)
@given(hidden=st.integers(1, 4096), gamma=st.floats(0, 1, exclude_max=True),
       r6=st.floats(-10, 10), grad_clip=st.none() | st.floats(1e-6, 1e6),
       waypoints=st.lists(st.tuples(inside, inside), min_size=1, max_size=6),
       heading=finite.filter(lambda x: abs(x) < 1e6), hybrid=st.booleans(),
       explore=st.sampled_from(["boltzmann", "epsilon"]),
       wall_y=st.floats(3, 9.5))
def test_world_to_dict_round_trips(hidden, gamma, r6, grad_clip, waypoints, heading, hybrid,
                                   explore, wall_y):
    world = parse_world({
        "arena": {"width": 10, "height": 10},
        "walls": [{"start": [2, wall_y], "end": [8, wall_y]}],
        "robot": {"start": {"x": 1, "y": 1, "heading_deg": heading}},
        "agent": {"hidden": hidden, "gamma": gamma, "grad_clip": grad_clip,
                  "hybrid": hybrid, "exploration": explore},
        "reward": {"r6": r6},
        "missions": {"M": [list(p) for p in waypoints], "N": [[5, 1]]},
        "train": {"schedule": [{"mission": "N"}, {"mission": "M", "from_episode": 3}]},
    }, "<hyp>")
    data = world_to_dict(world)
    again = parse_world(json.loads(json.dumps(data)), "<again>")
    assert again == world
    assert again.agent.hidden == hidden and again.reward.r6 == r6
    assert world_to_dict(again) == data


# --------------------------------------------------------------------------- settings added later
# A schema as it will look once a setting is added: a field inside a section and a whole new
# section, both marked omit_default (module level, so the loader can resolve their type hints).
@dataclass(frozen=True)
class LaterTrail:
    length: int = f(10, "A later section's field.", ge=0)


@dataclass(frozen=True)
class LaterRobot(Robot):
    wheel_radius: float = f(0.05, "A later setting [m].", gt=0, omit_default=True)


@dataclass(frozen=True)
class LaterWorld(World):
    robot: LaterRobot = f(factory=LaterRobot, doc="The robot.")
    trail: LaterTrail = f(factory=LaterTrail, doc="A later section.", omit_default=True)


def later_world(**sections) -> World:
    return parse_world({"missions": {"A": [[5, 5], [8, 5]]}, **sections}, "<later>")


def test_a_setting_marked_omit_default_is_left_out_at_its_default(monkeypatch):
    today = world_to_dict(later_world())
    monkeypatch.setattr(loader, "World", LaterWorld)
    world = later_world(robot={"wheel_radius": 0.05})  # written out, but the default
    assert isinstance(world, LaterWorld) and world.robot.wheel_radius == 0.05
    data = world_to_dict(world)
    assert "wheel_radius" not in data["robot"] and "trail" not in data
    # what weights files embed, and so world_hash, is the schema's without the new settings
    assert json.dumps(data, sort_keys=True) == json.dumps(today, sort_keys=True)
    assert parse_world(json.loads(json.dumps(data)), "<again>") == world


def test_a_setting_marked_omit_default_is_written_when_set(monkeypatch):
    monkeypatch.setattr(loader, "World", LaterWorld)
    world = later_world(robot={"wheel_radius": 0.07}, trail={"length": 3})
    data = world_to_dict(world)
    assert data["robot"]["wheel_radius"] == 0.07 and data["trail"] == {"length": 3}
    again = parse_world(json.loads(json.dumps(data)), "<again>")
    assert again == world and again.robot.wheel_radius == 0.07 and again.trail.length == 3
    # --set reaches a left-out setting like any other
    assert apply_overrides(later_world(), ["trail.length=4"]).trail.length == 4


def test_a_required_field_cannot_be_marked_omit_default():
    with pytest.raises(TypeError, match="no default"):
        f(REQUIRED, "A required setting.", omit_default=True)


def test_a_text_read_again_gives_its_own_data_however_the_last_reader_changed_theirs(tmp_path):
    path = tmp_path / "w.yaml"
    path.write_text((WORLDS / "a.yaml").read_text())
    first = loader.read_yaml_file(str(path))
    first["arena"]["width"] = -1
    first["obstacles"].clear()
    assert loader.read_yaml_file(str(path)) == yaml.safe_load(path.read_text())
    assert (loader.world_to_dict(loader.load_world(str(path)))
            == loader.world_to_dict(loader.load_world(str(WORLDS / "a.yaml"))))
