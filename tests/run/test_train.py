"""Training runs: resume equals an uninterrupted run, determinism, run folders."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from support import StopAfter, make_world

from navrl.agent.weights import load_weights
from navrl.engine.shards import can_fork
from navrl.errors import RunDirError
from navrl.run.train import CSV_FIELDS, Trainer

SMALL = {
    "arena": {"width": 8, "height": 8},
    "dynamic": {"random": {"count": 3, "speed": [0.1, 0.3]}},
    "robot": {"start": {"x": 1, "y": 1, "heading_deg": 45}},
    "missions": {"A": [[7, 7], [1, 7]], "B": [[7, 1]]},
    "episode": {"step_cap": 60},
    "train": {"episodes": 14, "checkpoint_every": 4,
              "schedule": [{"mission": "A"}, {"mission": "B", "from_episode": 8}]},
}


def small(**over):
    return make_world(over, base=SMALL)



def files(run):
    csv_text = (run / "episodes.csv").read_text()
    params, meta = load_weights(run / "weights.npz")
    return csv_text, params, meta


@pytest.mark.slow
@pytest.mark.parametrize("profile, worlds, stops", [
    ("paper", 1, [37]), ("paper", 3, [20, 55]), ("dqn", 2, [30])],
    ids=["paper-B1", "paper-B3-twice", "dqn-B2"])
def test_resume_ends_with_the_same_weights_and_csv(tmp_path, profile, worlds, stops):
    over = {"train.profile": profile, "train.worlds": worlds}
    if profile == "dqn":
        over.update({"agent.learning_starts": 16, "agent.batch_size": 8,
                     "agent.target_update": 10})
    world = small(**{k: v for k, v in over.items()})
    Trainer(world, tmp_path / "whole").run()
    part = tmp_path / "part"
    res = Trainer(world, part, should_stop=StopAfter(stops[0])).run()
    assert res.interrupted and not (part / "weights.npz").exists()
    for n in stops[1:]:
        res = Trainer(world, part, resume=True, should_stop=StopAfter(n)).run()
        assert res.interrupted
    res = Trainer(world, part, resume=True).run()
    assert not res.interrupted
    a, b = files(tmp_path / "whole"), files(part)
    assert a[0] == b[0]
    for k in a[1]:
        np.testing.assert_array_equal(a[1][k], b[1][k])


@pytest.mark.determinism
@pytest.mark.skipif(not can_fork(), reason="shards need the fork start method")
def test_worlds_stepped_in_two_processes_write_the_same_files_and_resume_in_one(tmp_path):
    world = small(**{"train.profile": "dqn", "train.worlds": 5, "agent.learning_starts": 16,
                     "agent.batch_size": 8, "agent.target_update": 10})
    Trainer(world, tmp_path / "one").run()
    Trainer(world, tmp_path / "two", sim_processes=2).run()
    part = tmp_path / "part"
    assert Trainer(world, part, sim_processes=2, should_stop=StopAfter(40)).run().interrupted
    Trainer(world, part, resume=True).run()
    for name in ("weights.npz", "episodes.csv", "checkpoint.npz", "summary.json"):
        whole = (tmp_path / "one" / name).read_bytes()
        assert (tmp_path / "two" / name).read_bytes() == whole, name
        assert (part / name).read_bytes() == whole, name


@pytest.mark.slow
def test_resume_reads_the_rows_back_from_the_csv_and_ignores_rows_past_the_checkpoint(
        tmp_path):
    # a stop between the CSV write and the checkpoint write leaves the CSV a row ahead: the
    # checkpoint's valid length decides, and the run still ends byte for byte as an
    # uninterrupted one
    world = small(**{"train.worlds": 3})
    Trainer(world, tmp_path / "whole").run()
    part = tmp_path / "part"
    Trainer(world, part, should_stop=StopAfter(30)).run()
    csv_path = part / "episodes.csv"
    lines = csv_path.read_text().splitlines()
    assert len(lines) >= 2  # a header and at least one row
    extra = lines[-1].split(",")
    extra[0] = "99"  # an episode the checkpoint never saw
    csv_path.write_text("\n".join(lines + [",".join(extra)]) + "\n")
    Trainer(world, part, resume=True).run()
    a, b = files(tmp_path / "whole"), files(part)
    assert a[0] == b[0]
    for k in a[1]:
        np.testing.assert_array_equal(a[1][k], b[1][k])


def test_resume_with_a_row_missing_from_the_csv_names_the_file(tmp_path):
    world = small()
    part = tmp_path / "part"
    Trainer(world, part, should_stop=StopAfter(40)).run()
    csv_path = part / "episodes.csv"
    lines = csv_path.read_text().splitlines()
    assert len(lines) >= 3  # a header and at least two rows
    csv_path.write_text("\n".join(lines[:1] + lines[2:]) + "\n")
    with pytest.raises(RunDirError) as info:
        Trainer(world, part, resume=True)
    assert str(csv_path) in str(info.value) and "episode 1" in str(info.value)
    assert "\n" not in str(info.value)


@pytest.mark.determinism
@pytest.mark.slow
def test_same_seed_gives_byte_identical_files(tmp_path):
    world = small()
    Trainer(world, tmp_path / "a").run()
    Trainer(world, tmp_path / "b").run()
    for name in ("episodes.csv", "weights.npz", "summary.json", "config.yaml"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name


@pytest.mark.slow
def test_other_seed_other_run(tmp_path):
    Trainer(small(), tmp_path / "a").run()
    Trainer(small(**{"train.seed": 1}), tmp_path / "b").run()
    assert (tmp_path / "a" / "episodes.csv").read_text() != \
        (tmp_path / "b" / "episodes.csv").read_text()


@pytest.mark.slow
def test_csv_has_one_row_per_episode_with_every_term(tmp_path):
    Trainer(small(), tmp_path / "r").run()
    with open(tmp_path / "r" / "episodes.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["episode"]) for r in rows] == list(range(1, 15))
    assert list(rows[0]) == CSV_FIELDS
    for r in rows:
        terms = sum(float(r[f]) for f in CSV_FIELDS if f.startswith("r_"))
        assert terms == pytest.approx(float(r["total_reward"]), abs=1e-5)
        assert r["outcome"] in ("success", "collision", "timeout")
        assert r["mission"] == ("A" if int(r["episode"]) < 8 else "B")


@pytest.mark.slow
def test_existing_run_folder_is_never_overwritten_silently(tmp_path):
    Trainer(small(), tmp_path / "r").run()
    before = (tmp_path / "r" / "episodes.csv").read_bytes()
    with pytest.raises(RunDirError, match="--resume"):
        Trainer(small(**{"train.seed": 5}), tmp_path / "r")
    assert (tmp_path / "r" / "episodes.csv").read_bytes() == before
    Trainer(small(**{"train.seed": 5}), tmp_path / "r", force=True).run()
    assert (tmp_path / "r" / "episodes.csv").read_bytes() != before


def test_resume_refuses_a_changed_world(tmp_path):
    Trainer(small(), tmp_path / "r", should_stop=StopAfter(10)).run()
    with pytest.raises(RunDirError, match="differ"):
        Trainer(small(**{"agent.lr": 0.5}), tmp_path / "r", resume=True)


@pytest.mark.slow
def test_init_weights_start_from_a_previous_run(tmp_path):
    Trainer(small(), tmp_path / "a").run()
    params, _ = load_weights(tmp_path / "a" / "weights.npz")
    t = Trainer(small(**{"train.seed": 2}), tmp_path / "b", init_weights=tmp_path / "a" / "weights.npz")
    for k in params:
        np.testing.assert_array_equal(t.learner.params[k], params[k])


def test_safe_state_steps_are_labelled_with_the_nearest_forward_turn():
    from navrl.run.train import nearest_turn_action
    from navrl.spaces import GOAL

    deg = np.radians
    actions = np.array([GOAL, GOAL, GOAL, GOAL, GOAL, 5])
    bearing = deg(np.array([0.0, 14.0, 16.0, -50.0, 170.0, 40.0]))
    # F, F, L30, R60, L60 (beyond 60 deg takes the sharpest turn); a network action stays
    np.testing.assert_array_equal(nearest_turn_action(actions, bearing), [0, 0, 1, 4, 2, 5])


def test_nearest_forward_action_wraps_and_is_the_potential_fields_mapping():
    from navrl.spaces import nearest_forward_action

    deg = np.radians
    angles = deg(np.array([0.0, 14.0, 16.0, -50.0, 170.0, -170.0, 44.0, 46.0]))
    # F F L30 R60 L60 R60 L30 L60: past +-60 deg the sharpest turn on that side
    np.testing.assert_array_equal(nearest_forward_action(angles), [0, 0, 1, 4, 2, 4, 1, 2])


@pytest.mark.slow
def test_learning_in_the_safe_state_trains_more_transitions(tmp_path):
    plain = Trainer(small(), tmp_path / "a")
    plain.run()
    both = Trainer(small(**{"agent.learn_safe_state": True}), tmp_path / "b")
    both.run()
    assert sum(r["updates"] for r in both.rows) > sum(r["updates"] for r in plain.rows)
    assert sum(r["updates"] for r in both.rows) == sum(r["steps"] for r in both.rows)


@pytest.mark.slow
@pytest.mark.parametrize("per_row", [True, False], ids=["paper-like", "dqn-like"])
def test_mean_loss_is_the_mean_loss_of_the_updates_whatever_the_number_of_worlds(tmp_path,
                                                                               per_row):
    # a learner whose every update has loss 0.5: one update per learning row (the paper's), or
    # one minibatch update per step however many worlds learn (dqn's); dividing the
    # minibatch's loss by the number of learning worlds would log less than 0.5
    t = Trainer(small(**{"train.worlds": 3}), tmp_path / "r")

    def observe(obs, actions, rewards, next_obs, terminated, learn_mask, ended=None):
        n = int(learn_mask.sum()) if per_row else int(learn_mask.any())
        return n, 0.5 * n

    t.learner.observe = observe
    t.run()
    logged = [r["mean_loss"] for r in t.rows if r["updates"]]
    assert logged and all(v == 0.5 for v in logged)


@pytest.mark.slow
def test_cli_reports_the_least_squares_trend_of_each_mission(tmp_path):
    # the Fig. 5 trend line printed by `navrl train`: slopes over all episodes and per mission,
    # against numpy's own least-squares fit of episodes.csv
    import re

    import yaml
    from click.testing import CliRunner

    from navrl import cli

    world = tmp_path / "small.yaml"
    world.write_text(yaml.safe_dump(SMALL))
    out = tmp_path / "run"
    result = CliRunner().invoke(cli.cli, ["train", str(world), "--out", str(out)])
    assert result.exit_code == 0, result.output
    with open(out / "episodes.csv") as f:
        rows = list(csv.DictReader(f))
    line = next(ln for ln in result.output.splitlines() if ln.startswith("trend slope"))

    def fit(sel):
        ep = [float(r["episode"]) for r in sel]
        return np.polyfit(ep, [float(r["total_reward"]) for r in sel], 1)[0]

    slopes = [float(x) for x in re.findall(r"(?:: |slope )([+-]\d+\.\d+)", line)]
    expect = [fit(rows)] + [fit([r for r in rows if r["mission"] == m]) for m in ("A", "B")]
    assert "episodes 1-7 (mission A)" in line and "episodes 8-14 (mission B)" in line
    np.testing.assert_allclose(slopes, expect, atol=6e-5)


# --------------------------------------------------------------------------- budgets in steps
DQN_STEPS = {"train.profile": "dqn", "train.worlds": 3, "train.steps": 600,
             "train.checkpoint_every_steps": 150, "agent.learning_starts": 16,
             "agent.batch_size": 8, "agent.target_update": 10, "agent.n_step": 3,
             "agent.updates_per_step": 2, "agent.explore_decay_steps": 400}


@pytest.mark.slow
def test_a_step_budget_runs_that_many_env_steps_and_logs_only_finished_episodes(tmp_path):
    world = small(**DQN_STEPS)
    res = Trainer(world, tmp_path / "r").run()
    # 600 env steps of 3 worlds: 200 batched steps
    assert res.env_steps == 600
    rows = list(csv.DictReader(open(tmp_path / "r" / "episodes.csv")))
    assert sum(int(r["steps"]) for r in rows) <= 600 and len(rows) == len(res.rows)
    assert [int(r["episode"]) for r in rows] == sorted(int(r["episode"]) for r in rows)


@pytest.mark.slow
def test_a_step_budget_not_divisible_by_the_worlds_rounds_up_to_whole_steps(tmp_path):
    world = small(**{**DQN_STEPS, "train.steps": 601})
    assert Trainer(world, tmp_path / "r").run().env_steps == 603


@pytest.mark.determinism
@pytest.mark.slow
def test_resume_with_a_step_budget_nstep_and_replay_is_byte_identical(tmp_path):
    world = small(**DQN_STEPS)
    Trainer(world, tmp_path / "whole").run()
    part = tmp_path / "part"
    assert Trainer(world, part, should_stop=StopAfter(70)).run().interrupted
    assert Trainer(world, part, resume=True, should_stop=StopAfter(45)).run().interrupted
    Trainer(world, part, resume=True).run()
    a, b = files(tmp_path / "whole"), files(part)
    assert a[0] == b[0]
    for k in a[1]:
        np.testing.assert_array_equal(a[1][k], b[1][k])


def test_exploration_by_env_steps_falls_linearly_to_its_floor(tmp_path):
    world = small(**{**DQN_STEPS, "agent.explore_start": 1.0, "agent.explore_min": 0.2})
    t = Trainer(world, tmp_path / "r")
    for batched, want in ((0, 1.0), (50, 1.0 - 0.8 * 150 / 400), (100, 1.0 - 0.8 * 300 / 400),
                          (200, 0.2)):
        t.batched_steps = batched
        assert t.explore_value() == pytest.approx(want)


@pytest.mark.slow
def test_the_step_size_follows_its_schedule(tmp_path):
    world = small(**{**DQN_STEPS, "agent.lr": 0.01, "agent.lr_min": 0.001,
                     "agent.lr_decay_steps": 300})
    t = Trainer(world, tmp_path / "r")
    assert t.learner.lr == pytest.approx(0.01)
    t.run()
    assert t.learner.lr == pytest.approx(0.001)  # 600 env steps is past the decay


@pytest.mark.slow
def test_validation_writes_its_curve_and_the_best_network_and_leaves_training_alone(tmp_path):
    plain = small(**DQN_STEPS)
    validated = small(**{**DQN_STEPS, "train.validate_every": 300, "train.validate_cases": 4})
    Trainer(plain, tmp_path / "plain").run()
    Trainer(validated, tmp_path / "val").run()
    # validation runs its own worlds: the training run is the same bytes with or without it
    assert files(tmp_path / "plain")[0] == files(tmp_path / "val")[0]
    rows = list(csv.DictReader(open(tmp_path / "val" / "validation.csv")))
    assert [(r["env_steps"], r["mission"]) for r in rows] == [
        ("300", "A"), ("300", "B"), ("600", "A"), ("600", "B")]
    _, meta = load_weights(tmp_path / "val" / "best.npz")
    assert meta["validation"]["env_steps"] in (300, 600)


@pytest.mark.slow
def test_progress_reports_the_step_budget_and_recent_rates(tmp_path):
    seen = []
    Trainer(small(**DQN_STEPS), tmp_path / "r", callback=seen.append).run()
    assert seen and seen[-1].env_steps_total == 600
    assert all(a.env_steps <= b.env_steps for a, b in zip(seen, seen[1:]))
    last = seen[-1]
    assert 0.0 <= last.collision_rate <= 1.0 and last.replay_ratio > 0
    assert last.fraction <= 1.0
