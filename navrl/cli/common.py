"""What the commands share: resolving a world (file, name, preset, --set, weights), the stop flag, consoles."""

from __future__ import annotations

import math
from typing import Any

import click

from navrl.world import bundled
from navrl.world.loader import load_world
from navrl.world.schema import World


def resolve_world(path: str, sets: tuple[str, ...] = (), profile: str | None = None,
                  **train: Any) -> World:
    """World file (or bundled name) < preset (--profile, only when given) < --set < explicit
    train flags, all validated alike."""
    from navrl.world.loader import apply_overrides
    from navrl.world.profiles import apply_preset

    world = load_world(bundled.world_path(path))
    extra = list(sets) + [f"train.{k}={v}" for k, v in train.items() if v is not None]
    return apply_overrides(world, extra) if profile is None else \
        apply_preset(world, profile, extra)


def weights_file(arg: str):
    """The weights file ``arg`` names (a path, else a bundled name), once what a killed run
    left in the folder it lies in is cleared (a --force run's previous weights put back)."""
    from pathlib import Path

    from navrl.run.rundir import tidy_folder

    tidy_folder(Path(arg).parent)
    return bundled.weights_path(arg)


def resumed_world(out, world_file: str | None, sets: tuple[str, ...], profile: str | None,
                  options: dict[str, Any]) -> World:
    """The world of the run in ``out`` (its config.yaml), with whatever WORLD, --profile,
    --set and options were given applied over it: the trainer refuses any that differ."""
    from navrl.run.rundir import RunDir
    from navrl.world.loader import apply_overrides
    from navrl.world.profiles import apply_preset

    stored = RunDir(out).stored_world()
    base = load_world(bundled.world_path(world_file)) if world_file else stored
    extra = list(sets) + [f"train.{k}={v}" for k, v in options.items() if v is not None]
    if world_file is None and profile is None:
        return apply_overrides(base, extra) if extra else stored
    return apply_overrides(base, extra) if profile is None else apply_preset(base, profile, extra)


def policy_world(world_file: str, sets: tuple[str, ...], profile: str | None,
                 weights: str | None, policies: list[str]) -> World:
    """The world a policy runs on: as resolve_world, then, when a learned policy runs, the
    settings its weights carry (sensors, encoding, Safe-State move ...) applied over it; a
    --profile or --set that contradicts them is refused."""
    world = resolve_world(world_file, sets, profile)
    if weights is None or "learned" not in policies:
        return world
    from navrl.agent.settings import apply_weights_settings
    from navrl.agent.weights import load_weights
    from navrl.world.profiles import PRESETS

    _, meta = load_weights(weights)
    explicit = [s.partition("=")[0].strip() for s in
                (list(PRESETS[profile][1]) if profile else []) + list(sets)]
    return apply_weights_settings(world, meta, weights, explicit)


def not_empty(ctx, param, value):  # noqa: ARG001 - click's callback signature
    """A path or name option given as "": it names no file, and would otherwise quietly mean
    the default (no CSV, the baselines, a new network, the current folder)."""
    if value == "":
        raise click.BadParameter("an empty value names no file (leave the option out for "
                                 "its default)")
    return value


MAX_INDEX = 2**63 - 1  # seeds and case ids: what the simulator's int64 counters hold
INDEX = click.IntRange(0, MAX_INDEX)


class FiniteRange(click.FloatRange):
    """A FloatRange that also refuses NaN (every comparison with NaN is false, so a plain
    range lets it through)."""

    def convert(self, value, param, ctx):
        rv = super().convert(value, param, ctx)
        if math.isnan(rv):
            self.fail(f"{value!r} is not a number; give one from {self.min} to {self.max}.",
                      param, ctx)
        return rv


def profile_option(what: str):
    from navrl.world.profiles import PRESETS

    return click.option("--profile", type=click.Choice(list(PRESETS)), help=what + " " + "; ".join(
        f"{k}: {v[0]}" for k, v in PRESETS.items()) + ".")


class StopFlag:
    """Set by SIGINT / SIGTERM; the training loop finishes its step, checkpoints and returns."""

    def __init__(self) -> None:
        self.signal: str | None = None

    def __call__(self) -> bool:
        return self.signal is not None

    def install(self) -> None:
        import signal

        def handler(signum, frame):  # noqa: ARG001
            if self.signal is not None:  # a second Ctrl-C: stop now
                raise KeyboardInterrupt
            self.signal = signal.Signals(signum).name

        signal.signal(signal.SIGINT, handler)
        signal.signal(signal.SIGTERM, handler)

def console(stderr: bool = False):
    from rich.console import Console

    return Console(stderr=stderr, highlight=False)
