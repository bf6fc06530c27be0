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


def test_small_batches_are_not_probed(monkeypatch):
    monkeypatch.setattr(footprint, "available_bytes", lambda: 1)
    footprint.check_worlds_fit(load_world(WORLDS / "a.yaml"), footprint.CHECK_FROM - 1)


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
