"""The fuzzer's bounded-cost cases: huge integers at every numeric position of the bundled
worlds, and many static obstacles, load or fail in one line within a memory bound (traced
with tracemalloc; no wall-clock limit)."""

from __future__ import annotations

import copy
import tracemalloc

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from support import ROOT

from navrl.errors import WorldError
from navrl.world.loader import load_world, parse_world

WORLD_FILES = sorted((ROOT / "worlds").glob("*.yaml"))
PARSED = {p.name: yaml.safe_load(p.read_text()) for p in WORLD_FILES}
FUZZ = settings(max_examples=200, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow])
HUGE = [2**63, -(2**63) - 1, 2**70, 10**30, 10**400, -(10**400), 10**4000]


def numeric_paths(node, prefix=()):
    if isinstance(node, bool):
        return
    if isinstance(node, (int, float)):
        yield prefix
    elif isinstance(node, dict):
        for k, v in node.items():
            yield from numeric_paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from numeric_paths(v, prefix + (i,))


POSITIONS = [(name, path) for name, data in PARSED.items() for path in numeric_paths(data)]


def peak_megabytes(fn) -> tuple[float, object]:
    tracemalloc.start()
    try:
        try:
            result = fn()
        except WorldError as e:
            result = e
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return peak / 1e6, result


@pytest.mark.slow
@FUZZ
@given(position=st.sampled_from(POSITIONS), value=st.sampled_from(HUGE),
       as_text=st.booleans())
def test_a_huge_integer_anywhere_loads_or_is_one_line(tmp_path_factory, position, value,
                                                      as_text):
    name, path = position
    data = copy.deepcopy(PARSED[name])
    node = data
    for step in path[:-1]:
        node = node[step]
    node[path[-1]] = value
    if as_text:  # through the YAML reader (a 4001-digit integer is past Python's own limit)
        f = tmp_path_factory.mktemp("w") / name
        f.write_text(yaml.safe_dump(data).replace("!!python/long ", ""))
        mb, result = peak_megabytes(lambda: load_world(f))
    else:
        mb, result = peak_megabytes(lambda: parse_world(data, name))
    assert mb < 200, f"{mb:.0f} MB"
    if isinstance(result, WorldError):
        assert "\n" not in str(result)
        assert result.key, str(result)


def many(n: int, seed: int = 0) -> dict:
    import numpy as np

    rng = np.random.default_rng(seed)
    obstacles = [{"shape": "cylinder" if i % 2 else "box",
                  "center": [float(v) for v in rng.uniform(1.5, 58.5, 2)], "radius": 0.2,
                  "size": [0.4, 0.3]} for i in range(n)]
    return {"arena": {"width": 60, "height": 60}, "obstacles": obstacles,
            "robot": {"start": {"x": 0.5, "y": 0.5}}, "missions": {"A": [[59.5, 59.5]]}}


@pytest.mark.slow
@pytest.mark.parametrize("n", [1000, 2500, 5000])
def test_many_static_obstacles_are_refused_in_bounded_memory(n):
    mb, result = peak_megabytes(lambda: parse_world(many(n), "<fuzz>"))
    assert isinstance(result, WorldError) and "\n" not in str(result), result
    assert mb < 300, f"{mb:.0f} MB"
