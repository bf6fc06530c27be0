"""The sweep file: a study's world, variants, seeds, budget and evaluation, validated like a world.

A sweep file is YAML. It names the training world, an optional preset (``profile``),
``--set`` overrides for every trial, the variants (a list of named ``--set`` lists, a grid
over keys, or both: each variant crossed with the grid), the training seeds, the budget
(``train.episodes`` or ``train.steps``) and the evaluation (worlds, missions, cases, case
seed, baselines). Unknown keys get a did-you-mean and bad values one line naming the file and
the dotted key, through the world loader's own machinery. Settings inside a variant's ``set``
are checked when its trials are resolved: a bad one fails those trials, not the sweep.

A world is a path relative to the sweep file's folder, or a bundled world's name (``a``,
``tiny``).
"""

from __future__ import annotations

import dataclasses
import difflib
import itertools
import json
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

import navrl
from navrl.agent.registry import weightless
from navrl.errors import WorldError

# The world loader's generic machinery: the strict YAML reader (no aliases, no duplicate keys,
# bounded size and depth) and the dataclass walk (types, bounds, choices, did-you-mean). The
# walk is private to the loader; this import is the one place to follow it when it moves.
from navrl.world.loader import _convert_dataclass, read_yaml_file
from navrl.world.profiles import PRESETS
from navrl.world.schema import REQUIRED, f

#: The bundled sweep files: a checkout's sweeps/ beside the package (a wheel has none).
SWEEPS = Path(navrl.__file__).resolve().parent.parent / "sweeps"
#: Variant names: row labels and the first part of trial folder names.
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._+=,-]{0,119}")
#: A grid key is a dotted config key, as ``--set`` takes it.
GRID_KEY = re.compile(r"[A-Za-z_]\w*(\[\d+\])*(\.[A-Za-z_]\w*(\[\d+\])*)+")
PLAIN = re.compile(r"[A-Za-z][A-Za-z0-9_-]*")  # strings a name may show unquoted
MAX_TRIALS = 100_000


@dataclass(frozen=True)
class Variant:
    name: str = f(REQUIRED, "Row label and trial folder name (letters, digits and . _ + = , -).")
    about: str = f("", "What the variant tests (a column of docs/results.md).")
    base: str | None = f(None, "Start from this variant's profile and settings, then apply "
                               "``set``: an ablation is the base with one ingredient undone.")
    profile: str | None = f(None, "Preset for this variant; null = the sweep's profile.",
                            choices=tuple(PRESETS))
    set: tuple[str, ...] = f((), "Overrides (dotted.key=value, as --set), after the sweep's "
                                 "and the base's.", max_len=1000)


@dataclass(frozen=True)
class Budget:
    episodes: int | None = f(None, "Training episodes per trial (train.episodes).", ge=1,
                             le=10_000_000)
    steps: int | None = f(None, "Training budget per trial in env steps (train.steps), instead "
                                "of episodes.", ge=1, le=10**12)


@dataclass(frozen=True)
class Evaluation:
    worlds: tuple[str, ...] = f((), "Worlds the trained networks are evaluated on (files "
                                    "relative to the sweep file, or bundled names); empty = "
                                    "the training world. "
                                    "Each is used as written, with the settings the weights "
                                    "carry (sensors, encoding, Safe-State move).", max_len=100)
    missions: tuple[str, ...] = f((), "Missions evaluated, one row each; empty = every mission "
                                      "of each eval world.", max_len=100)
    cases: int = f(100, "Cases 0..cases-1 of every mission, the same for every trial.", ge=1,
                   le=1_000_000)
    seed: int = f(2026, "Case seed: case i depends on (seed, i) alone; never a training seed "
                        "(its cases would be training episodes).", ge=0)
    baselines: tuple[str, ...] = f((), "Baseline policies evaluated on the same cases (one "
                                       "trial each).", choices=weightless())


@dataclass(frozen=True)
class SweepFile:
    world: str = f(REQUIRED, "The training world: a file relative to the sweep file, or a "
                             "bundled world's name (a, tiny, ...).")
    profile: str | None = f(None, "Preset applied over the world for every variant that names "
                                  "none.", choices=tuple(PRESETS))
    set: tuple[str, ...] = f((), "Overrides for every trial (dotted.key=value), after the "
                                 "profile.", max_len=1000)
    variants: tuple[Variant, ...] = f((), "Named variants; empty = one variant, 'base', or the "
                                          "grid alone.", max_len=10_000)
    seeds: tuple[int, ...] = f((0,), "Training seeds: every variant trains once with each.",
                               min_len=1, max_len=10_000)
    train: Budget = f(factory=Budget, doc="Training budget; null = the world's train.episodes.")
    eval: Evaluation = f(factory=Evaluation, doc="How every trained network is evaluated.")


#: Keys the dataclass walk does not see: ``grid`` maps config keys to lists of any YAML value.
GRID = "grid"
GRID_DOC = ("A grid over config keys: {dotted.key: [value, ...]}; every combination is a "
            "variant named key=value,key=value (crossed with ``variants`` when both are given).")


@dataclass(frozen=True)
class TrialSettings:
    """One variant, flattened: the preset and the overrides its trials apply, in order."""

    name: str
    about: str
    profile: str | None
    sets: tuple[str, ...]


@dataclass(frozen=True)
class Sweep:
    """A validated sweep file."""

    file: str  # the path as given
    spec: SweepFile
    grid: tuple[tuple[str, tuple[str, ...]], ...]  # (key, its assignments key=value)

    @property
    def folder(self) -> Path:
        return Path(self.file).parent

    def variants(self) -> list[TrialSettings]:
        """Every variant in file order (crossed with the grid), with its base folded in."""
        spec = self.spec
        named = {v.name: v for v in spec.variants}
        listed = [TrialSettings(v.name, v.about, *self._own(v, named)) for v in spec.variants]
        if not listed:
            listed = [TrialSettings("base" if not self.grid else "", "", spec.profile, ())]
        if not self.grid:
            return listed
        out = []
        for v in listed:
            for combo in itertools.product(*[values for _, values in self.grid]):
                name = ",".join(([v.name] if v.name else []) + [grid_label(c) for c in combo])
                out.append(TrialSettings(name, v.about, v.profile, v.sets + tuple(combo)))
        return out

    def with_budget(self, episodes: int | None = None, steps: int | None = None,
                    cases: int | None = None) -> Sweep:
        """The same sweep with another training budget or number of cases (a quick look
        before the real run: its trials are other trials, in folders of their own)."""
        spec = self.spec
        if episodes is not None or steps is not None:
            spec = dataclasses.replace(spec, train=Budget(episodes, steps))
        if cases is not None:
            spec = dataclasses.replace(spec, eval=dataclasses.replace(spec.eval, cases=cases))
        return dataclasses.replace(self, spec=spec)

    def with_seeds(self, seeds: tuple[int, ...]) -> Sweep:
        """The same sweep with only ``seeds`` of its training seeds: the same trials as the
        whole sweep's (a trial's key holds its own seed, not the list), so a later run of
        the whole sweep over the same folder skips them. WorldError for a seed not listed."""
        listed = set(self.spec.seeds)
        for s in seeds:
            if s not in listed:
                raise WorldError(self.file, "seeds", f"--seed {s} is not one of its seeds "
                                                     f"({', '.join(map(str, self.spec.seeds))})")
        asked = set(seeds)
        kept = tuple(s for s in self.spec.seeds if s in asked)
        return dataclasses.replace(self, spec=dataclasses.replace(self.spec, seeds=kept))

    def _own(self, v: Variant, named: dict[str, Variant]) -> tuple[str | None, tuple[str, ...]]:
        if v.base is None:
            return (v.profile or self.spec.profile), v.set
        base = named[v.base]
        return (v.profile or base.profile or self.spec.profile), base.set + v.set


def sweep_path(arg: str) -> Path:
    """The sweep file ``arg`` names: an existing path, else the name of one in the checkout's
    ``sweeps/`` folder (``smoke`` or ``smoke.yaml``); an unknown name is one WorldError with
    the closest ones."""
    path = Path(arg)
    if path.exists() or os.sep in arg or arg in (".", ".."):
        return path
    name = arg.removesuffix(".yaml")
    names = sorted(p.stem for p in SWEEPS.glob("*.yaml")) if SWEEPS.is_dir() else []
    if name in names:
        return SWEEPS / f"{name}.yaml"
    close = difflib.get_close_matches(name, names, n=2, cutoff=0.5)
    hint = (" (did you mean " + " or ".join(f"'{c}'" for c in close) + "?)") if close else ""
    raise WorldError(arg, "", f"no such file, and no bundled sweep of that name{hint}; "
                              f"bundled: {', '.join(names) or 'none in this install'}")


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file; WorldError (file, dotted key, what is allowed) else."""
    file = str(path)
    return parse_sweep(read_yaml_file(file, "sweep", "world"), file)


def parse_sweep(data: Any, file: str) -> Sweep:
    """Validate already-parsed YAML (a mapping) as the sweep file ``file``."""
    if not isinstance(data, dict):
        raise WorldError(file, "", "the top level must be a mapping of keys to values")
    data = dict(data)
    allowed = list(SweepFile.__dataclass_fields__) + [GRID]
    for name in data:
        if name not in allowed:
            close = difflib.get_close_matches(str(name), allowed, n=1)
            hint = f"did you mean {close[0]!r}?" if close else "allowed: " + ", ".join(allowed)
            raise WorldError(file, str(name), f"unknown key ({hint})")
    grid = _parse_grid(data.pop(GRID, None), file)
    spec = _convert_dataclass(SweepFile, data, "", file)
    _check(spec, grid, file)
    return Sweep(file, spec, grid)


def _parse_grid(value: Any, file: str) -> tuple[tuple[str, tuple[str, ...]], ...]:
    if value is None:
        return ()
    if not isinstance(value, dict) or not value:
        raise WorldError(file, GRID, "must be a non-empty mapping of config keys to lists of "
                                     "values, e.g. {agent.hidden: [32, 64]}")
    out = []
    for key, values in value.items():
        where = f"{GRID}.{key}"
        if not isinstance(key, str) or not GRID_KEY.fullmatch(key):
            raise WorldError(file, where, "must be a dotted config key, e.g. agent.hidden")
        if not isinstance(values, list) or not values:
            raise WorldError(file, where, "must be a non-empty list of values")
        # JSON is YAML: each value reaches the world loader exactly as --set would give it
        texts = [json.dumps(v, separators=(",", ":")) for v in values]
        if len(set(texts)) < len(texts):
            raise WorldError(file, where, "lists a value twice")
        out.append((key, tuple(f"{key}={t}" for t in texts)))
    return tuple(out)


def grid_label(assignment: str) -> str:
    """``key=value`` as a variant name shows it: a plain word without JSON's quotes."""
    key, _, text = assignment.partition("=")
    value = json.loads(text)
    if isinstance(value, str) and PLAIN.fullmatch(value) and yaml.safe_load(value) == value:
        return f"{key}={value}"
    return assignment


def _check(spec: SweepFile, grid: tuple, file: str) -> None:
    """Relations between keys that no single field's metadata can express."""
    def fail(key: str, message: str) -> None:
        raise WorldError(file, key, message)

    names: dict[str, int] = {}
    for i, v in enumerate(spec.variants):
        key = f"variants[{i}]"
        if not NAME.fullmatch(v.name):
            fail(f"{key}.name", f"{v.name!r}: use letters, digits and . _ + = , - "
                                "(at most 120, starting with a letter or digit)")
        if v.name in names:
            fail(f"{key}.name", f"duplicate variant name (first at variants[{names[v.name]}])")
        names[v.name] = i
    for i, v in enumerate(spec.variants):
        if v.base is None:
            continue
        key = f"variants[{i}].base"
        if v.base not in names:
            close = difflib.get_close_matches(v.base, list(names), n=1)
            fail(key, f"no variant {v.base!r}" + (f" (did you mean {close[0]!r}?)" if close
                                                  else ""))
        if spec.variants[names[v.base]].base is not None:
            fail(key, f"variant {v.base!r} has a base itself; name that one instead")
    for j, s in enumerate(spec.seeds):
        if s < 0:
            fail(f"seeds[{j}]", f"must be >= 0 (got {s})")
    if len(set(spec.seeds)) < len(spec.seeds):
        fail("seeds", "lists a seed twice")
    if spec.eval.seed in spec.seeds:
        fail("eval.seed", f"{spec.eval.seed} is also a training seed: its cases would be "
                          "training episodes; pick another")
    if spec.train.episodes is not None and spec.train.steps is not None:
        fail("train", "give episodes or steps, not both")
    for name, items in (("eval.missions", spec.eval.missions),
                        ("eval.baselines", spec.eval.baselines), ("eval.worlds", spec.eval.worlds)):
        if len(set(items)) < len(items):
            fail(name, "lists an entry twice")
    variants = max(1, len(spec.variants)) * max(1, _product(len(v) for _, v in grid))
    if variants * len(spec.seeds) > MAX_TRIALS:
        fail(GRID if grid else "variants", f"{variants} variants x {len(spec.seeds)} seeds is "
                                           f"more than {MAX_TRIALS} trials")


def _product(sizes) -> int:
    out = 1
    for n in sizes:
        out *= n
    return out


__all__ = ["Sweep", "SweepFile", "Variant", "Budget", "Evaluation", "TrialSettings",
           "load_sweep", "parse_sweep", "sweep_path", "GRID_DOC", "SWEEPS"]
