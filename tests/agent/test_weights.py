"""Weights files: round trip, every way a file can be broken, atomic replacement."""

from __future__ import annotations

import io
import json
import os
import zipfile

import numpy as np
import pytest

from navrl import atomic
from navrl.agent import mlp
from navrl.agent.weights import load_weights, read_npz, save_weights
from navrl.atomic import atomic_save_npz
from navrl.errors import WeightsError
from navrl.spaces import ACTION_NAMES

META = {"activation": "tanh", "encoding": "scaled", "actions": list(ACTION_NAMES),
        "world_hash": "sha256:abc", "seed": 7, "config": {"alpha": 0.5, "gamma": 0.9}}


def _params(dtype=np.float64, d: int = 16) -> dict:
    return mlp.init_params(d, 32, 6, "tanh", np.random.default_rng(0), dtype)


def _write_npz(path, arrays: dict, allow_pickle: bool = False) -> None:
    buf = io.BytesIO()
    np.savez(buf, allow_pickle=allow_pickle, **arrays)
    path.write_bytes(buf.getvalue())


def _arrays_of(path) -> dict:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _meta_array(meta: dict) -> np.ndarray:
    return np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)


def _assert_one_line_error(path, exc_info, *fragments: str) -> None:
    text = str(exc_info.value)
    assert "\n" not in text
    assert str(path) in text
    for f in fragments:
        assert f in text, text


@pytest.mark.parametrize("dtype", [np.float32, np.float64], ids=["float32", "float64"])
def test_round_trip_keeps_arrays_and_metadata(tmp_path, dtype):
    path = tmp_path / "w.npz"
    params = _params(dtype)
    written = save_weights(path, params, META)
    loaded, meta = load_weights(path)
    for k in mlp.PARAM_KEYS:
        np.testing.assert_array_equal(loaded[k], params[k])
        assert loaded[k].dtype == dtype
    assert meta == written
    assert {k: meta[k] for k in META} == META
    assert meta["format_version"] == 1 and meta["layer_sizes"] == [16, 32, 6]
    assert meta["dtype"] == np.dtype(dtype).name and "navrl_version" in meta
    params2, meta2 = load_weights(path, expect={"encoding": "scaled", "n_inputs": 16,
                                                "actions": list(ACTION_NAMES)})
    assert meta2 == meta


def test_metadata_is_stored_without_pickle(tmp_path):
    path = tmp_path / "w.npz"
    save_weights(path, _params(), META)
    raw = _arrays_of(path)["metadata"]  # np.load(allow_pickle=False) would refuse an object
    assert raw.dtype == np.uint8 and json.loads(raw.tobytes())["seed"] == 7


# --------------------------------------------------------------------------- broken files
def _saved(tmp_path) -> bytes:
    path = tmp_path / "good.npz"
    save_weights(path, _params(), META)
    return path.read_bytes()


def _breakers():
    def truncated(tmp_path):
        p = tmp_path / "w.npz"
        p.write_bytes(_saved(tmp_path)[:-300])
        return p, ""

    def truncated_half(tmp_path):
        data = _saved(tmp_path)
        p = tmp_path / "w.npz"
        p.write_bytes(data[:len(data) // 2])
        return p, ""

    def bit_flipped(tmp_path):
        data = bytearray(_saved(tmp_path))
        # a byte inside W1's float data (the first member, after its zip and .npy headers)
        data[400] ^= 0x10
        p = tmp_path / "w.npz"
        p.write_bytes(bytes(data))
        return p, "corrupt"

    def empty(tmp_path):
        p = tmp_path / "w.npz"
        p.write_bytes(b"")
        return p, "empty"

    def directory(tmp_path):
        p = tmp_path / "w.npz"
        p.mkdir()
        return p, "directory"

    def missing(tmp_path):
        return tmp_path / "nope.npz", "no such file"

    def not_a_zip(tmp_path):
        p = tmp_path / "w.npz"
        p.write_text("W1: [1, 2, 3]\n")
        return p, "not a valid .npz"

    def wrong_shapes(tmp_path):
        p = tmp_path / "w.npz"
        save_weights(p, _params(), META)
        arrays = _arrays_of(p)
        arrays["W2"] = arrays["W2"][:, :5]
        _write_npz(p, arrays)
        return p, "W2 has shape (32, 5)"

    def missing_array(tmp_path):
        p = tmp_path / "w.npz"
        save_weights(p, _params(), META)
        arrays = _arrays_of(p)
        del arrays["b1"]
        _write_npz(p, arrays)
        return p, "missing arrays b1"

    def nan_values(tmp_path):
        p = tmp_path / "w.npz"
        save_weights(p, _params(), META)
        arrays = _arrays_of(p)
        arrays["W1"][3, 4] = np.nan
        _write_npz(p, arrays)
        return p, "NaN"

    def integer_dtype(tmp_path):
        p = tmp_path / "w.npz"
        save_weights(p, _params(), META)
        arrays = _arrays_of(p)
        arrays = {k: (v.astype(np.int32) if k != "metadata" else v) for k, v in arrays.items()}
        _write_npz(p, arrays)
        return p, "dtype int32"

    def wrong_format_version(tmp_path):
        p = tmp_path / "w.npz"
        meta = save_weights(p, _params(), META)
        arrays = _arrays_of(p)
        arrays["metadata"] = _meta_array({**meta, "format_version": 99})
        _write_npz(p, arrays)
        return p, "format_version 99"

    def no_metadata(tmp_path):
        p = tmp_path / "w.npz"
        _write_npz(p, dict(_params()))
        return p, "not a navrl weights file"

    def garbled_metadata(tmp_path):
        p = tmp_path / "w.npz"
        save_weights(p, _params(), META)
        arrays = _arrays_of(p)
        arrays["metadata"] = np.frombuffer(b"{not json", dtype=np.uint8)
        _write_npz(p, arrays)
        return p, "unreadable metadata"

    def object_array(tmp_path):
        p = tmp_path / "w.npz"
        save_weights(p, _params(), META)
        arrays = _arrays_of(p)
        arrays["W1"] = np.array([{"evil": 1}, None], dtype=object)
        _write_npz(p, arrays, allow_pickle=True)
        return p, "pickle"

    return [truncated, truncated_half, bit_flipped, empty, directory, missing, not_a_zip,
            wrong_shapes, missing_array, nan_values, integer_dtype, wrong_format_version,
            no_metadata, garbled_metadata, object_array]


@pytest.mark.parametrize("breaker", _breakers(), ids=lambda f: f.__name__)
def test_broken_file_raises_one_line_weights_error(tmp_path, breaker):
    path, fragment = breaker(tmp_path)
    with pytest.raises(WeightsError) as exc_info:
        load_weights(path)
    _assert_one_line_error(path, exc_info, fragment)


def test_bit_flip_lands_in_w1_data(tmp_path):
    # the bit_flipped case above must hit array data (so only the CRC can catch it), not a
    # header: check the offset lies inside W1.npy's stored bytes
    path = tmp_path / "good.npz"
    save_weights(path, _params(), META)
    with zipfile.ZipFile(path) as z:
        info = z.getinfo("W1.npy")
    data_start = info.header_offset + 30 + len(info.filename) + len(info.extra) + 128
    assert data_start <= 400 < info.header_offset + info.compress_size


@pytest.mark.parametrize("expect,fragment", [
    ({"encoding": "scaled", "n_inputs": 16},
     "trained for state encoding 'onehot' (24 inputs), this world uses 'scaled' (16)"),
    ({"actions": ["F", "L45", "R45"]}, "trained for actions"),
    ({"n_outputs": 7}, "6 outputs"),
    ({"activation": "relu"}, "activation"),
], ids=["encoding", "actions", "outputs", "other-key"])
def test_expect_mismatch_is_refused_with_the_reason(tmp_path, expect, fragment):
    path = tmp_path / "w.npz"
    save_weights(path, _params(d=24), {**META, "encoding": "onehot"})
    with pytest.raises(WeightsError) as exc_info:
        load_weights(path, expect=expect)
    _assert_one_line_error(path, exc_info, fragment)


def test_save_refuses_non_finite_weights(tmp_path):
    params = _params()
    params["b2"][0] = np.inf
    with pytest.raises(WeightsError, match="non-finite"):
        save_weights(tmp_path / "w.npz", params, META)
    assert not (tmp_path / "w.npz").exists()


def test_save_requires_metadata_keys(tmp_path):
    with pytest.raises(ValueError, match="world_hash"):
        save_weights(tmp_path / "w.npz", _params(),
                     {k: v for k, v in META.items() if k != "world_hash"})


# --------------------------------------------------------------------------- atomic writes
def _no_temp_files(folder) -> bool:
    return not [p for p in os.listdir(folder) if p.endswith(".tmp")]


def test_failed_replace_leaves_old_file_and_no_temp(tmp_path, monkeypatch):
    path = tmp_path / "w.npz"
    save_weights(path, _params(), META)
    old = path.read_bytes()

    def boom(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(WeightsError) as exc_info:
        save_weights(path, _params(np.float32), META)
    _assert_one_line_error(path, exc_info, "cannot write")
    assert path.read_bytes() == old
    assert _no_temp_files(tmp_path)


def test_writer_failing_mid_way_leaves_old_file_and_no_temp(tmp_path):
    path = tmp_path / "notes.txt"
    atomic.atomic_write_text(path, "old contents")

    def half_then_fail(fh):
        fh.write(b"new con")
        raise RuntimeError("interrupted")

    with pytest.raises(RuntimeError):
        atomic._atomic_write(path, half_then_fail)
    assert path.read_text() == "old contents"
    assert _no_temp_files(tmp_path)


def test_atomic_write_text_replaces_and_keeps_mode(tmp_path):
    path = tmp_path / "a.txt"
    atomic.atomic_write_text(path, "one")
    os.chmod(path, 0o640)
    atomic.atomic_write_bytes(path, b"two")
    assert path.read_text() == "two"
    assert path.stat().st_mode & 0o777 == 0o640
    assert _no_temp_files(tmp_path)


def test_atomic_save_npz_refuses_object_arrays(tmp_path):
    with pytest.raises(ValueError, match="pickle"):
        atomic.atomic_save_npz(tmp_path / "x.npz", {"a": np.array([None], dtype=object)})
    assert os.listdir(tmp_path) == []


@pytest.mark.slow
def test_every_truncation_and_bit_flip_is_refused_or_harmless(tmp_path):
    # Exhaustive over a tiny file: each prefix and each single flipped bit (lowest bit of each
    # byte) must raise WeightsError, or, where the flip hits bytes nobody reads (zip
    # timestamps, attributes), load exactly the original arrays and metadata. Never another
    # exception, never silently different weights.
    good_path = tmp_path / "good.npz"
    params = mlp.init_params(3, 4, 6, "tanh", np.random.default_rng(0), np.float64)
    save_weights(good_path, params, META)  # six outputs: one per action META lists
    good = good_path.read_bytes()
    ref_params, ref_meta = load_weights(good_path)
    path = tmp_path / "w.npz"
    variants = [good[:n] for n in range(len(good))]
    for i in range(len(good)):
        flipped = bytearray(good)
        flipped[i] ^= 0x01
        variants.append(bytes(flipped))
    for data in variants:
        path.unlink(missing_ok=True)  # truncating in place is 100x slower on some filesystems
        path.write_bytes(data)
        try:
            loaded, meta = load_weights(path)
        except WeightsError as e:
            assert "\n" not in str(e)
            continue
        assert meta == ref_meta
        for k in mlp.PARAM_KEYS:
            assert loaded[k].dtype == ref_params[k].dtype
            np.testing.assert_array_equal(loaded[k], ref_params[k])


def test_learner_checkpoint_through_a_file_resumes_bit_identically(tmp_path):
    # the checkpoint path the trainer uses: state_dict -> atomic_save_npz -> read_npz ->
    # load_state_dict; must continue exactly like the run that never stopped
    from navrl.agent.qlearning import DQNLearner
    from navrl.world.schema import Agent

    cfg = Agent(optimizer="adam", replay_size=64, batch_size=8, learning_starts=10,
                target_update=5)
    rng = np.random.default_rng(1)
    data = [(rng.random((2, 16)), rng.integers(0, 6, 2), rng.normal(size=2),
             rng.random((2, 16)), rng.random(2) < 0.2) for _ in range(80)]
    straight = DQNLearner(cfg, 16, np.random.default_rng(2))
    first = DQNLearner(cfg, 16, np.random.default_rng(2))
    for batch in data[:40]:
        straight.observe(*batch)
        first.observe(*batch)
    path = tmp_path / "ckpt.npz"
    atomic_save_npz(path, {k: np.asarray(v) for k, v in first.state_dict().items()})
    resumed = DQNLearner(cfg, 16, np.random.default_rng(3))
    resumed.load_state_dict(read_npz(path))
    for batch in data[40:]:
        straight.observe(*batch)
        resumed.observe(*batch)
    for k in mlp.PARAM_KEYS:
        np.testing.assert_array_equal(resumed.params[k], straight.params[k])


# --------------------------------------------------------------------------- size bounds
def _npy(array: np.ndarray, pad: int = 0) -> bytes:
    """``array`` as .npy bytes, with ``pad`` zero bytes after its data (np.load ignores
    them: only the CRC and the size say they are there)."""
    buf = io.BytesIO()
    np.save(buf, array)
    return buf.getvalue() + bytes(pad)


def _zip(path, members: dict[str, bytes], deflated: tuple[str, ...] = ()) -> None:
    with zipfile.ZipFile(path, "w") as z:
        for name, data in members.items():
            z.writestr(name + ".npy", data, zipfile.ZIP_DEFLATED if name in deflated
                       else zipfile.ZIP_STORED)


def _opened_members(monkeypatch) -> list[str]:
    """The zip members anything opens from now on (each read of a member starts there)."""
    opened: list[str] = []
    real = zipfile.ZipFile.open

    def watched(self, name, *args, **kwargs):
        opened.append(getattr(name, "filename", name))
        return real(self, name, *args, **kwargs)

    monkeypatch.setattr(zipfile.ZipFile, "open", watched)
    return opened


def test_a_zip_bomb_is_refused_by_its_declared_size_before_it_is_unpacked(tmp_path, monkeypatch):
    # W1 holds its 16 x 32 floats and then 64 MiB of zeros: deflated, the file is ~70 KB; the
    # metadata declares 16 x 32 x 8 = 4,096 bytes for it, so the zip directory's size alone
    # (about 64 MiB) refuses it, and the member is never opened
    good = tmp_path / "good.npz"
    save_weights(good, _params(), META)
    arrays = _arrays_of(good)
    members = {k: _npy(v) for k, v in arrays.items()}
    members["W1"] = _npy(arrays["W1"], pad=64 * 2**20)
    path = tmp_path / "bomb.npz"
    _zip(path, members, deflated=("W1",))
    assert path.stat().st_size < 2**20
    opened = _opened_members(monkeypatch)
    with pytest.raises(WeightsError) as exc_info:
        load_weights(path)
    _assert_one_line_error(path, exc_info, "'W1' unpacks to", "4096 bytes its metadata declares")
    assert "W1.npy" not in opened


def test_deflated_members_within_their_declared_sizes_still_load(tmp_path):
    # a file re-saved with np.savez_compressed: every member compressed, none larger than
    # the metadata says
    good = tmp_path / "good.npz"
    save_weights(good, _params(), META)
    arrays = _arrays_of(good)
    path = tmp_path / "compressed.npz"
    np.savez_compressed(path, **arrays)
    params, meta = load_weights(path)
    for k in mlp.PARAM_KEYS:
        np.testing.assert_array_equal(params[k], arrays[k])
    assert meta["layer_sizes"] == [16, 32, 6]


def test_a_network_larger_than_any_navrl_builds_is_refused_unread(tmp_path, monkeypatch):
    # agent.hidden is at most 4,096: a file declaring a million hidden units is refused by its
    # metadata before any array is opened
    good = tmp_path / "good.npz"
    meta = save_weights(good, _params(), META)
    arrays = _arrays_of(good)
    arrays["metadata"] = _meta_array({**meta, "layer_sizes": [16, 10**6, 6]})
    path = tmp_path / "w.npz"
    _write_npz(path, arrays)
    opened = _opened_members(monkeypatch)
    with pytest.raises(WeightsError) as exc_info:
        load_weights(path)
    _assert_one_line_error(path, exc_info, "at most 4096 hidden")
    assert opened == ["metadata.npy"]


def test_an_npy_header_declaring_more_than_its_member_holds_is_refused_unallocated(tmp_path):
    # the header says 10**12 floats (8 TB) in a member of a few hundred bytes: refused from
    # the header, before numpy would allocate the array
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False,
                                                  "shape": (10**12,)})
    path = tmp_path / "checkpoint.npz"
    _zip(path, {"trainer.obs": header.getvalue() + bytes(64)})
    with pytest.raises(WeightsError) as exc_info:
        read_npz(path)
    _assert_one_line_error(path, exc_info, "trainer.obs", "header declares")


def test_a_checkpoint_member_unpacking_past_its_stored_size_is_refused(tmp_path, monkeypatch):
    # navrl writes checkpoints uncompressed: a member's data can take no more than its bytes
    # in the file, so a deflated member (a bomb) is refused by the zip directory alone
    path = tmp_path / "checkpoint.npz"
    _zip(path, {"a": _npy(np.arange(3.0)), "b": _npy(np.zeros(2**20))}, deflated=("b",))
    opened = _opened_members(monkeypatch)
    with pytest.raises(WeightsError) as exc_info:
        read_npz(path)
    _assert_one_line_error(path, exc_info, "'b' unpacks to", "stored size")
    assert "b.npy" not in opened


def test_a_fortran_order_array_reads_back_as_saved(tmp_path):
    path = tmp_path / "checkpoint.npz"
    array = np.asfortranarray(np.arange(12.0).reshape(3, 4))
    atomic_save_npz(path, {"f": array, "s": np.array("text"), "e": np.zeros((0, 5))})
    back = read_npz(path)
    np.testing.assert_array_equal(back["f"], array)
    assert back["f"].flags.f_contiguous and back["f"].flags.writeable
    assert back["s"] == np.array("text") and back["e"].shape == (0, 5)
