"""What a checkpoint must hold to be resumed: each metadata field of its kind and range, each
array of the name, dtype and shape the run would save; a hand-edited one is refused by name."""

from __future__ import annotations

import json

import numpy as np

from navrl.errors import WeightsError
from navrl.world.loader import MAX_INT


def _count(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= MAX_INT


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)


#: The checkpoint metadata the trainer reads back, each with what it must be: a hand-edited
#: value is refused by name before it reaches the run (not as Python's OverflowError).
CHECKPOINT_FIELDS = {
    "batched_steps": (_count, "an integer from 0 to 2^63 - 1"),
    "next_episode": (_count, "an integer from 0 to 2^63 - 1"),
    "csv_bytes": (_count, "an integer from 0 to 2^63 - 1 (episodes.csv's valid length)"),
    "world_source": (lambda v: isinstance(v, str), "a string (the world file's path)"),
    "validation_csv": (lambda v: isinstance(v, str), "a string (validation.csv's text)"),
    "explore_rng": (lambda v: isinstance(v, dict), "a mapping (the generator's state)"),
    "validation": (lambda v: isinstance(v, list) and all(
        isinstance(p, list) and len(p) == 2 and _count(p[0]) and _number(p[1]) for p in v),
        "a list of [env steps, success rate] pairs"),
    "best": (lambda v: isinstance(v, list) and len(v) == 2 and all(map(_number, v)),
             "a list of two numbers [success rate, -collision rate]"),
}


def check_checkpoint_meta(file: str, meta: dict) -> None:
    """Each of CHECKPOINT_FIELDS present and of its kind; WeightsError naming the field."""
    for name, (ok, what) in CHECKPOINT_FIELDS.items():
        if name not in meta:
            raise WeightsError(file, f"checkpoint metadata has no {name!r}; the run folder was "
                                     "changed: start a new run without --resume")
        if not ok(meta[name]):
            shown = json.dumps(meta[name])
            shown = shown if len(shown) <= 60 else shown[:57] + "..."
            raise WeightsError(file, f"checkpoint metadata {name} = {shown}: must be {what}")


def check_state_arrays(file: str, arrays: dict[str, np.ndarray],
                       template: dict[str, np.ndarray]) -> None:
    """A checkpoint's arrays against the state this run would save (``template``, from the
    run just built): the same names, dtypes and shapes. Where the template has no rows yet
    (a replay buffer, shape (0, ...)) any number of rows fits; an optimiser's moment, saved
    only once it exists, has the shape of the parameter it is named after."""
    for name, want in template.items():
        if name not in arrays:
            raise WeightsError(file, f"checkpoint lacks array {name!r}; the run folder was "
                                     "changed: start a new run without --resume")
    for name, got in arrays.items():
        want = template.get(name)
        if want is None:
            param = f"learner.params.{name.rpartition('.')[2]}"
            if not name.startswith("learner.opt.") or param not in template:
                raise WeightsError(file, f"checkpoint holds array {name!r}, which this run "
                                         "does not save")
            want = template[param]
        same_kind = got.dtype == want.dtype or (got.dtype.kind == want.dtype.kind == "U")
        rows_free = want.ndim > 0 and want.shape[0] == 0
        same_shape = (got.shape[1:] == want.shape[1:] and got.ndim == want.ndim if rows_free
                      else got.shape == want.shape)
        if not (same_kind and same_shape):
            shape = ("(any, " + ", ".join(map(str, want.shape[1:])) + ")" if rows_free
                     else str(want.shape))
            raise WeightsError(file, f"checkpoint array {name!r} is {got.dtype} {got.shape}; "
                                     f"this run saves {want.dtype} {shape}")
