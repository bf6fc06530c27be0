"""Network weights on disk: ``.npz`` arrays plus JSON metadata, written atomically, loaded with checks.

File layout (format_version 1): the arrays ``W1 (D,H), b1 (H,), W2 (H,A), b2 (A,)`` and
``metadata``: the UTF-8 bytes of a JSON object as a 1-d uint8 array (no pickle anywhere).
"""

from __future__ import annotations

import json
import os
import zipfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from navrl import __version__
from navrl.agent.mlp import ACTIVATIONS, PARAM_KEYS
from navrl.atomic import atomic_save_npz
from navrl.errors import OutputError, WeightsError

FORMAT_VERSION = 1
SUPPORTED_FORMATS = (1,)
METADATA_KEY = "metadata"
#: Keys the caller must give (a value may be None when it does not apply).
REQUIRED_METADATA = ("activation", "encoding", "actions", "world_hash", "seed", "config")
FLOAT_DTYPES = ("float32", "float64")


def _one_line(e: BaseException | str) -> str:
    text = " ".join(str(e).split())
    return text or type(e).__name__


def _shapes(d: int, h: int, a: int) -> dict[str, tuple[int, ...]]:
    return {"W1": (d, h), "b1": (h,), "W2": (h, a), "b2": (a,)}


# --------------------------------------------------------------------------- save
def save_weights(path: str | os.PathLike, params: dict[str, np.ndarray], metadata: dict
                 ) -> dict:
    """Write ``params`` and ``metadata`` to ``path`` atomically.

    ``metadata`` must hold REQUIRED_METADATA; ``format_version``, ``layer_sizes`` [D, H, A],
    ``dtype`` and ``navrl_version`` are filled in from the arrays. Returns the metadata
    written. Raises WeightsError when the weights are not finite or the file cannot be
    written; ValueError for a caller's mistake (missing keys, clashing names, not JSON).
    """
    missing = [k for k in REQUIRED_METADATA if k not in metadata]
    if missing:
        raise ValueError(f"save_weights: metadata lacks {', '.join(missing)}")
    if set(params) != set(PARAM_KEYS):
        raise ValueError(f"save_weights: params must have keys {PARAM_KEYS}, got {sorted(params)}")
    d, h = params["W1"].shape
    a = params["W2"].shape[1]
    for k, shape in _shapes(d, h, a).items():
        if params[k].shape != shape:
            raise ValueError(f"save_weights: {k} has shape {params[k].shape}, expected {shape}")
        if not np.isfinite(params[k]).all():
            raise WeightsError(path, f"refusing to save non-finite weights ({k} has NaN or inf)")
    dtype = params["W1"].dtype.name
    meta = {**metadata, "format_version": FORMAT_VERSION, "layer_sizes": [d, h, a],
            "dtype": dtype, "navrl_version": __version__}
    try:
        text = json.dumps(meta, sort_keys=True, allow_nan=False)
    except (TypeError, ValueError) as e:
        raise ValueError(f"save_weights: metadata is not plain JSON: {e}") from None
    arrays = {k: np.asarray(params[k]) for k in PARAM_KEYS}
    arrays[METADATA_KEY] = np.frombuffer(text.encode("utf-8"), dtype=np.uint8)
    try:
        atomic_save_npz(path, arrays)
    except OutputError as e:  # "cannot write (reason); the previous file is unchanged"
        raise WeightsError(path, str(e)[len(e.file) + 2:]) from None
    return meta


# --------------------------------------------------------------------------- load
def load_weights(path: str | os.PathLike, expect: dict | None = None
                 ) -> tuple[dict[str, np.ndarray], dict]:
    """``(params, metadata)`` from a file written by ``save_weights``, after every check.

    ``expect`` (e.g. ``{"encoding": "scaled", "n_inputs": 16, "actions": [...]}``) is compared
    with the metadata; any key other than ``encoding``, ``n_inputs``, ``n_outputs`` and
    ``actions`` is compared with the metadata entry of that name. Every problem is a
    one-line WeightsError naming the file.
    """
    arrays = read_npz(path)
    meta = _read_metadata(path, arrays.pop(METADATA_KEY, None))
    params = _check_params(path, arrays, meta)
    if expect:
        _check_expect(path, meta, expect)
    return params, meta


def read_npz(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Every array of a navrl ``.npz`` (weights or a training checkpoint), after checking the
    file is there, complete (each member's CRC) and free of pickled objects; any problem is a
    one-line WeightsError naming the file."""
    p = Path(path)
    if not p.exists():
        raise WeightsError(path, "no such file")
    if p.is_dir():
        raise WeightsError(path, "is a directory, expected a .npz weights file")
    if not p.is_file():
        raise WeightsError(path, "is not a regular file")
    try:
        if p.stat().st_size == 0:
            raise WeightsError(path, "empty file (an interrupted write?)")
        # testzip reads every member and checks its CRC: truncation and flipped bits show here
        with zipfile.ZipFile(p) as z:
            bad = z.testzip()
        if bad is not None:
            raise WeightsError(path, f"corrupt file: checksum mismatch in {bad!r}")
        with np.load(p, allow_pickle=False) as npz:
            return {k: npz[k] for k in npz.files}
    except WeightsError:
        raise
    except zipfile.BadZipFile as e:
        raise WeightsError(path, f"not a valid .npz file (truncated or corrupt?): "
                                 f"{_one_line(e)}") from None
    except ValueError as e:
        if "pickle" in str(e):
            raise WeightsError(path, "holds an object array that would need pickle; "
                                     "refused (not a navrl weights file?)") from None
        raise WeightsError(path, f"corrupt array data: {_one_line(e)}") from None
    except (OSError, EOFError, zlib.error, KeyError, RuntimeError) as e:
        raise WeightsError(path, f"cannot read: {_one_line(e)}") from None


def _read_metadata(path, raw: np.ndarray | None) -> dict:
    if raw is None:
        raise WeightsError(path, f"no {METADATA_KEY!r} entry: not a navrl weights file")
    try:
        if raw.dtype == np.uint8:
            text = raw.tobytes().decode("utf-8")
        elif raw.dtype.kind == "U" and raw.ndim == 0:
            text = str(raw)
        else:
            raise ValueError(f"dtype {raw.dtype}, expected uint8 bytes")
        meta = json.loads(text)
    except (UnicodeDecodeError, ValueError) as e:
        raise WeightsError(path, f"unreadable metadata: {_one_line(e)}") from None
    if not isinstance(meta, dict):
        raise WeightsError(path, "unreadable metadata: not a JSON object")
    version = meta.get("format_version")
    if version not in SUPPORTED_FORMATS:
        newer = isinstance(version, int) and version > max(SUPPORTED_FORMATS)
        hint = " (written by a newer navrl?)" if newer else ""
        raise WeightsError(path, f"format_version {version!r} is not supported{hint}; "
                                 f"navrl {__version__} reads "
                                 f"{', '.join(map(str, SUPPORTED_FORMATS))}")
    sizes = meta.get("layer_sizes")
    if (not isinstance(sizes, list) or len(sizes) != 3
            or not all(isinstance(s, int) and s > 0 for s in sizes)):
        raise WeightsError(path, f"metadata layer_sizes {sizes!r}: expected [inputs, hidden, "
                                 "outputs], three positive integers")
    _check_fields(path, meta)
    return meta


#: Sections of ``config`` (the resolved world) that must be mappings when present.
CONFIG_SECTIONS = ("arena", "robot", "sensors", "perception", "thresholds", "agent", "train",
                   "episode", "reward", "dynamic", "navigator")


def _check_fields(path, meta: dict) -> None:
    """The metadata entries a network is run by: a known activation, as many outputs as
    actions, a config that is a world (a mapping of mappings)."""
    activation = meta.get("activation")
    if activation is not None and activation not in ACTIVATIONS:
        raise WeightsError(path, f"metadata activation {activation!r} is not one of "
                                 f"{', '.join(ACTIVATIONS)}")
    actions = meta.get("actions")
    if actions is not None:
        if not isinstance(actions, list) or not all(isinstance(a, str) for a in actions):
            raise WeightsError(path, f"metadata actions {actions!r}: expected a list of action "
                                     "names")
        if len(actions) != meta["layer_sizes"][2]:
            raise WeightsError(path, f"the network has {meta['layer_sizes'][2]} outputs "
                                     f"(layer_sizes), but metadata actions lists "
                                     f"{len(actions)}: {', '.join(actions)}")
    config = meta.get("config")
    if config is None:
        return
    if not isinstance(config, dict):
        raise WeightsError(path, f"metadata config is a {type(config).__name__}; expected a "
                                 "mapping (the resolved world the network was trained on)")
    for section in CONFIG_SECTIONS:
        if section in config and not isinstance(config[section], dict):
            raise WeightsError(path, f"metadata config.{section} is a "
                                     f"{type(config[section]).__name__}; expected a mapping")


def _check_params(path, arrays: dict[str, np.ndarray], meta: dict) -> dict[str, np.ndarray]:
    missing = [k for k in PARAM_KEYS if k not in arrays]
    if missing:
        raise WeightsError(path, f"missing arrays {', '.join(missing)}")
    d, h, a = meta["layer_sizes"]
    dtypes = {arrays[k].dtype.name for k in PARAM_KEYS}
    if len(dtypes) != 1 or not dtypes <= set(FLOAT_DTYPES):
        raise WeightsError(path, f"weights have dtype {', '.join(sorted(dtypes))}; expected "
                                 "all float32 or all float64")
    for k, shape in _shapes(d, h, a).items():
        if arrays[k].shape != shape:
            raise WeightsError(path, f"{k} has shape {arrays[k].shape}, but layer_sizes "
                                     f"{[d, h, a]} needs {shape}")
        if not np.isfinite(arrays[k]).all():
            raise WeightsError(path, f"{k} holds NaN or inf (saved from a diverged run?)")
    return {k: arrays[k] for k in PARAM_KEYS}


def _check_expect(path, meta: dict, expect: dict[str, Any]) -> None:
    d, _, a = meta["layer_sizes"]
    enc_e, n_e = expect.get("encoding"), expect.get("n_inputs")
    if (enc_e is not None and meta.get("encoding") != enc_e) or (n_e is not None and d != n_e):
        now = f"'{enc_e}' ({n_e})" if enc_e is not None and n_e is not None else (
            f"'{enc_e}'" if enc_e is not None else f"{n_e} inputs")
        raise WeightsError(path, f"trained for state encoding '{meta.get('encoding')}' "
                                 f"({d} inputs), this world uses {now}")
    if "actions" in expect and list(meta.get("actions") or []) != list(expect["actions"]):
        raise WeightsError(path, f"trained for actions {meta.get('actions')}, this navrl uses "
                                 f"{list(expect['actions'])}")
    if "n_outputs" in expect and a != expect["n_outputs"]:
        raise WeightsError(path, f"network has {a} outputs, expected {expect['n_outputs']}")
    for k, v in expect.items():
        if k in ("encoding", "n_inputs", "actions", "n_outputs"):
            continue
        if meta.get(k) != v:
            raise WeightsError(path, f"trained with {k} = {meta.get(k)!r}, this run uses {v!r}")
