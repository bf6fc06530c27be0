"""The settings a trained network depends on, carried by its weights file and applied to any
world it drives.

A network reads observations made by particular sensors and encoded a particular way, and acts
through the Safe-State move and the masks it was trained with: those settings belong to the
robot the network learned to be, not to the room. A weights file records the whole resolved
world it was trained on (``config`` in its metadata); evaluating or rendering it on a world
applies the carried part of that over the world file, so no ``--profile`` is needed. A
``--profile`` or ``--set`` that sets one of them to another value is refused, naming the field.
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any

from navrl.errors import WeightsError, WorldError
from navrl.world.loader import apply_overrides, convert_setting, world_to_dict
from navrl.world.schema import Navigator, World

#: Dotted keys (a section means every key in it) that a network depends on.
CARRIED: tuple[str, ...] = (
    "perception", "sensors", "thresholds.level_width", "robot.step_length",
    "robot.goal_turn_max_deg", "agent.hybrid", "agent.activation",
)


#: The navigator settings its network and shield act with; a navigator weights file carries
#: them in its own ``navigator`` metadata (the other navigator keys shape training only).
NAVIGATOR_ACTING: tuple[str, ...] = (
    "rear_deg", "delta", "prev_action", "dist_clip", "pf_hint", "hint_dynamic", "shield",
    "margin", "static_margin", "predict", "prefer", "depth", "escape_prefer", "escape_prefer_range",
    "blind_deg", "guide",
    "guide_clearance",
)
_NAVIGATOR_DEFAULTS = {f.name: f.default for f in dataclasses.fields(Navigator)}


def _leaves(data: Any, prefix: str = "") -> dict[str, Any]:
    """A nested mapping as {dotted key: leaf value}."""
    if isinstance(data, dict):
        out: dict[str, Any] = {}
        for k, v in data.items():
            out.update(_leaves(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    return {prefix: data}


def _carried(key: str) -> bool:
    return any(key == c or key.startswith(c + ".") for c in CARRIED)


def carried_settings(world: World) -> dict[str, Any]:
    """The settings of ``world`` that a network trained on it depends on: {dotted key: value}.
    Keys a newer navrl added and left at their default are absent (``world_to_dict``)."""
    return {k: v for k, v in _leaves(world_to_dict(world)).items() if _carried(k)}


def settings_of(meta: dict) -> dict[str, Any]:
    """The carried settings a weights file records (from its ``config``); {} without one."""
    if isinstance(meta.get("config"), dict):
        return {k: v for k, v in _leaves(meta["config"]).items() if _carried(k)}
    return {}


def check_carried(meta: dict, file: str) -> None:
    """The settings a weights file carries, checked as a world file's fields are (type, bounds,
    choices): each carried key of its ``config``, and its ``navigator`` section whole; else
    WeightsError naming the field (``metadata config.sensors.range``)."""
    for key, value in sorted(settings_of(meta).items()):
        try:
            convert_setting(key, value, file)
        except WorldError as e:
            raise WeightsError(file, f"metadata config.{e.key}: {e.message}") from None
    if "navigator" in meta:
        navigator_of(meta, file)


def navigator_of(meta: dict, file: str) -> Navigator:
    """The Navigator section a weights file was trained with, validated as a world file's
    ``navigator`` section (keys it predates take their defaults); WeightsError else."""
    try:
        return convert_setting("navigator", meta["navigator"], file)
    except WorldError as e:
        raise WeightsError(file, f"metadata {e.key}: {e.message}") from None


def _set_by(key: str, explicit: list[str]) -> str | None:
    """The explicit key (from --profile / --set) that sets ``key``, if any."""
    for e in explicit:
        if key == e or key.startswith(e + "."):
            return e
    return None


def apply_weights_settings(world: World, meta: dict, file: str,
                           explicit: list[str] = ()) -> World:
    """``world`` with the weights' carried settings applied over it.

    ``explicit`` lists the dotted keys the user set (by ``--profile`` or ``--set``): one that
    sets a carried setting to another value than the weights' is refused (WeightsError naming
    the field and both values)."""
    _check_navigator(world, meta, file, list(explicit))
    wanted = settings_of(meta)
    have = carried_settings(world)
    changes = []
    for key, value in sorted(wanted.items()):
        current = have.get(key)
        if current == value:
            continue
        by = _set_by(key, list(explicit))
        if by is not None:
            raise _contradiction(file, key, value, current)
        changes.append(f"{key}={json.dumps(value)}")
    # settings this navrl knows but the file predates stay the world's (their defaults)
    if not changes:
        return world
    try:
        return apply_overrides(world, changes)
    except WorldError as e:
        raise WeightsError(file, f"carries a setting this navrl cannot apply ({e.key}: "
                                 f"{e.message})") from None


def _contradiction(file: str, key: str, value: Any, current: Any) -> WeightsError:
    return WeightsError(file, f"trained with {key}={json.dumps(value)}, but --profile / --set "
                              f"gives {key}={json.dumps(current)}; drop that setting (the "
                              "weights carry their own)")


def _plain(value: Any) -> Any:
    return [float(v) for v in value] if isinstance(value, (list, tuple)) else value


def _check_navigator(world: World, meta: dict, file: str, explicit: list[str]) -> None:
    """A navigator acts with the settings in its file (NavPolicy reads them there): one that
    ``explicit`` sets to another value is refused, as a carried setting is."""
    trained = meta.get("navigator")
    if not isinstance(trained, dict):
        return
    for name in NAVIGATOR_ACTING:
        key = f"navigator.{name}"
        if _set_by(key, explicit) is None:
            continue
        value = _plain(trained.get(name, _NAVIGATOR_DEFAULTS[name]))
        current = _plain(getattr(world.navigator, name))
        if current != value:
            raise _contradiction(file, key, value, current)


def check_init_weights(world: World, meta: dict, file: str) -> None:
    """Weights a run starts from (``--init``) must be the network this run builds: the same
    hidden layer (``agent.hidden``), activation and every carried setting (sensors, target
    regions, Safe-State move ...); else WeightsError naming the first field that differs."""
    _, hidden, _ = meta["layer_sizes"]
    if hidden != world.agent.hidden:
        raise WeightsError(file, f"has {hidden} hidden units, this run has agent.hidden="
                                 f"{world.agent.hidden}; --init needs the same (--set "
                                 f"agent.hidden={hidden})")
    activation = meta.get("activation")
    if activation is not None and activation != world.agent.activation:
        raise WeightsError(file, f"trained with agent.activation={json.dumps(activation)}, this "
                                 f"run has {json.dumps(world.agent.activation)}; --init needs the "
                                 f"same (--set agent.activation={activation})")
    have = carried_settings(world)
    for key, value in sorted(settings_of(meta).items()):
        if have.get(key) != value and _changes(world, key, value):
            raise WeightsError(file, f"trained with {key}={json.dumps(value)}, this run has "
                                     f"{key}={json.dumps(have[key])}; --init needs the same "
                                     f"(--set {key}={json.dumps(value)})")


def _changes(world: World, key: str, value: Any) -> bool:
    """Whether setting ``key`` to ``value`` changes ``world`` (a key ``world_to_dict`` leaves
    out at its default may be written in the weights at that default)."""
    try:
        return apply_overrides(world, [f"{key}={json.dumps(value)}"]) != world
    except WorldError:
        return True
