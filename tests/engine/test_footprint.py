"""The memory estimate of a batch of worlds: against a directly measured peak, and the refusal
of a batch that cannot fit, before anything is built."""

from __future__ import annotations

import pytest
from support import WORLDS, make_world, run_navrl

from navrl.engine import footprint
from navrl.errors import NavrlError
from navrl.world import load_world


def crowded_with_statics(n: int):
    obstacles = [{"shape": "cylinder", "center": [1.5 + (i % 17), 1.5 + 1.0 * (i // 17)],
                  "radius": 0.1} for i in range(n)]
    return make_world({"arena": {"width": 20, "height": 20}, "obstacles": obstacles,
                       "robot": {"start": {"x": 0.6, "y": 19.4}},
                       "missions": {"A": [[19.4, 19.4]]}})


@pytest.mark.slow  # steps 1,024 worlds under tracemalloc
@pytest.mark.parametrize("world", ["a", "60-statics"])
def test_the_probe_predicts_a_four_times_larger_batch_within_a_factor_of_two(world):
    # probed at 256 worlds, checked at 1,024: the traced peak grows about linearly with B
    world = load_world(WORLDS / "a.yaml") if world == "a" else crowded_with_statics(60)
    predicted = footprint.bytes_per_world(world) * 1024
    measured = footprint.peak_step_bytes(world, 1024)
    assert 0.5 <= measured / predicted <= 2.0


@pytest.mark.slow
def test_more_static_obstacles_cost_more_per_world():
    assert footprint.bytes_per_world(crowded_with_statics(200)) > \
        2 * footprint.bytes_per_world(load_world(WORLDS / "a.yaml"))


def test_a_batch_that_does_not_fit_is_refused_naming_the_option_and_what_fits(monkeypatch):
    world = load_world(WORLDS / "a.yaml")
    per_world = footprint.bytes_per_world(world)
    monkeypatch.setattr(footprint, "available_bytes", lambda: int(per_world * 1000))
    footprint.check_worlds_fit(world, 700)  # 700 worlds fit in 80 % of 1,000 worlds' memory
    with pytest.raises(NavrlError, match=r"--worlds 900 .* use --worlds [78]\d\d or fewer"):
        footprint.check_worlds_fit(world, 900)


@pytest.mark.slow  # probes of 256 worlds
@pytest.mark.parametrize("world", ["a", "tiny", "60-statics"])
def test_the_small_probe_errs_high(world):
    # a batch the small probe passes is passed on the strength of this: its fixed part is
    # shared by 4 worlds, not 256, so its estimate a world is the larger
    world = crowded_with_statics(60) if world == "60-statics" else load_world(WORLDS /
                                                                           f"{world}.yaml")
    footprint.bytes_per_world(world, footprint.SMALL_PROBE)  # caches (layout, tour) built
    small = footprint.bytes_per_world(world, footprint.SMALL_PROBE)
    assert small >= footprint.bytes_per_world(world, footprint.PROBE_WORLDS)


class Probes:
    """peak_step_bytes as FIXED + B x PER bytes, recording the batch sizes probed."""

    FIXED, PER = 400_000, 60_000

    def __init__(self, monkeypatch, available: float):
        self.sizes: list[int] = []
        monkeypatch.setattr(footprint, "peak_step_bytes", self.peak)
        monkeypatch.setattr(footprint, "available_bytes", lambda: int(available))

    def peak(self, world, worlds, steps=footprint.PROBE_STEPS):
        self.sizes.append(worlds)
        return self.FIXED + worlds * self.PER

    @classmethod
    def per_world(cls, probe: int) -> float:
        return cls.FIXED / probe + cls.PER


def refused(world, worlds: int) -> str:
    with pytest.raises(NavrlError) as info:
        footprint.check_worlds_fit(world, worlds)
    assert "\n" not in str(info.value)
    return str(info.value)


def test_a_batch_of_256_that_does_not_fit_is_refused(monkeypatch):
    # 256 worlds of 160 KB each by the small probe, in 30 MB of which 80 % may be used
    world = load_world(WORLDS / "a.yaml")
    probes = Probes(monkeypatch, 30e6)
    per = Probes.per_world(footprint.SMALL_PROBE)
    assert 256 * per > footprint.HEADROOM * 30e6
    message = refused(world, 256)
    fit = int(footprint.HEADROOM * 30e6 / per)
    assert "--worlds 256 " in message and f"use --worlds {fit} or fewer" in message
    assert "measured on 4" in message and probes.sizes == [footprint.SMALL_PROBE]


def test_no_probe_is_larger_than_the_small_probe_says_fits(monkeypatch):
    # 256 probe worlds would need 256 x 160 KB = 41 MB: more than 80 % of 40 MB
    world = load_world(WORLDS / "a.yaml")
    probes = Probes(monkeypatch, 40e6)
    assert footprint.PROBE_WORLDS * Probes.per_world(4) > footprint.HEADROOM * 40e6
    assert "measured on 4" in refused(world, 4096)
    assert probes.sizes == [footprint.SMALL_PROBE]


def test_a_batch_the_small_probe_does_not_pass_is_measured_again_on_256(monkeypatch):
    # 1,000 worlds: 61.6 MB by the 256-world probe, 160 MB by the small one
    world = load_world(WORLDS / "a.yaml")
    need = 1000 * Probes.per_world(footprint.PROBE_WORLDS)
    probes = Probes(monkeypatch, need / footprint.HEADROOM * 1.001)
    footprint.check_worlds_fit(world, 1000)
    assert probes.sizes == [footprint.SMALL_PROBE, footprint.PROBE_WORLDS]
    available = int(need / footprint.HEADROOM * 0.999)
    probes = Probes(monkeypatch, available)
    message = refused(world, 1000)
    fit = int(footprint.HEADROOM * available / Probes.per_world(footprint.PROBE_WORLDS))
    assert fit in (998, 999) and f"use --worlds {fit} or fewer" in message
    assert "measured on 256" in message


def test_a_batch_the_small_probe_passes_is_probed_once(monkeypatch):
    world = load_world(WORLDS / "a.yaml")
    for worlds in (1, 3, 300, 5000):
        probe = min(worlds, footprint.SMALL_PROBE)  # fewer worlds: their own engine
        probes = Probes(monkeypatch, worlds * Probes.per_world(probe) / footprint.HEADROOM)
        footprint.check_worlds_fit(world, worlds)  # fits exactly
        assert probes.sizes == [probe]


def test_a_world_of_which_not_one_fits_says_so(monkeypatch):
    Probes(monkeypatch, Probes.per_world(1) / 2)
    assert "not even one world fits" in refused(load_world(WORLDS / "a.yaml"), 1)


def test_a_probe_inside_a_traced_run_keeps_the_trace():
    import tracemalloc

    world = load_world(WORLDS / "tiny.yaml")
    alone = footprint.peak_step_bytes(world, 4)
    tracemalloc.start()
    try:
        held = bytearray(1 << 20)  # traced before the probe: not the probe's
        inside = footprint.peak_step_bytes(world, 4)
        assert tracemalloc.is_tracing()
        assert tracemalloc.get_traced_memory()[0] >= len(held)
    finally:
        tracemalloc.stop()
    assert 0.9 * alone <= inside <= 1.1 * alone


def test_eval_refuses_before_any_case_runs(monkeypatch, capsys, tmp_path):
    monkeypatch.setattr(footprint, "available_bytes", lambda: 10 * 2**20)  # 10 MiB
    csv = tmp_path / "e.csv"
    code, out, err = run_navrl(["eval", "a", "--policy", "goal", "--episodes", "4096",
                                "--worlds", "4096", "--csv", str(csv)], capsys)
    assert code == 2 and out == "" and not csv.exists()
    assert len(err.strip().splitlines()) == 1 and "--worlds 4096" in err and "GiB" in err


def test_train_refuses_too_many_worlds_before_the_run_folder_is_written(monkeypatch, capsys,
                                                                        tmp_path):
    monkeypatch.setattr(footprint, "available_bytes", lambda: 10 * 2**20)
    code, _, err = run_navrl(["train", "a", "--worlds", "2048", "--episodes", "2048",
                              "--out", str(tmp_path / "run"), "-q"], capsys)
    assert code == 2 and "--worlds 2048" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "run").exists()
