"""Network weights on disk: ``.npz`` arrays plus JSON metadata, written atomically, loaded with checks.

File layout (format_version 1): the arrays ``W1 (D,H), b1 (H,), W2 (H,A), b2 (A,)`` and
``metadata``: the UTF-8 bytes of a JSON object as a 1-d uint8 array (no pickle anywhere).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import zipfile
import zlib
from typing import Any

import numpy as np

from navrl import __version__
from navrl.agent.mlp import ACTIVATIONS, PARAM_KEYS
from navrl.agent.settings import check_carried
from navrl.atomic import atomic_save_npz
from navrl.errors import OutputError, WeightsError, WorldError
from navrl.world.loader import MAX_DEPTH, MAX_FILE_BYTES, open_limited
from navrl.world.schema import Agent

FORMAT_VERSION = 1
SUPPORTED_FORMATS = (1,)
METADATA_KEY = "metadata"
#: Keys the caller must give (a value may be None when it does not apply).
REQUIRED_METADATA = ("activation", "encoding", "actions", "world_hash", "seed", "config")
FLOAT_DTYPES = ("float32", "float64")
#: The metadata holds a resolved world (the JSON of a run's config.yaml): a world file's limit,
#: times the 3.4 its block-style dump measures at most, with room to spare.
METADATA_MAX_BYTES = 8 * MAX_FILE_BYTES
#: A ``.npy`` member's header: the magic, its length and at most 64 KiB of text (format 2.0
#: allows more; numpy itself reads at most 10,000 bytes of it).
NPY_HEADER_MAX = 65536 + 12
#: The largest network a weights file may declare: inputs (the navigator's widest observation
#: is about 1,050), ``agent.hidden``'s limit, outputs (navrl has 7 actions at most).
MAX_LAYER_SIZES = (4096, next(f.metadata["le"] for f in dataclasses.fields(Agent)
                              if f.name == "hidden"), 64)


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
    with NpzReader(path) as npz:
        raw = npz.read(METADATA_KEY, METADATA_MAX_BYTES) if METADATA_KEY in npz.names else None
        meta = _read_metadata(path, raw)
        # each array within what the metadata declares: shapes of layer_sizes, 8-byte floats
        declared = {k: math.prod(shape) * 8 for k, shape in _shapes(*meta["layer_sizes"]).items()}
        arrays = {k: npz.read(k, declared[k]) for k in PARAM_KEYS if k in npz.names}
    params = _check_params(path, arrays, meta)
    if expect:
        _check_expect(path, meta, expect)
    return params, meta


def read_npz(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Every array of a navrl ``.npz`` (weights or a training checkpoint), after checking the
    file is a regular file, complete (each member's CRC), free of pickled objects and of
    members that unpack to more than they take in the file (navrl writes its ``.npz``
    uncompressed); any problem is a one-line WeightsError naming the file."""
    with NpzReader(path) as npz:
        return {name: npz.read(name) for name in npz.names}


class NpzReader:
    """An ``.npz`` open for reading one array at a time, each within a byte bound, without
    numpy's loader: a member's size is known from the zip directory and its ``.npy`` header
    before any of it is unpacked or allocated. Every problem is a one-line WeightsError."""

    def __init__(self, path: str | os.PathLike):
        self.path = str(path)
        try:
            self._fh = open_limited(self.path, ".npz", None)
        except WorldError as e:
            message = ("is a directory, expected a .npz weights file"
                       if e.message.startswith("is a directory") else e.message)
            raise WeightsError(self.path, message) from None
        try:
            if os.fstat(self._fh.fileno()).st_size == 0:
                raise WeightsError(self.path, "empty file (an interrupted write?)")
            self._zip = zipfile.ZipFile(self._fh)
            infos = self._zip.infolist()
        except BaseException as e:
            self._fh.close()
            if isinstance(e, (zipfile.BadZipFile, OSError, EOFError, ValueError)):
                raise WeightsError(self.path, f"not a valid .npz file (truncated or corrupt?): "
                                              f"{_one_line(e)}") from None
            raise
        self._members = {(i.filename[:-4] if i.filename.endswith(".npy") else i.filename): i
                         for i in infos}
        self.names = list(self._members)

    def __enter__(self) -> NpzReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self._zip.close()
        self._fh.close()

    def read(self, name: str, limit: int | None = None) -> np.ndarray:
        """Array ``name``; its data may take at most ``limit`` bytes (None: no more than the
        member takes in the file, as navrl writes it)."""
        info = self._members[name]
        bound = info.compress_size if limit is None else limit + NPY_HEADER_MAX
        if info.file_size > bound:
            what = "its stored size (a compressed member?)" if limit is None else \
                f"the {limit} bytes its metadata declares"
            raise WeightsError(self.path, f"array {name!r} unpacks to {info.file_size} bytes, "
                                          f"more than {what}; refused unread")
        try:
            with self._zip.open(info) as fh:
                array = self._read_array(fh, name, info.file_size)
                if fh.read(1):  # reading to the end checks the member's CRC
                    raise ValueError("data past the array's end")
            return array
        except WeightsError:
            raise
        except zipfile.BadZipFile as e:
            raise WeightsError(self.path, f"corrupt file: {_one_line(e)} in {info.filename!r}"
                               ) from None
        except ValueError as e:
            raise WeightsError(self.path, f"corrupt array data in {name!r}: {_one_line(e)}"
                               ) from None
        except (OSError, EOFError, zlib.error, RuntimeError, NotImplementedError) as e:
            raise WeightsError(self.path, f"cannot read {name!r}: {_one_line(e)}") from None

    def _read_array(self, fh, name: str, size: int) -> np.ndarray:
        """One ``.npy`` from ``fh`` (``size`` bytes in all), its header checked first."""
        version = np.lib.format.read_magic(fh)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(fh)
        elif version == (2, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(fh)
        else:
            raise ValueError(f".npy format version {version} is not supported")
        if dtype.hasobject:
            raise WeightsError(self.path, f"array {name!r} is an object array that would "
                                          "need pickle; refused (not a navrl file?)")
        nbytes = math.prod(shape) * dtype.itemsize
        if nbytes > size:  # before anything is allocated for it
            raise ValueError(f"its header declares {shape} {dtype}, {nbytes} bytes, in a "
                             f"member of {size}")
        # read straight into the array (no second copy); F order is the transpose's C bytes
        array = np.empty(shape[::-1], dtype).T if fortran else np.empty(shape, dtype)
        view = memoryview((array.T if fortran else array).reshape(-1).view(np.uint8))
        got = 0
        while got < nbytes:
            n = fh.readinto(view[got:])
            if not n:
                raise ValueError(f"{got} of {nbytes} bytes of data")
            got += n
        return array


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
    except RecursionError:
        meta = None  # nested far deeper than MAX_DEPTH
    if meta is None or _depth(meta) > MAX_DEPTH:
        raise WeightsError(path, f"unreadable metadata: nested deeper than {MAX_DEPTH} levels "
                                 "(the limit of a world file)")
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
            or not all(isinstance(s, int) and not isinstance(s, bool) and s > 0
                       for s in sizes)):
        raise WeightsError(path, f"metadata layer_sizes {sizes!r}: expected [inputs, hidden, "
                                 "outputs], three positive integers")
    for size, most, what in zip(sizes, MAX_LAYER_SIZES, ("inputs", "hidden", "outputs")):
        if size > most:
            raise WeightsError(path, f"metadata layer_sizes {sizes!r}: at most {most} {what} "
                                     f"(limits {list(MAX_LAYER_SIZES)})")
    _check_fields(path, meta)
    return meta


#: Sections of ``config`` (the resolved world) that must be mappings when present.
CONFIG_SECTIONS = ("arena", "robot", "sensors", "perception", "thresholds", "agent", "train",
                   "episode", "reward", "dynamic", "navigator")


def _check_fields(path, meta: dict) -> None:
    """The metadata entries a network is run by: a known activation, as many outputs as
    actions, a config that is a world (a mapping of mappings)."""
    if "activation" not in meta:
        raise WeightsError(path, f"metadata has no activation; expected one of "
                                 f"{', '.join(ACTIVATIONS)}")
    activation = meta["activation"]
    if not isinstance(activation, str) or activation not in ACTIVATIONS:
        raise WeightsError(path, f"metadata activation {activation!r} is not one of "
                                 f"{', '.join(ACTIVATIONS)}")
    if not isinstance(meta.get("hybrid", True), bool):
        raise WeightsError(path, f"metadata hybrid {meta['hybrid']!r}: expected true or false")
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
    check_carried(meta, str(path))  # with a world file's schema and bounds


def _depth(data: Any) -> int:
    """How deep lists and mappings nest in ``data`` (a scalar is 0), without recursion."""
    deepest, todo = 0, [(data, 1)]
    while todo:
        node, level = todo.pop()
        items = node.values() if isinstance(node, dict) else node if isinstance(node, list) \
            else None
        if items is None:
            continue
        deepest = max(deepest, level)
        if level <= MAX_DEPTH:  # one level past the limit is enough to refuse
            todo.extend((item, level + 1) for item in items)
    return deepest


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
