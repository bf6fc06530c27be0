"""End-to-end training speed: env-steps/s of the whole loop (act, step, store, sample, update,
log) beside the pure simulator at the same number of worlds, in the same process.

Each configuration runs in a fresh process (so peak RSS is its own): worlds/a.yaml, the dqn
learner (float32 network and replay, one minibatch of max(64, B / 4) per step, so the replay
ratio is at least 0.25), or another preset with --learner. Timed: ``--seconds`` of training
after a warm-up that fills the replay past ``learning_starts``; checkpoint writes are left out
(their cost is the disk's; a step budget checkpoints every 10 % of the run). Then the pure
simulator (``VecEnv.step`` with random actions) for as long, in the same process.

Where the time goes: each phase's share of the loop, timed by wrapping the calls:
``sim`` (VecEnv.step), ``act`` (forward + exploration + the hybrid rule), ``replay`` (storing
and the n-step window), ``update`` (sampling and minibatch updates), ``log`` (episode rows),
``other`` (the rest of the loop). The navigator's row splits ``act`` into its parts (rays,
sub-goals, the field's hint, measured motion, shield, forward pass, the rest of the encoding:
``speed_common.wrap_navigator``), printed as a second table.

When stable-baselines3 and torch import (a separate venv, as studies/sb3_baseline.py
uses), SB3's DQN and a plain torch DQN run through ``navrl.gym`` in the same run; otherwise
a note says so.

    python benchmarks/train_speed.py                      # B = 1 ... 4,096, table
    python benchmarks/train_speed.py --worlds 1024 --json # one JSON object per row
    python benchmarks/train_speed.py --replay-sizes 10000,100000,1000000 --worlds 1024
    python benchmarks/train_speed.py --worlds 1024 --two-cores   # both cores, at most
    python benchmarks/train_speed.py --worlds 1024,4096 --sim-processes 1,2  # worlds sharded
    python benchmarks/train_speed.py --learner navigator --worlds 384 --no-sb3

``--learner navigator`` times the navigator profile's own loop (run/navtrain.py: sensing, the
shield and the guide in ``act``, new worlds in ``swap``) with B worlds in its 8 groups.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from speed_common import (NAV_ACT_PHASES, WORLD, Clock, Window, per_second, torch_mlp,
                          wrap_navigator)

PHASES = ("sim", "act", "replay", "update", "log", "swap")


def _settings(learner: str, b: int, replay_size: int) -> tuple[str, list[str]]:
    """(preset, overrides) of a benchmark configuration."""
    batch = max(64, b // 4)
    common = [f"train.worlds={b}", "train.steps=1000000000000",
              "train.checkpoint_every_steps=1000000000000", f"agent.replay_size={replay_size}",
              "agent.dtype=float32", f"agent.batch_size={batch}",
              f"agent.learning_starts={min(replay_size, max(1000, 4 * batch))}"]
    if learner == "dqn":
        return "dqn", common + ["agent.explore_decay_steps=1000000"]
    return learner, common


def measure_one(learner: str, b: int, replay_size: int, seconds: float,
                processes: int = 1) -> dict:
    """One configuration, in this process (with ``processes`` - 1 simulator workers)."""
    from navrl.memory import tune_malloc
    from navrl.run.train import Trainer
    from navrl.world.loader import load_world
    from navrl.world.profiles import apply_preset

    tune_malloc()
    if learner == "navigator":
        return measure_navigator(b, seconds, processes)
    preset, sets = _settings(learner, b, replay_size)
    world = apply_preset(load_world(WORLD), preset, sets)
    with tempfile.TemporaryDirectory() as tmp:
        trainer = Trainer(world, Path(tmp) / "run", sim_processes=processes)
        trainer.save_checkpoint = lambda *a, **k: None  # the disk's cost, not the loop's
        clock = Clock(PHASES)
        lr = trainer.learner
        clock.wrap(trainer.env, "step", "sim")
        clock.wrap(lr, "act", "act")
        clock.wrap(trainer, "_log", "log")
        if hasattr(lr, "update"):
            clock.wrap(lr, "update", "update")
            clock.wrap(lr.replay, "add", "replay")
            clock.wrap(lr.replay, "sample", "update")
            if lr.window is not None:
                clock.wrap(lr.window, "push", "replay")
        starts = world.agent.learning_starts
        # warm-up: until learning has started (or 20 s), then the timed window
        window = Window(clock, seconds,
                        lambda: (len(lr.replay) if hasattr(lr, "replay") else starts) >= starts,
                        lambda: {"steps": trainer.env_steps, "updates": lr.n_updates,
                                 "samples": getattr(lr, "samples", 0)}, warm_max=20)
        trainer.should_stop = window
        trainer.run()
        elapsed = window.elapsed()
        env_steps = trainer.env_steps - window.start["steps"]
        updates = lr.n_updates - window.start["updates"]
        samples = getattr(lr, "samples", 0) - window.start["samples"]
        stored_per_step = env_steps  # upper bound; the ratio below is measured
        ratio = getattr(lr, "replay_ratio", None)
    sim_rate = _pure_sim(world, b, seconds, processes)  # same worlds, same process(es)
    phases = clock.shares(elapsed)
    return {"worlds": b, "learner": learner if processes == 1 else
            f"{learner}, worlds in {processes} processes", "sim_processes": processes,
            "replay_size": replay_size,
            "batch_size": world.agent.batch_size,
            **_rates(env_steps, updates, elapsed, sim_rate),
            "samples_per_update": round(samples / updates, 1) if updates else 0,
            "replay_ratio": round(ratio, 4) if ratio is not None else None,
            "samples_per_transition_timed": round(samples / max(stored_per_step, 1), 4),
            "peak_rss_mb": round(_peak_rss_kb() / 1024, 1),
            "phases": phases, "seconds": round(elapsed, 2)}


def _rates(env_steps: int, updates: int, elapsed: float, sim_rate: float) -> dict:
    """A timed window's env-steps and updates per second, and its share of the pure
    simulator's env-steps per second."""
    return {"env_steps_per_s": round(env_steps / elapsed, 1),
            "sim_env_steps_per_s": round(sim_rate, 1),
            "share_of_sim": round(env_steps / elapsed / sim_rate, 4),
            "updates_per_s": round(updates / elapsed, 2)}


def _peak_rss_kb() -> int:
    """Peak RSS of this process plus its largest ended child (a simulator worker, when the
    worlds were stepped in two processes; both share their pages from before the fork, so
    this counts those twice)."""
    return (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
            + resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)


def _pure_sim(world, b: int, seconds: float, processes: int = 1) -> float:
    """env-steps/s of ``VecEnv.step`` alone with random actions, ``b`` worlds of ``world``
    (stepped in ``processes`` processes)."""
    from navrl.engine.shards import make_env

    env = make_env(world, b, 0, None, processes)
    env.reset()
    rng = np.random.default_rng(0)
    rate = b * per_second(lambda: env.step(rng.integers(0, 6, b)), seconds)
    env.close()
    return rate


def measure_navigator(b: int, seconds: float, processes: int = 1) -> dict:
    """The navigator profile's own loop (run/navtrain.py) with ``b`` worlds in its 8 groups
    (the profile's 384 = 8 x 48), the groups dealt out to ``processes`` processes
    (run/navmix.py). ``act`` is sensing (rays, guide, the field's hint), the shield and the
    network's forward pass; ``swap`` gives a group a new world (generating it, planning its
    graph); validation is off (train.validate_every=null), and the teacher stays at its
    starting probability (the budget is endless). The parts are this process's: with
    workers, what they do while this process waits for them is in ``other``."""
    from navrl.agent.navigator.learner import GridReplay, NStepDQN
    from navrl.engine.env import VecEnv
    from navrl.run.navtrain import NavTrainer
    from navrl.world.loader import load_world
    from navrl.world.profiles import apply_preset

    groups = 8
    world = apply_preset(load_world(WORLD), "navigator", [
        f"navigator.slot_worlds={max(1, b // groups)}", "train.steps=1000000000000",
        "train.validate_every=null"])
    clock = Clock(PHASES + NAV_ACT_PHASES)
    wrap_navigator(clock, (NStepDQN, "q"))
    for cls, name, phase in ((VecEnv, "step", "sim"),
                             (GridReplay, "add_state", "replay"),
                             (GridReplay, "add_outcome", "replay"),
                             (NStepDQN, "update", "update"), (NavTrainer, "_swap", "swap"),
                             (NavTrainer, "_report", "log"),
                             (NavTrainer, "_progress_row", "log"),
                             (NavTrainer, "_write_progress", "log")):
        clock.wrap(cls, name, phase)
    with tempfile.TemporaryDirectory() as tmp:
        trainer = NavTrainer(world, Path(tmp) / "run", processes=processes)
        agent = world.agent
        window = Window(clock, seconds,
                        lambda: trainer.replay.ready(agent.n_step, agent.learning_starts),
                        lambda: {"steps": trainer.env_steps, "batched": trainer.batched_steps},
                        warm_max=120)
        trainer.should_stop = window
        trainer.run()
        elapsed = window.elapsed()
        phases = clock.shares(elapsed)
        phases["act"] = round(sum(phases[k] for k in NAV_ACT_PHASES), 4)
        env_steps = trainer.env_steps - window.start["steps"]
        updates = (trainer.batched_steps - window.start["batched"]) * agent.updates_per_step
        n = trainer.n_worlds
    sim_rate = _pure_sim(load_world(WORLD), n, seconds, processes)  # in as many processes
    return {"worlds": n, "learner": "navigator" if processes == 1 else
            f"navigator, groups in {processes} processes", "sim_processes": processes,
            "replay_size": world.navigator.replay_steps * n,
            "batch_size": agent.batch_size,
            **_rates(env_steps, updates, elapsed, sim_rate),
            "samples_per_update": agent.batch_size,
            "replay_ratio": round(agent.batch_size * agent.updates_per_step / n, 4),
            "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
            "phases": phases, "seconds": round(elapsed, 2)}


def _sb3_rows(seconds: float) -> list[dict] | str:
    """SB3 DQN and a plain torch DQN through navrl.gym, or why they were not run."""
    try:
        import stable_baselines3  # noqa: F401
        import torch
    except ImportError:
        return ("stable-baselines3 / torch not importable here: run this script from a venv "
                "with `pip install -e '.[gym]' stable-baselines3 torch==2.13.0` for their rows")
    import gymnasium as gym
    from stable_baselines3 import DQN
    from stable_baselines3.common.env_util import make_vec_env

    import navrl.gym  # noqa: F401  (registers the ids)

    torch.set_num_threads(1)
    rows = []
    for n_envs in (1, 8, 64, 256, 1024):
        # SB3 asks for rgb_array frames by default; navrl renders text frames only
        venv = make_vec_env("navrl/A-v0", n_envs=n_envs, env_kwargs={"render_mode": None})
        model = DQN("MlpPolicy", venv, learning_starts=1000, verbose=0, seed=0)
        model.learn(2000)  # warm-up past learning_starts
        chunk = max(2000, 8 * n_envs)  # a few of SB3's updates (every 4 vector steps) a chunk
        rate = chunk * per_second(lambda: model.learn(chunk, reset_num_timesteps=False),
                                  seconds)
        rows.append({"worlds": n_envs, "learner": "sb3-dqn", "env_steps_per_s": round(rate, 1)})
    rows.append(_torch_dqn(seconds, gym, torch))
    return rows


def _torch_dqn(seconds: float, gym, torch) -> dict:
    """A plain torch DQN (64 x 64 tanh MLP, Adam, replay, target net) on navrl.gym's batched
    vector env, the same per-step work as navrl's dqn learner."""
    best = None
    for n in (64, 256, 1024):
        step, filled, batch = _torch_dqn_step(gym, torch, n)
        while filled() < 4 * batch:  # warm-up: the replay holds a few minibatches
            step()
        rate = n * per_second(step, seconds)
        if best is None or rate > best["env_steps_per_s"]:
            best = {"worlds": n, "learner": "torch-dqn", "env_steps_per_s": round(rate, 1)}
    return best


def _torch_dqn_step(gym, torch, n: int):
    """(one step of the torch DQN on ``n`` worlds: act, step, store, one minibatch update;
    how many transitions its replay holds; its minibatch size)."""
    venv = gym.make_vec("navrl/A-v0", num_envs=n, vectorization_mode="vector_entry_point")
    d = venv.single_observation_space.shape[0]
    net, target = torch_mlp(torch, d, 64, 6), torch_mlp(torch, d, 64, 6)
    target.load_state_dict(net.state_dict())
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    cap, batch = 1_000_000, max(64, n // 4)
    buf_o = torch.zeros(cap, d)
    buf_n = torch.zeros(cap, d)
    buf_a = torch.zeros(cap, dtype=torch.long)
    buf_r = torch.zeros(cap)
    buf_t = torch.zeros(cap)
    obs, _ = venv.reset(seed=0)
    pos = size = 0

    def step() -> None:
        nonlocal obs, pos, size
        with torch.no_grad():
            q = net(torch.as_tensor(obs, dtype=torch.float32))
        actions = q.argmax(1).numpy()
        explore = np.random.random(n) < 0.1
        actions = np.where(explore, np.random.randint(0, 6, n), actions)
        nxt, r, term, trunc, _ = venv.step(actions)
        idx = (pos + np.arange(n)) % cap
        buf_o[idx] = torch.as_tensor(obs, dtype=torch.float32)
        buf_n[idx] = torch.as_tensor(nxt, dtype=torch.float32)
        buf_a[idx] = torch.as_tensor(actions)
        buf_r[idx] = torch.as_tensor(r, dtype=torch.float32)
        buf_t[idx] = torch.as_tensor(term, dtype=torch.float32)
        pos, size = (pos + n) % cap, min(size + n, cap)
        obs = nxt
        if size >= batch:
            j = torch.randint(0, size, (batch,))
            with torch.no_grad():
                y = buf_r[j] + 0.9 * (1 - buf_t[j]) * target(buf_n[j]).max(1).values
            qsa = net(buf_o[j]).gather(1, buf_a[j, None])[:, 0]
            loss = torch.nn.functional.smooth_l1_loss(qsa, y)
            opt.zero_grad()
            loss.backward()
            opt.step()

    return step, lambda: size, batch


def run_child(learner: str, b: int, replay_size: int, seconds: float,
              processes: int = 1) -> dict:
    proc = subprocess.run([sys.executable, __file__, "--one", learner, str(b), str(replay_size),
                           str(seconds), str(processes)], capture_output=True, text=True,
                          env={**os.environ, "OPENBLAS_NUM_THREADS": "1",
                               "OMP_NUM_THREADS": "1"})
    if proc.returncode:
        raise SystemExit(f"configuration {learner} B={b} failed:\n{proc.stderr}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def run_pair(learner: str, b: int, replay_size: int, seconds: float) -> dict:
    """Two children of B/2 worlds at once, one per core: the most a loop split over the two
    cores could reach (it leaves out what sharing one learner between them would cost)."""
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, __file__, "--one", learner, str(b // 2), str(replay_size // 2),
           str(seconds), "1"]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              env=env) for _ in range(2)]
    got = []
    for proc in procs:
        out, err = proc.communicate()
        if proc.returncode:
            raise SystemExit(f"configuration {learner} 2 x B={b // 2} failed:\n{err}")
        got.append(json.loads(out.strip().splitlines()[-1]))
    return {"worlds": b, "learner": f"{learner}, 2 processes of {b // 2}",
            "replay_size": replay_size,
            "env_steps_per_s": round(sum(g["env_steps_per_s"] for g in got), 1),
            "sim_env_steps_per_s": round(sum(g["sim_env_steps_per_s"] for g in got), 1),
            "share_of_sim": round(sum(g["env_steps_per_s"] for g in got)
                                  / sum(g["sim_env_steps_per_s"] for g in got), 4),
            "updates_per_s": round(sum(g["updates_per_s"] for g in got), 2),
            "samples_per_update": got[0]["samples_per_update"],
            "replay_ratio": got[0]["replay_ratio"],
            "peak_rss_mb": round(sum(g["peak_rss_mb"] for g in got), 1),
            "phases": {k: round((got[0]["phases"][k] + got[1]["phases"][k]) / 2, 4)
                       for k in got[0]["phases"]}}


def _table(rows: list[dict]) -> str:
    head = ("| worlds B | learner | replay | env-steps/s | sim env-steps/s | share of sim | "
            "updates/s | samples/update | replay ratio | peak RSS [MB] | "
            + " | ".join(PHASES + ("other",)) + " |")
    lines = [head, "|" + "---:|" * (10 + len(PHASES) + 1)]
    for r in rows:
        ph = r.get("phases", {})
        lines.append(
            f"| {r['worlds']:,} | {r['learner']} | {r.get('replay_size', 0):,} | "
            f"{r['env_steps_per_s']:,.0f} | {r.get('sim_env_steps_per_s', 0):,.0f} | "
            f"{100 * r.get('share_of_sim', 0):.0f} % | {r.get('updates_per_s', 0):,.1f} | "
            f"{r.get('samples_per_update', 0):,.0f} | {r.get('replay_ratio') or 0:.2f} | "
            f"{r.get('peak_rss_mb', 0):,.0f} | "
            + " | ".join(f"{100 * ph.get(k, 0):.0f} %" for k in PHASES + ("other",)) + " |")
    split = [r for r in rows if NAV_ACT_PHASES[0] in r.get("phases", {})]
    if split:  # the navigator's act by its parts, as shares of the whole loop
        lines += ["", "| worlds B | learner | act | " + " | ".join(NAV_ACT_PHASES) + " |",
                  "|" + "---:|" * (3 + len(NAV_ACT_PHASES))]
        lines += [f"| {r['worlds']:,} | {r['learner']} | {100 * r['phases']['act']:.1f} % | "
                  + " | ".join(f"{100 * r['phases'][k]:.1f} %" for k in NAV_ACT_PHASES) + " |"
                  for r in split]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", default="1,8,64,256,1024,4096")
    ap.add_argument("--learner", default="dqn", help="comma separated: dqn or a preset name")
    ap.add_argument("--replay-size", type=int, default=1_000_000)
    ap.add_argument("--replay-sizes", default="", help="also: these replay sizes at the "
                    "largest --worlds (how RSS and speed grow with the replay)")
    ap.add_argument("--seconds", type=float, default=10.0, help="timed seconds per row")
    ap.add_argument("--json", action="store_true", help="one JSON object per row")
    ap.add_argument("--no-sb3", action="store_true", help="skip the SB3 / torch rows")
    ap.add_argument("--two-cores", action="store_true", help="also: the largest --worlds as "
                    "two processes of half the worlds at once (what splitting the loop over "
                    "both cores could reach at most)")
    ap.add_argument("--sim-processes", default="1", help="comma separated: each row with the "
                    "worlds stepped in this many processes (navrl train --sim-processes); "
                    "more than 1 from 256 worlds on, or the navigator's groups at any size")
    ap.add_argument("--one", nargs=5, metavar=("LEARNER", "B", "REPLAY", "SECONDS", "PROCS"),
                    help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.one:
        learner, b, replay, seconds, procs = args.one
        print(json.dumps(measure_one(learner, int(b), int(replay), float(seconds), int(procs))))
        return
    rows = []
    worlds = [int(w) for w in args.worlds.split(",")]
    for learner in args.learner.split(","):
        for b in worlds:
            for procs in (int(p) for p in args.sim_processes.split(",")):
                if procs > 1 and b < 256 and learner != "navigator":
                    continue
                rows.append(run_child(learner, b, args.replay_size, args.seconds, procs))
                if args.json:
                    print(json.dumps(rows[-1]), flush=True)
        if args.two_cores:
            rows.append(run_pair(learner, worlds[-1], args.replay_size, args.seconds))
            if args.json:
                print(json.dumps(rows[-1]), flush=True)
        for size in (int(s) for s in args.replay_sizes.split(",") if s):
            rows.append(run_child(learner, worlds[-1], size, args.seconds))
            if args.json:
                print(json.dumps(rows[-1]), flush=True)
    if not args.json:  # the navrl rows first: an external learner's failure cannot lose them
        print(_table(rows), flush=True)
    extra = [] if args.no_sb3 else _sb3_rows(args.seconds)
    if isinstance(extra, str):
        note, extra = extra, []
    else:
        note = ""
    ratios = _against_sb3(rows, extra)
    if args.json:
        for r in extra + ratios:
            print(json.dumps(r))
        if note:
            print(json.dumps({"note": note}))
        return
    for r in extra:
        print(f"{r['learner']} (B = {r['worlds']}): {r['env_steps_per_s']:,.0f} env-steps/s")
    for r in ratios:
        print(f"navrl {r['navrl']} at B = {r['worlds']:,}: {r['ratio']:.1f}x SB3 DQN's best "
              f"({r['sb3_env_steps_per_s']:,.0f} env-steps/s with {r['sb3_envs']:,} envs)")
    if note:
        print(f"note: {note}")


def _against_sb3(rows: list[dict], extra: list[dict]) -> list[dict]:
    """Each navrl row's env-steps/s over SB3 DQN's best in the same run (none without SB3)."""
    sb3 = [r for r in extra if r["learner"] == "sb3-dqn"]
    if not sb3:
        return []
    best = max(sb3, key=lambda r: r["env_steps_per_s"])
    return [{"navrl": r["learner"], "worlds": r["worlds"],
             "ratio": round(r["env_steps_per_s"] / best["env_steps_per_s"], 2),
             "sb3_env_steps_per_s": best["env_steps_per_s"], "sb3_envs": best["worlds"]}
            for r in rows]


if __name__ == "__main__":
    main()
