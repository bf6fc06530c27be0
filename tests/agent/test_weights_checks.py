"""Weights that do not fit the network they would drive: more outputs than actions, an unknown
activation, a config of the wrong shape (refused by load_weights), and --init weights with
another hidden size, activation or carried setting (target regions with the same input count):
one line naming the file and the field, exit 2, nothing written."""

from __future__ import annotations

import copy
import json
import re

import numpy as np
import pytest
from support import WEIGHTS, WORLDS, run_navrl

from navrl.agent.weights import load_weights, save_weights
from navrl.errors import WeightsError

TINY = str(WORLDS / "tiny.yaml")
PARAMS, META = load_weights(WEIGHTS / "a-paper.npz")
NAV_PARAMS, NAV_META = load_weights(WEIGHTS / "navigator.npz")
BASE_META = {k: v for k, v in META.items()
             if k not in ("format_version", "layer_sizes", "dtype", "navrl_version")}


def write(tmp_path, params=None, **changes) -> str:
    meta = copy.deepcopy(BASE_META)
    for key, value in changes.items():
        node, parts = meta, key.split("__")
        for p in parts[:-1]:
            node = node[p]
        node[parts[-1]] = value
    path = tmp_path / "w.npz"
    save_weights(path, params or PARAMS, meta)
    return str(path)


def grown(outputs: int = 7, hidden: int = 32) -> dict:
    rng = np.random.default_rng(0)
    d = PARAMS["W1"].shape[0]
    return {"W1": rng.normal(size=(d, hidden)), "b1": np.zeros(hidden),
            "W2": rng.normal(size=(hidden, outputs)), "b2": np.zeros(outputs)}


def one_line(code, out, err, *fragments) -> None:
    assert code == 2 and out == ""
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    for fragment in fragments:
        assert fragment in err, err


def write_raw(tmp_path, text: str, params=None, name: str = "w.npz") -> str:
    """A weights file whose metadata is ``text`` as written (save_weights would refuse NaN or
    nesting JSON cannot encode)."""
    path = tmp_path / name
    arrays = dict(params or PARAMS)
    arrays["metadata"] = np.frombuffer(text.encode(), np.uint8)
    np.savez(path, **arrays)
    return str(path)


def full_meta(**changes) -> dict:
    return {**META, **changes}


BAD = {
    "7-outputs": (lambda tmp: write(tmp, grown(7)), "7 outputs"),
    "activation": (lambda tmp: write(tmp, activation="swish"), "activation 'swish'"),
    "activation-null": (lambda tmp: write(tmp, activation=None), "activation None"),
    "config-list": (lambda tmp: write(tmp, config=[1, 2]), "config is a list"),
    "config-robot": (lambda tmp: write(tmp, config__robot=5), "config.robot is a int"),
    # the carried settings obey the world file's schema: types, bounds, known keys
    "sensors-range-text": (lambda tmp: write(tmp, config__sensors__range="far"),
                           "config.sensors.range: must be a number (got 'far')"),
    "sensors-range-negative": (lambda tmp: write(tmp, config__sensors__range=-1.0),
                               "config.sensors.range: must be > 0"),
    "sensors-unknown-key": (lambda tmp: write(tmp, config__sensors__rnage=2.0),
                            "config.sensors.rnage: unknown key (did you mean 'range'?)"),
    "encoding-choice": (lambda tmp: write(tmp, config__perception__target_regions="all"),
                        "config.perception.target_regions: must be one of"),
    "hybrid-text": (lambda tmp: write(tmp, hybrid="no"), "hybrid 'no'"),
    "deep-json": (lambda tmp: write_raw(tmp, json.dumps(full_meta())[:-1] + ', "x": '
                                        + "[" * 5000 + "]" * 5000 + "}"),
                  "nested deeper than 32"),
    "nan-range": (lambda tmp: write_raw(tmp, json.dumps(full_meta(config={
        **META["config"], "sensors": {**META["config"]["sensors"], "range": float("nan")}}))),
        "config.sensors.range: must be a finite number (got nan)"),
}


@pytest.mark.parametrize("name", list(BAD))
def test_load_weights_refuses_metadata_the_network_cannot_be_run_by(tmp_path, name):
    make, fragment = BAD[name]
    path = make(tmp_path)
    with pytest.raises(WeightsError, match=re.escape(fragment)):
        load_weights(path)


@pytest.mark.parametrize("name", list(BAD))
@pytest.mark.parametrize("command", ["eval", "init"])
def test_bad_metadata_is_one_line_in_eval_and_init(tmp_path, capsys, name, command):
    make, fragment = BAD[name]
    path = make(tmp_path)
    argv = (["eval", "a", "--weights", path, "--episodes", "1"] if command == "eval" else
            ["train", "a", "--init", path, "--episodes", "1", "-q", "--out",
             str(tmp_path / "run")])
    one_line(*run_navrl(argv, capsys), path, fragment)
    assert not (tmp_path / "run" / "weights.npz").exists()


@pytest.mark.parametrize("make, argv, fragments", [
    (lambda tmp: write(tmp, grown(6, hidden=64)), [], ["64 hidden units", "agent.hidden=32"]),
    (lambda tmp: write(tmp), ["--set", "agent.hidden=48"], ["32 hidden units",
                                                             "agent.hidden=48"]),
    (lambda tmp: write(tmp, activation="relu", config__agent__activation="relu"), [],
     ["agent.activation", "relu", "tanh"]),
    (lambda tmp: write(tmp), ["--set", "agent.activation=sigmoid"], ["agent.activation"]),
    (lambda tmp: write(tmp, config__perception__target_regions="uniform9"), [],
     ["perception.target_regions", "uniform9", "front7"]),
], ids=["hidden-in-file", "hidden-in-run", "activation-in-file", "activation-in-run",
        "target-regions"])
def test_init_weights_of_another_network_are_refused_naming_the_field(tmp_path, capsys, make,
                                                                      argv, fragments):
    path = make(tmp_path)
    out = tmp_path / "run"
    code, stdout, err = run_navrl(["train", TINY, "--init", path, "--episodes", "1", "-q",
                                   "--out", str(out), *argv], capsys)
    one_line(code, stdout, err, path, *fragments)
    assert not (out / "weights.npz").exists()


def test_init_weights_of_the_same_network_still_start_a_run(tmp_path, capsys):
    code, _, err = run_navrl(["train", "b", "--init", "a-paper", "--episodes", "1", "-q",
                              "--out", str(tmp_path / "run")], capsys)
    assert code == 0, err


def navigator_file(tmp_path, drop: str | None = None, **navigator) -> str:
    meta = {**NAV_META, "navigator": {**NAV_META["navigator"], **navigator}}
    meta.pop(drop, None)
    return write_raw(tmp_path, json.dumps(meta), NAV_PARAMS, "nav.npz")


@pytest.mark.parametrize("make, fragment", [
    (lambda tmp: navigator_file(tmp, drop="activation"), "no activation"),
    (lambda tmp: navigator_file(tmp, margin="0.1"), "navigator.margin: must be a number"),
    (lambda tmp: navigator_file(tmp, prefer="0.1"), "navigator.prefer: must be a number"),
    (lambda tmp: navigator_file(tmp, blind_deg="20"), "navigator.blind_deg: must be a number"),
    (lambda tmp: navigator_file(tmp, margin=float("nan")),
     "navigator.margin: must be a finite number (got nan)"),
    (lambda tmp: navigator_file(tmp, margin=11.0), "navigator.margin: must be <= 10"),
    (lambda tmp: navigator_file(tmp, rear_deg="all"), "navigator.rear_deg: must be a list"),
    (lambda tmp: navigator_file(tmp, margni=0.1), "navigator.margni: unknown key"),
], ids=["no-activation", "margin-text", "prefer-text", "blind-text", "margin-nan",
        "margin-over", "rear-text", "typo"])
def test_a_navigator_file_carries_settings_a_world_file_could_hold(tmp_path, capsys, make,
                                                                   fragment):
    # the shield acts with these: a NaN margin would pass every comparison and collide
    path = make(tmp_path)
    with pytest.raises(WeightsError, match=re.escape(fragment)):
        load_weights(path)
    one_line(*run_navrl(["eval", "a", "--weights", path, "--episodes", "1"], capsys), path,
             fragment)


def test_the_shipped_navigator_still_loads_with_its_settings():
    from navrl.agent.navigator.policy import NavPolicy
    from navrl.world.schema import Navigator

    policy = NavPolicy.load(WEIGHTS / "navigator.npz")
    for name, value in NAV_META["navigator"].items():  # every key the file holds, as written
        got = getattr(policy.cfg, name)
        assert (list(got) if isinstance(got, tuple) else got) == value
    assert isinstance(policy.cfg, Navigator)
