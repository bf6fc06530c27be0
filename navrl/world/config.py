"""Typed configuration: one frozen dataclass per YAML section; load_world(path) -> World.

Every field carries its documentation and unit in ``metadata["doc"]`` and its constraint in
``metadata`` (``gt``, ``ge``, ``lt``, ``le``, ``choices``, ``min_len``, ``max_len``). The loader
walks these dataclasses generically, so one spelling per key, a did-you-mean for unknown keys at
every level, and ``--set a.b=value`` validated exactly like the YAML.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
import re
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from navrl.errors import WorldError
from navrl.kernels import geometry

Point = tuple[float, float]


def f(default: Any = None, doc: str = "", *, factory: Any = None, **check: Any) -> Any:
    """A documented, constrained dataclass field."""
    meta = {"doc": doc, **check}
    if factory is not None:
        return field(default_factory=factory, metadata=meta)
    return field(default=default, metadata=meta)


REQUIRED = object()  # marker for fields that have no default (the loader insists on them)


# --------------------------------------------------------------------------- geometry sections
@dataclass(frozen=True)
class Arena:
    width: float = f(20.0, "Arena extent along x [m]; the arena spans [0, width].", gt=0, le=1000)
    height: float = f(20.0, "Arena extent along y [m]; the arena spans [0, height].", gt=0, le=1000)
    boundary_walls: bool = f(True, "Put four walls on the arena boundary.")


@dataclass(frozen=True)
class Wall:
    start: Point = f(REQUIRED, "First end of the wall segment (x, y) [m].")
    end: Point = f(REQUIRED, "Second end of the wall segment (x, y) [m].")


@dataclass(frozen=True)
class Motion:
    kind: str = f("static", "How the obstacle moves.",
                  choices=("static", "bounce", "wander", "patrol"))
    speed: float = f(0.0, "Speed along its path [m/s].", ge=0, le=50)
    heading_deg: float | None = f(None, "bounce: initial direction of travel [deg]; "
                                        "null = drawn at random each episode.")
    points: tuple[Point, ...] = f((), "patrol: the points visited in a loop (x, y) [m].",
                                  max_len=1000)


@dataclass(frozen=True)
class Obstacle:
    shape: str = f(REQUIRED, "cylinder or box.", choices=("cylinder", "box"))
    center: Point = f(REQUIRED, "Centre (x, y) [m] at the start of an episode.")
    radius: float = f(0.3, "cylinder: radius [m].", gt=0, le=100)
    size: Point = f((0.6, 0.4), "box: (length along its heading, width) [m].")
    heading_deg: float = f(0.0, "box: orientation of its length axis [deg].")
    motion: Motion = f(factory=Motion, doc="Motion model; static when omitted.")


@dataclass(frozen=True)
class RandomObstacles:
    count: int = f(0, "How many obstacles to draw anew each episode.", ge=0, le=500)
    shapes: tuple[str, ...] = f(("cylinder", "box"), "Shapes, assigned to obstacle i as "
                                "shapes[i % len(shapes)].", choices=("cylinder", "box"),
                                min_len=1)
    radius: Point = f((0.2, 0.5), "cylinder radius range (low, high) [m].")
    length: Point = f((0.4, 1.0), "box length range (low, high) [m].")
    width: Point = f((0.3, 0.6), "box width range (low, high) [m].")
    speed: Point = f((0.1, 0.4), "speed range (low, high) [m/s].")
    motion: str = f("wander", "Motion model of every drawn obstacle.",
                    choices=("static", "bounce", "wander"))
    clearance: float = f(0.5, "Minimum free gap to other obstacles, walls, the robot's start "
                              "and every waypoint when placed [m].", ge=0)


@dataclass(frozen=True)
class Dynamic:
    obstacles: tuple[Obstacle, ...] = f((), "Moving obstacles listed one by one.", max_len=500)
    random: RandomObstacles = f(factory=RandomObstacles, doc="Obstacles drawn each episode.")


# --------------------------------------------------------------------------- robot and sensing
@dataclass(frozen=True)
class Pose:
    x: float = f(REQUIRED, "x [m].")
    y: float = f(REQUIRED, "y [m].")
    heading_deg: float = f(0.0, "Heading [deg], 0 = +x, counter-clockwise positive.")


@dataclass(frozen=True)
class Robot:
    radius: float = f(0.2, "Robot disc radius [m].", gt=0, le=10)
    wheel_base: float = f(0.3, "Distance between the two wheels [m]. Sets the wheel speeds "
                               "reported for each step (Sim.wheel_speeds: gym info "
                               "['wheel_speeds'], the render status line); the motion, each "
                               "action's arc, does not depend on it.", gt=0, le=10)
    step_length: float = f(0.2, "Step length L: distance travelled per action [m].", gt=0, le=10)
    goal_turn_max_deg: float | None = f(
        None, "The Safe-State move (GOAL): the largest turn toward the waypoint in one step "
              "[deg]. null = face it at once, then step (SPEC.md's reading); 60 = no sharper "
              "than L60/R60, an arc like the other actions.", gt=0, le=180)
    start: Pose = f(factory=lambda: Pose(1.0, 1.0, 0.0), doc="Start pose of every episode.")


@dataclass(frozen=True)
class Sensors:
    sectors: int = f(7, "Number of sensor sectors (the paper's state has 7).", ge=7, le=7)
    sector_width_deg: float = f(30.0, "Angular width of each sector [deg]; sectors are "
                                      "centred at -90, -60, ..., 90 deg.", gt=0, le=60)
    rays_per_sector: int = f(3, "Rays cast per sector, spread evenly across it.", ge=1, le=64)
    range: float = f(2.0, "Sensor range d_bou [m]: the boundary of the Safe State.", gt=0,
                     le=100)
    noise_std: float = f(0.0, "Standard deviation of Gaussian range noise [m].", ge=0, le=100)


@dataclass(frozen=True)
class Thresholds:
    d_col: float = f(0.25, "Collision distance d_col from the robot's centre [m].", gt=0)
    d_warn: float = f(0.6, "Warning distance d_warn [m].", gt=0)
    d_cozy: float = f(1.0, "Cozy distance d_cozy [m].", gt=0)
    d_win: float = f(0.3, "Winning radius d_win around a waypoint [m].", gt=0)
    level_width: float = f(0.2, "Distance-level width q [m]: l(d) = min(floor(d/q), N), "
                                "N = round(d_bou / q).", gt=0)


@dataclass(frozen=True)
class Perception:
    target_regions: str = f("front7", "front7: regions 1-7 = the seven sectors, 8 rear-left, "
                                      "9 rear-right; uniform9: nine 40 deg sectors.",
                            choices=("front7", "uniform9"))
    target_detection: str = f("line_of_sight", "I = 1 when the waypoint is within d_bou and "
                                               "visible (line_of_sight) or just within range.",
                              choices=("line_of_sight", "range"))
    encoding: str = f("scaled", "scaled: the paper's 16 values in [0, 1]; onehot: V one-hot "
                                "(24 values).", choices=("scaled", "onehot"))


@dataclass(frozen=True)
class Mission:
    name: str = f(REQUIRED, "Mission name (used by --mission and schedules).")
    waypoints: tuple[Point, ...] = f(REQUIRED, "Waypoints visited in order (x, y) [m].",
                                     min_len=1, max_len=10000)


@dataclass(frozen=True)
class Episode:
    dt: float = f(0.5, "Time step [s]: one action lasts dt.", gt=0, le=60)
    step_cap_factor: float = f(3.0, "Step cap = ceil(factor x optimal tour length / L).", gt=0,
                               le=1000)
    step_cap: int | None = f(None, "Explicit step cap [steps]; overrides step_cap_factor.", ge=1,
                             le=10_000_000)


@dataclass(frozen=True)
class Reward:
    r1: float = f(-1.0, "Reward for reaching the Failure State (R1, a collision). Table 1: -1.",
                  ge=-100, le=0)
    r7: float = f(0.6, "Reward for Dangerous -> Safe (R7), a transition Table 1 does not list; "
                       "read like R5 (DS -> CS).", ge=-10, le=10)
    r6: float = f(0.0, "Reward for Cozy -> Dangerous (R6). The paper prints 0; -0.6 is the "
                       "lost-sign reading.", ge=-10, le=10)
    step_cost: float = f(0.0, "Cost subtracted each step spent in a non-safe state.", ge=0, le=10)
    progress: float = f(0.0, "Weight of the progress term: metres gained toward the waypoint.",
                        ge=0, le=100)


# --------------------------------------------------------------------------- learning sections
@dataclass(frozen=True)
class ScheduleEntry:
    mission: str = f(REQUIRED, "Mission name.")
    from_episode: int = f(1, "First episode (1-based) that runs this mission.", ge=1)


@dataclass(frozen=True)
class Agent:
    hidden: int = f(32, "Hidden units of the three-layer network.", ge=1, le=4096)
    activation: str = f("tanh", "Hidden activation.", choices=("tanh", "relu", "sigmoid"))
    dtype: str = f("float64", "Network float type.", choices=("float32", "float64"))
    alpha: float = f(0.5, "Eq. 4 learning rate alpha.", gt=0, le=1)
    gamma: float = f(0.9, "Discount factor gamma.", ge=0, lt=1)
    lr: float = f(0.01, "SGD step size eta.", gt=0, le=10)
    optimizer: str = f("sgd", "Optimiser.", choices=("sgd", "momentum", "adam"))
    momentum: float = f(0.9, "Momentum coefficient (optimizer: momentum).", ge=0, lt=1)
    grad_clip: float | None = f(None, "Clip the gradient's global norm to this value.", gt=0)
    loss: str = f("squared", "Loss on the taken action's output.", choices=("squared", "huber"))
    exploration: str = f("boltzmann", "Exploration rule.", choices=("boltzmann", "epsilon"))
    explore_start: float = f(1.0, "Temperature (boltzmann) or epsilon at episode 1.", ge=0)
    explore_decay: float = f(0.99, "Multiplied into the exploration value each episode.",
                             gt=0, le=1)
    explore_min: float = f(0.05, "Floor of the exploration value.", ge=0)
    hybrid: bool = f(True, "Safe State: head straight for the waypoint (the paper's rule); "
                           "false lets the network act everywhere.")
    learn_safe_state: bool = f(False, "Also learn from Safe-State steps, each labelled with the "
                                      "network action whose turn is nearest the move made; "
                                      "false: only the network's own choices train (SPEC).")
    # dqn profile
    replay_size: int = f(50000, "dqn: replay buffer capacity [transitions].", ge=1,
                         le=10_000_000)
    batch_size: int = f(64, "dqn: minibatch size.", ge=1, le=65536)
    learning_starts: int = f(1000, "dqn: transitions stored before learning starts.", ge=0)
    train_every: int = f(1, "dqn: environment steps between updates.", ge=1)
    target_update: int = f(500, "dqn: updates between target-network copies.", ge=1)
    double_q: bool = f(True, "dqn: double Q-learning target.")


@dataclass(frozen=True)
class Train:
    profile: str = f("paper", "paper: online single-sample SGD on Eq. 4; dqn: replay, target "
                              "network, minibatches.", choices=("paper", "dqn"))
    episodes: int = f(400, "Training episodes.", ge=1, le=10_000_000)
    worlds: int = f(1, "Worlds stepped at once (B), all feeding one network.", ge=1, le=65536)
    seed: int = f(0, "Run seed.", ge=0)
    schedule: tuple[ScheduleEntry, ...] = f((), "Which mission runs from which episode; "
                                                "empty = the first mission throughout.")
    checkpoint_every: int = f(50, "Episodes between checkpoints.", ge=1)


# --------------------------------------------------------------------------- the whole world
@dataclass(frozen=True)
class World:
    arena: Arena = f(factory=Arena, doc="The arena.")
    walls: tuple[Wall, ...] = f((), "Static wall segments.", max_len=10000)
    obstacles: tuple[Obstacle, ...] = f((), "Static cylinders and boxes (motion must be "
                                            "static).", max_len=10000)
    dynamic: Dynamic = f(factory=Dynamic, doc="Moving obstacles.")
    robot: Robot = f(factory=Robot, doc="The robot.")
    sensors: Sensors = f(factory=Sensors, doc="The seven range sensors.")
    thresholds: Thresholds = f(factory=Thresholds, doc="Distance thresholds of the state classes.")
    perception: Perception = f(factory=Perception, doc="State encoding choices.")
    missions: tuple[Mission, ...] = f(REQUIRED, "Named missions (ordered waypoint tours).",
                                      min_len=1, max_len=1000)
    episode: Episode = f(factory=Episode, doc="Episode timing and cap.")
    reward: Reward = f(factory=Reward, doc="Reward options beyond Table 1.")
    agent: Agent = f(factory=Agent, doc="Network and Q-learning settings.")
    train: Train = f(factory=Train, doc="Training run settings.")
    source: str = field(default="<memory>", compare=False, metadata={"doc": "", "internal": True})

    def mission(self, name: str | None = None) -> Mission:
        """The named mission, or the first one when ``name`` is None."""
        if name is None:
            return self.missions[0]
        for m in self.missions:
            if m.name == name:
                return m
        raise KeyError(name)

    @property
    def levels(self) -> int:
        """N, the number of distance levels: round(d_bou / q)."""
        return max(1, round(self.sensors.range / self.thresholds.level_width))


# =========================================================================== the loader
# Everything below turns YAML (or ``--set key=value``) into the dataclasses above, generically:
# it walks the fields with their type hints and metadata, so a new field needs no loader code.

# Pure-Python YAML parses ~30 KB/s and keeps ~400 bytes per input byte: 128 KiB is ~4 s and
# ~55 MB at worst, and sixty times the largest bundled world.
MAX_FILE_BYTES = 128 * 1024
MAX_DEPTH = 32  # YAML nesting; a world needs 5, and deep nesting would exhaust the stack
OVERRIDE_FILE = "--set"

# A list of dataclasses written in YAML as a mapping: {name: value} -> Cls(name, value).
_MAPPED = {Mission: ("name", "waypoints")}


class _Refused(yaml.MarkedYAMLError):
    """Valid YAML that navrl refuses (duplicate keys, aliases)."""


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader that refuses aliases (no alias bombs), duplicate keys and deep nesting."""

    _depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise _Refused(
                None, None, "aliases (*name) are not supported; write the value out",
                event.start_mark)
        if self._depth >= MAX_DEPTH:
            raise _Refused(None, None, f"nested deeper than {MAX_DEPTH} levels",
                           self.peek_event().start_mark)
        self._depth += 1
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def fetch_flow_collection_start(self, TokenClass: Any) -> None:
        # the scanner looks ahead over a run of '[' or '{' (each could start a key): refuse
        # deep flow nesting here, before that look-ahead turns quadratic
        if self.flow_level >= MAX_DEPTH:
            raise _Refused(None, None, f"nested deeper than {MAX_DEPTH} levels",
                           self.get_mark())
        super().fetch_flow_collection_start(TokenClass)

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                hash(key)
            except TypeError:
                continue  # the base class reports unhashable keys
            line = key_node.start_mark.line + 1
            if key in seen:
                raise _Refused(
                    None, None, f"duplicate key {key!r} (first at line {seen[key]})",
                    key_node.start_mark)
            seen[key] = line
        return super().construct_mapping(node, deep=deep)


# YAML 1.1 reads 1e-3 as a string; accept the exponent form people actually write.
_StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"))


def _yaml_message(exc: yaml.YAMLError) -> str:
    """One line: where in the text, and what went wrong."""
    mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    problem = getattr(exc, "problem", None) or str(exc)
    problem = " ".join(str(problem).split())
    what = "refused YAML" if isinstance(exc, _Refused) else "YAML syntax error"
    if mark is None:
        return f"{what}: {problem}"
    return f"{what} at line {mark.line + 1}, column {mark.column + 1}: {problem}"


def _parse_yaml(text: str, file: str, key: str = "") -> Any:
    try:
        return yaml.load(text, Loader=_StrictLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as exc:
        raise WorldError(file, key, _yaml_message(exc)) from None


def load_world(path: str | os.PathLike[str]) -> World:
    """Read, parse and validate a world file; errors name the file and the dotted key."""
    file = str(path)
    p = Path(path)
    if not p.exists():
        raise WorldError(file, "", "no such file")
    if p.is_dir():
        raise WorldError(file, "", "is a directory, not a world file")
    try:
        size = p.stat().st_size
        if size > MAX_FILE_BYTES:
            raise WorldError(file, "", f"file is {size} bytes; world files are limited to "
                                       f"{MAX_FILE_BYTES} bytes")
        raw = p.read_bytes()
    except OSError as exc:
        raise WorldError(file, "", f"cannot read: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise WorldError(file, "", f"not UTF-8 text (bad byte at offset {exc.start})") from None
    data = _parse_yaml(text, file)
    if data is None:
        raise WorldError(file, "", "empty file (a world needs at least 'missions')")
    return parse_world(data, file)


def parse_world(data: Any, source: str) -> World:
    """Validate already-parsed YAML data (a mapping) into a World whose source is ``source``."""
    world = _to_world(data, source)
    return dataclasses.replace(world, source=source)


def _to_world(data: Any, file: str) -> World:
    if not isinstance(data, dict):
        raise WorldError(file, "", f"the top level must be a mapping of sections "
                                   f"(got {_kind(data)})")
    world = _convert_dataclass(World, data, "", file)
    _check_world(world, file)
    return world


def apply_overrides(world: World, assignments: list[str]) -> World:
    """Apply ``dotted.key=value`` assignments (value in YAML syntax), validated like the file.

    Keys may index lists (``obstacles[0].radius=0.5``); missions are keyed by name
    (``missions.A=[[1, 1], [5, 5]]``). Errors are reported against the file ``--set``.
    """
    if not assignments:
        return world
    data = world_to_dict(world)
    for assignment in assignments:
        key, sep, text = assignment.partition("=")
        key = key.strip()
        if not sep or not key:
            raise WorldError(OVERRIDE_FILE, assignment, "expected dotted.key=value")
        _set_path(data, key, _parse_yaml(text, OVERRIDE_FILE, key))
    new = _to_world(data, OVERRIDE_FILE)
    return dataclasses.replace(new, source=world.source)


_PART = re.compile(r"([^.\[\]]+)((?:\[\d+\])*)")


def _set_path(data: dict[str, Any], key: str, value: Any) -> None:
    steps: list[str | int] = []
    for part in key.split("."):
        m = _PART.fullmatch(part)
        if m is None:
            raise WorldError(OVERRIDE_FILE, key, "malformed key (expected a.b[0].c=value)")
        steps.append(m.group(1))
        steps.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    node: Any = data
    where = ""
    for step, nxt in zip(steps, steps[1:] + [None]):
        last = nxt is None
        if isinstance(step, int):
            where += f"[{step}]"
            if not isinstance(node, list):
                raise WorldError(OVERRIDE_FILE, where, "is not a list")
            if step >= len(node):
                raise WorldError(OVERRIDE_FILE, where,
                                 f"index out of range (the list has {len(node)} entries)")
        else:
            where += f".{step}" if where else step
            if not isinstance(node, dict):
                raise WorldError(OVERRIDE_FILE, where.rpartition(".")[0] or where,
                                 "is not a section")
            if not last and step not in node:
                node[step] = [] if isinstance(nxt, int) else {}
        if last:
            node[step] = value
        else:
            node = node[step]


def world_to_dict(world: World) -> dict[str, Any]:
    """Plain YAML/JSON-serialisable data that parse_world turns back into an equal World."""
    return _unconvert(world)


def _unconvert(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        out: dict[str, Any] = {}
        for fl in dataclasses.fields(value):
            if fl.metadata.get("internal"):
                continue
            item = getattr(value, fl.name)
            if isinstance(item, tuple) and item and type(item[0]) in _MAPPED:
                name_field, value_field = _MAPPED[type(item[0])]
                out[fl.name] = {getattr(x, name_field): _unconvert(getattr(x, value_field))
                                for x in item}
            else:
                out[fl.name] = _unconvert(item)
        return out
    if isinstance(value, tuple):
        return [_unconvert(x) for x in value]
    return value


# --------------------------------------------------------------------------- conversion
def _show(value: Any, limit: int = 60) -> str:
    """A value as the user wrote it, YAML-ish and short."""
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif value is None:
        text = "null"
    elif isinstance(value, str):
        text = repr(value)
    elif isinstance(value, float):
        text = "nan" if math.isnan(value) else repr(value)
    elif isinstance(value, (list, tuple)):
        text = "[" + ", ".join(_show(v, limit) for v in value) + "]"
    elif isinstance(value, dict):
        text = "{" + ", ".join(f"{_show(k)}: {_show(v, limit)}" for k, v in value.items()) + "}"
    else:
        text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _kind(value: Any) -> str:
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return "a list"
    return _show(value)


def _join(key: str, name: str) -> str:
    return f"{key}.{name}" if key else name


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _convert_dataclass(cls: type, data: Any, key: str, file: str) -> Any:
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise WorldError(file, key, f"must be a mapping of keys to values (got {_kind(data)})")
    hints = typing.get_type_hints(cls)
    fields = {fl.name: fl for fl in dataclasses.fields(cls) if not fl.metadata.get("internal")}
    for name in data:
        if name not in fields:
            allowed = list(fields)
            close = difflib.get_close_matches(str(name), allowed, n=1)
            hint = (f"did you mean {close[0]!r}?" if close
                    else "allowed: " + ", ".join(allowed))
            raise WorldError(file, _join(key, str(name)), f"unknown key ({hint})")
    kwargs = {}
    for name, fl in fields.items():
        sub = _join(key, name)
        if name in data:
            kwargs[name] = _convert(data[name], hints[name], fl.metadata, sub, file)
        elif fl.default is REQUIRED:
            raise WorldError(file, sub, "missing required key")
    return cls(**kwargs)


def _convert(value: Any, tp: Any, meta: Any, key: str, file: str) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return _convert(value, inner, meta, key, file)
    if dataclasses.is_dataclass(tp):
        return _convert_dataclass(tp, value, key, file)
    if origin is tuple and len(args) == 2 and args[1] is Ellipsis:
        return _convert_sequence(value, args[0], meta, key, file)
    if tp == Point:
        return _convert_point(value, key, file)
    if tp is float or tp is int:
        number = _check_bounds(_convert_number(value, tp, key, file), meta, key, file)
        return float(number) if tp is float else number
    if tp is bool:
        if not isinstance(value, bool):
            raise WorldError(file, key, f"must be true or false (got {_show(value)})")
        return value
    if tp is str:
        return _convert_str(value, meta, key, file)
    raise TypeError(f"config type {tp!r} at {key} has no loader")  # a programming error


def _convert_number(value: Any, tp: type, key: str, file: str) -> float | int:
    what = "an integer" if tp is int else "a number"
    if not _is_number(value):
        raise WorldError(file, key, f"must be {what} (got {_show(value)})")
    if not math.isfinite(value):
        raise WorldError(file, key, f"must be a finite number (got {_show(value)})")
    if tp is int:
        if isinstance(value, float):
            if not value.is_integer():
                raise WorldError(file, key, f"must be an integer (got {_show(value)})")
            value = int(value)
    return value  # as written (an int stays an int), so messages show the user's spelling


def _check_bounds(value: float | int, meta: Any, key: str, file: str) -> float | int:
    for name, op, ok in (("gt", ">", lambda v, b: v > b), ("ge", ">=", lambda v, b: v >= b),
                         ("lt", "<", lambda v, b: v < b), ("le", "<=", lambda v, b: v <= b)):
        if name in meta and not ok(value, meta[name]):
            raise WorldError(file, key, f"must be {op} {meta[name]} (got {_show(value)})")
    return value


def _convert_str(value: Any, meta: Any, key: str, file: str) -> str:
    choices = meta.get("choices")
    if not isinstance(value, str):
        if choices:
            raise WorldError(file, key, f"must be one of {', '.join(choices)} "
                                        f"(got {_show(value)})")
        raise WorldError(file, key, f"must be a string (got {_show(value)})")
    if choices and value not in choices:
        raise WorldError(file, key, f"must be one of {', '.join(choices)} (got {value!r})")
    return value


def _convert_point(value: Any, key: str, file: str) -> Point:
    if (not isinstance(value, (list, tuple)) or len(value) != 2
            or not all(_is_number(v) for v in value)):
        raise WorldError(file, key, f"must be a list of 2 numbers [x, y] (got {_show(value)})")
    if not all(math.isfinite(v) for v in value):
        raise WorldError(file, key, f"must be a list of 2 finite numbers (got {_show(value)})")
    return (float(value[0]), float(value[1]))


def _convert_sequence(value: Any, elem: Any, meta: Any, key: str, file: str) -> tuple:
    if value is None:
        value = []
    if elem in _MAPPED:
        value = _unmap(elem, value, key, file)
        keys = [_join(key, str(v[_MAPPED[elem][0]])) for v in value]
    else:
        if not isinstance(value, (list, tuple)):
            raise WorldError(file, key, f"must be a list (got {_kind(value)})")
        keys = [f"{key}[{i}]" for i in range(len(value))]
    if "min_len" in meta and len(value) < meta["min_len"]:
        raise WorldError(file, key, f"must have at least {meta['min_len']} "
                                    f"entr{'y' if meta['min_len'] == 1 else 'ies'} "
                                    f"(got {len(value)})")
    if "max_len" in meta and len(value) > meta["max_len"]:
        raise WorldError(file, key, f"must have at most {meta['max_len']} entries "
                                    f"(got {len(value)})")
    elem_meta = {"choices": meta["choices"]} if "choices" in meta else {}
    if elem in _MAPPED:
        # errors inside a mapped entry are reported at missions.A, missions.A[3]
        name_field, value_field = _MAPPED[elem]
        hints = typing.get_type_hints(elem)
        fields = {fl.name: fl for fl in dataclasses.fields(elem)}
        return tuple(elem(**{name_field: v[name_field],
                             value_field: _convert(v[value_field], hints[value_field],
                                                   fields[value_field].metadata, k, file)})
                     for v, k in zip(value, keys))
    return tuple(_convert(v, elem, elem_meta, k, file) for v, k in zip(value, keys))


def _unmap(elem: type, value: Any, key: str, file: str) -> list[dict[str, Any]]:
    name_field, value_field = _MAPPED[elem]
    if not isinstance(value, dict):
        raise WorldError(file, key, f"must be a mapping of {name_field} to {value_field}, "
                                    f"e.g. {{A: [[2, 2], [18, 2]]}} (got {_kind(value)})")
    out = []
    for name, item in value.items():
        if not isinstance(name, str) or not name:
            raise WorldError(file, _join(key, str(name)),
                             f"{name_field} must be a non-empty string (got {_show(name)}); "
                             f"quote it")
        out.append({name_field: name, value_field: item})
    return out


# --------------------------------------------------------------------------- cross-field checks
@dataclass(frozen=True)
class StaticGeometry:
    """The world's static shapes as arrays: walls (boundary first, when on), cylinders, boxes.

    ``wall_a, wall_b (S, 2)``; ``circle_centers (M, 2), circle_radii (M,)``;
    ``box_centers (N, 2), box_half (N, 2)`` (half-length along heading, half-width),
    ``box_headings (N,)`` [rad]. ``*_keys`` name each shape's dotted key.
    """

    wall_a: Any
    wall_b: Any
    wall_keys: tuple[str, ...]
    circle_centers: Any
    circle_radii: Any
    circle_keys: tuple[str, ...]
    box_centers: Any
    box_half: Any
    box_headings: Any
    box_keys: tuple[str, ...]


def static_geometry(world: World) -> StaticGeometry:
    """Arrays of the static walls (with the arena boundary when on) and static obstacles."""
    w, h = world.arena.width, world.arena.height
    a: list[Point] = []
    b: list[Point] = []
    wkeys: list[str] = []
    if world.arena.boundary_walls:
        corners = [(0.0, 0.0), (w, 0.0), (w, h), (0.0, h)]
        for i in range(4):
            a.append(corners[i])
            b.append(corners[(i + 1) % 4])
            wkeys.append("arena.boundary_walls")
    for i, wall in enumerate(world.walls):
        a.append(wall.start)
        b.append(wall.end)
        wkeys.append(f"walls[{i}]")
    cyl = [(i, o) for i, o in enumerate(world.obstacles) if o.shape == "cylinder"]
    box = [(i, o) for i, o in enumerate(world.obstacles) if o.shape == "box"]
    return StaticGeometry(
        wall_a=np.array(a, dtype=float).reshape(-1, 2),
        wall_b=np.array(b, dtype=float).reshape(-1, 2),
        wall_keys=tuple(wkeys),
        circle_centers=np.array([o.center for _, o in cyl], dtype=float).reshape(-1, 2),
        circle_radii=np.array([o.radius for _, o in cyl], dtype=float),
        circle_keys=tuple(f"obstacles[{i}]" for i, _ in cyl),
        box_centers=np.array([o.center for _, o in box], dtype=float).reshape(-1, 2),
        box_half=np.array([o.size for _, o in box], dtype=float).reshape(-1, 2) / 2,
        box_headings=np.radians(np.array([o.heading_deg for _, o in box], dtype=float)),
        box_keys=tuple(f"obstacles[{i}]" for i, _ in box),
    )


def _clearances(geo: StaticGeometry, point: Point) -> list[tuple[float, str]]:
    """Distance from ``point`` to each static shape's surface (negative inside), with its key."""
    p = np.array([point], dtype=float)
    out: list[tuple[float, str]] = []
    if len(geo.wall_keys):
        d = geometry.point_segments(p, geo.wall_a[None], geo.wall_b[None])[0]
        out += list(zip(d.tolist(), geo.wall_keys))
    if len(geo.circle_keys):
        d = geometry.point_circles(p, geo.circle_centers[None], geo.circle_radii[None])[0]
        out += list(zip(d.tolist(), geo.circle_keys))
    if len(geo.box_keys):
        d = geometry.point_boxes(p, geo.box_centers[None], geo.box_half[None],
                                 geo.box_headings[None])[0]
        out += list(zip(d.tolist(), geo.box_keys))
    return out


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def _check_world(world: World, file: str) -> None:
    """Relations between fields that no single field's metadata can express."""
    tol = 1e-9
    W, H = world.arena.width, world.arena.height
    th, robot = world.thresholds, world.robot

    def fail(key: str, message: str) -> None:
        raise WorldError(file, key, message)

    def in_arena(p: Point, margin: float = 0.0) -> bool:
        return (margin - tol <= p[0] <= W - margin + tol
                and margin - tol <= p[1] <= H - margin + tol)

    arena_text = f"[0, {_fmt(W)}] x [0, {_fmt(H)}]"

    # distance thresholds: d_col < d_warn < d_cozy < d_bou, and the robot disc fits in d_col
    chain = [("thresholds.d_col", th.d_col), ("thresholds.d_warn", th.d_warn),
             ("thresholds.d_cozy", th.d_cozy), ("sensors.range", world.sensors.range)]
    for (ka, va), (kb, vb) in zip(chain, chain[1:]):
        if not va < vb:
            fail(ka, f"must be < {kb} = {_fmt(vb)} (got {_fmt(va)})")
    if th.d_col < robot.radius:
        fail("thresholds.d_col", f"must be >= robot.radius = {_fmt(robot.radius)} "
                                 f"(got {_fmt(th.d_col)})")
    ratio = world.sensors.range / th.level_width
    if abs(ratio - round(ratio)) > tol * max(1.0, ratio) or round(ratio) < 1:
        fail("thresholds.level_width", f"sensors.range / thresholds.level_width must be a "
                                       f"whole number of levels (got {_fmt(world.sensors.range)}"
                                       f" / {_fmt(th.level_width)} = {_fmt(ratio)})")

    # walls
    for i, wall in enumerate(world.walls):
        if math.dist(wall.start, wall.end) <= tol:
            fail(f"walls[{i}]", f"has zero length (start = end = {_show(wall.start)})")
        for end in ("start", "end"):
            p = getattr(wall, end)
            if not in_arena(p):
                fail(f"walls[{i}].{end}", f"must lie inside the arena {arena_text} "
                                          f"(got {_show(p)})")

    # obstacles
    def check_obstacle(o: Obstacle, key: str) -> None:
        if not in_arena(o.center):
            fail(f"{key}.center", f"must lie inside the arena {arena_text} "
                                  f"(got {_show(o.center)})")
        if o.shape == "box" and not (o.size[0] > 0 and o.size[1] > 0):
            fail(f"{key}.size", f"both entries must be > 0 (got {_show(o.size)})")

    for i, o in enumerate(world.obstacles):
        key = f"obstacles[{i}]"
        check_obstacle(o, key)
        if o.motion.kind != "static":
            fail(f"{key}.motion.kind", f"must be static here; list moving obstacles under "
                                       f"dynamic.obstacles (got {o.motion.kind!r})")
    for i, o in enumerate(world.dynamic.obstacles):
        key = f"dynamic.obstacles[{i}]"
        check_obstacle(o, key)
        m = o.motion
        if m.kind == "static":
            fail(f"{key}.motion.kind", "must be bounce, wander or patrol for a dynamic "
                                       "obstacle; list static ones under obstacles "
                                       "(got 'static')")
        if m.speed <= 0:
            fail(f"{key}.motion.speed", f"must be > 0 for a {m.kind} obstacle "
                                        f"(got {_fmt(m.speed)})")
        if m.kind == "patrol":
            if len(m.points) < 2:
                fail(f"{key}.motion.points", f"patrol needs at least 2 points "
                                             f"(got {len(m.points)})")
            for j, p in enumerate(m.points):
                if not in_arena(p):
                    fail(f"{key}.motion.points[{j}]", f"must lie inside the arena "
                                                      f"{arena_text} (got {_show(p)})")

    # random obstacles: ranges, and room to place the largest one
    rnd = world.dynamic.random
    for name in ("radius", "length", "width", "speed"):
        low, high = getattr(rnd, name)
        key = f"dynamic.random.{name}"
        if name == "speed":
            if low < 0:
                fail(key, f"low must be >= 0 (got {_show((low, high))})")
        elif low <= 0:
            fail(key, f"low must be > 0 (got {_show((low, high))})")
        if low > high:
            fail(key, f"must be (low, high) with low <= high (got {_show((low, high))})")
    if rnd.count > 0:
        if rnd.motion != "static" and rnd.speed[0] <= 0:
            fail("dynamic.random.speed", f"low must be > 0 for {rnd.motion} obstacles "
                                         f"(got {_show(rnd.speed)})")
        bound = max(rnd.radius[1] if "cylinder" in rnd.shapes else 0.0,
                    math.hypot(rnd.length[1], rnd.width[1]) / 2 if "box" in rnd.shapes
                    else 0.0)
        if 2 * (bound + rnd.clearance) >= min(W, H):
            fail("dynamic.random", f"the largest obstacle (bounding radius {_fmt(bound)} m) "
                                   f"plus clearance {_fmt(rnd.clearance)} m does not fit in "
                                   f"the {_fmt(W)} x {_fmt(H)} m arena")
        # even the smallest drawn obstacles, each keeping clearance / 2 all round, must fit
        # packed as densely as discs can be (hexagonal, pi / sqrt(12) of the area)
        low = min(rnd.radius[0] if "cylinder" in rnd.shapes else math.inf,
                  math.hypot(rnd.length[0], rnd.width[0]) / 2 if "box" in rnd.shapes
                  else math.inf)
        need = rnd.count * math.pi * (low + rnd.clearance / 2) ** 2
        room = math.pi / math.sqrt(12) * W * H
        if need > room:
            fail("dynamic.random.count", f"{rnd.count} obstacles of bounding radius >= "
                                         f"{_fmt(low)} m with clearance {_fmt(rnd.clearance)} m "
                                         f"need {_fmt(need)} m^2, more than the "
                                         f"{_fmt(room)} m^2 that fit in the {_fmt(W)} x "
                                         f"{_fmt(H)} m arena")

    # no tunnelling: one step of the robot plus one of the fastest obstacle stays under 2 d_col
    speeds = [(o.motion.speed, f"dynamic.obstacles[{i}].motion.speed")
              for i, o in enumerate(world.dynamic.obstacles)]
    if rnd.count > 0 and rnd.motion != "static":
        speeds.append((rnd.speed[1], "dynamic.random.speed"))
    vmax, vkey = max(speeds, default=(0.0, ""))
    dt = world.episode.dt
    reach = robot.step_length + vmax * dt
    if reach >= 2 * th.d_col:
        key = "robot.step_length" if robot.step_length >= 2 * th.d_col or not vkey else vkey
        fail(key, f"robot.step_length + max obstacle speed x episode.dt = "
                  f"{_fmt(robot.step_length)} + {_fmt(vmax)} x {_fmt(dt)} = {_fmt(reach)} m "
                  f"must be < 2 x thresholds.d_col = {_fmt(2 * th.d_col)} m, else the robot "
                  f"or an obstacle could pass through a wall between two steps")

    # robot start and waypoints against the static geometry
    geo = static_geometry(world)
    start = (robot.start.x, robot.start.y)
    if not in_arena(start):
        fail("robot.start", f"must lie inside the arena {arena_text} (got {_show(start)})")
    for dist, what in _clearances(geo, start):
        if dist <= th.d_col:
            where = "inside" if dist < 0 else f"{_fmt(dist)} m from"
            fail("robot.start", f"{_show(start)} is {where} {what}; the clearance must be > "
                                f"thresholds.d_col = {_fmt(th.d_col)} m")
    names: list[str] = []
    for mission in world.missions:
        mkey = f"missions.{mission.name}"
        if mission.name in names:
            fail(mkey, "duplicate mission name")
        names.append(mission.name)
        for j, p in enumerate(mission.waypoints):
            if not in_arena(p, robot.radius):
                fail(f"{mkey}[{j}]", f"must lie inside the arena at least robot.radius = "
                                     f"{_fmt(robot.radius)} m from its edge (got {_show(p)})")
            for dist, what in _clearances(geo, p):
                if dist < 0 and not what.startswith(("walls", "arena")):
                    fail(f"{mkey}[{j}]", f"{_show(p)} is inside {what}")

    # the training schedule
    previous = 0
    for i, entry in enumerate(world.train.schedule):
        key = f"train.schedule[{i}]"
        if entry.mission not in names:
            close = difflib.get_close_matches(entry.mission, names, n=1)
            hint = f"did you mean {close[0]!r}?" if close else "missions: " + ", ".join(names)
            fail(f"{key}.mission", f"unknown mission {entry.mission!r} ({hint})")
        if i == 0 and entry.from_episode != 1:
            fail(f"{key}.from_episode", f"the first entry must start at episode 1 "
                                        f"(got {entry.from_episode})")
        if entry.from_episode <= previous:
            fail(f"{key}.from_episode", f"must be > the previous entry's from_episode "
                                        f"{previous} (got {entry.from_episode})")
        previous = entry.from_episode
