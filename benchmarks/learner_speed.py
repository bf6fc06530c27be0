"""Learner speed: navrl's NumPy network and updates per second, beside PyTorch CPU when installed.

Measures (N = rows per call):
  online_update   the paper profile: PaperLearner.observe on one transition (forward of s and
                  s', Eq. 4 target, single-action SGD fast path)
  batch64_update  DQNLearner.update on a 64-transition minibatch (online + target forward,
                  backward, SGD step)
  forward_1       batch-1 forward + argmax (acting in one world)
  forward_1024    batch-1024 forward
  train_step      (hook, filled in by the trainer's owner: see measure_train_step)

Timing: time.perf_counter; a warm-up / calibration run, then 5 timed repeats of ~0.3 s each;
the median is reported. Weights are restored between repeats (random transitions would slowly
drive a bootstrapped network anywhere). torch runs the same network (Linear-Tanh-Linear, same
weights), the same loss on the taken action and torch.optim.SGD.

    python benchmarks/learner_speed.py                # table
    python benchmarks/learner_speed.py --json         # one JSON object per line
    python benchmarks/learner_speed.py --hidden 32 --dtype float32 --torch-threads 1
"""

from __future__ import annotations

import argparse
import json
import os
import time
from collections.abc import Callable

import numpy as np

from navrl.agent import mlp
from navrl.agent.qlearning import DQNLearner, PaperLearner
from navrl.world.schema import Agent

from speed_common import WORLD, seconds_of, spread, torch_mlp

N_INPUTS = 16
N_ACTIONS = 6
REPEATS = 5
REPEAT_SECONDS = 0.3
POOL = 1024  # distinct random transitions cycled through


def _time(call: Callable[[int], None], reset: Callable[[], None], items_per_call: int = 1
          ) -> float:
    """Median calls per second: ``call(i)`` for i = 0.. n-1, n calibrated to ~REPEAT_SECONDS."""
    reset()
    n, elapsed = 16, 0.0
    while elapsed < 0.05:  # warm-up and calibration
        n *= 2
        elapsed = seconds_of(call, n)
    n = max(1, int(n * REPEAT_SECONDS / elapsed))
    rates = []
    for _ in range(REPEATS):
        reset()
        rates.append(n * items_per_call / seconds_of(call, n))
    return spread(rates)["median"]


def _data(seed: int, dtype: str):
    rng = np.random.default_rng(seed)
    return {"obs": rng.random((POOL, N_INPUTS)).astype(dtype),
            "next_obs": rng.random((POOL, N_INPUTS)).astype(dtype),
            "actions": rng.integers(0, N_ACTIONS, POOL),
            "rewards": rng.normal(0.0, 0.1, POOL),
            "terminated": rng.random(POOL) < 0.1,
            "big": rng.random((1024, N_INPUTS)).astype(dtype)}


# --------------------------------------------------------------------------- numpy
def measure_numpy(hidden: int, dtype: str, data: dict) -> dict[str, float]:
    cfg = Agent(hidden=hidden, dtype=dtype, activation="tanh", optimizer="sgd",
                double_q=False, hybrid=False)
    paper = PaperLearner(cfg, N_INPUTS, np.random.default_rng(0))
    start = mlp.copy_params(paper.params)

    def reset_paper():
        for k, v in start.items():
            paper.params[k][...] = v

    o, no, a, r, d = (data[k] for k in ("obs", "next_obs", "actions", "rewards", "terminated"))

    def online(i):
        j = i % (POOL - 1)
        paper.observe(o[j:j + 1], a[j:j + 1], r[j:j + 1], no[j:j + 1], d[j:j + 1])

    dqn = DQNLearner(cfg, N_INPUTS, np.random.default_rng(0))
    dqn_start = mlp.copy_params(dqn.params)

    def reset_dqn():
        for k, v in dqn_start.items():
            dqn.params[k][...] = v
            dqn.target[k][...] = v

    def batch64(i):
        j = (i * 64) % (POOL - 64)
        s = slice(j, j + 64)
        dqn.update(o[s], a[s], r[s], no[s], d[s])

    params = paper.params
    x1, big = o[:1], data["big"]

    def forward_1(i):
        int(mlp.forward(params, x1, "tanh")[0].argmax())

    def forward_1024(i):
        mlp.forward(params, big, "tanh")

    return {"online_update": _time(online, reset_paper),
            "batch64_update": _time(batch64, reset_dqn),
            "forward_1": _time(forward_1, reset_paper),
            "forward_1024": _time(forward_1024, reset_paper)}


# --------------------------------------------------------------------------- torch
def _torch_net(torch, params: dict, dtype: str):
    """The numpy network of ``params`` in torch, the same weights."""
    (D, H), A = params["W1"].shape, params["W2"].shape[1]
    return torch_mlp(torch, D, H, A, params, dtype)


def _torch_online_step(torch, net, opt, cfg: Agent, s, a: int, r: float, s2, done: bool):
    """The paper's update in torch: Eq. 4 target, squared loss on the taken action, SGD."""
    with torch.no_grad():
        q_next = net(torch.from_numpy(s2)).max()
    q_sa = net(torch.from_numpy(s))[0, a]
    q_det = q_sa.detach()
    y = q_det + cfg.alpha * (r + cfg.gamma * (0.0 if done else q_next) - q_det)
    loss = 0.5 * (q_sa - y) ** 2
    opt.zero_grad()
    loss.backward()
    opt.step()


def measure_torch(torch, hidden: int, dtype: str, data: dict) -> tuple[dict[str, float], float]:
    """Rates per measure, and max |numpy - torch| after 20 identical online updates."""
    cfg = Agent(hidden=hidden, dtype=dtype, activation="tanh", double_q=False, hybrid=False)
    start = PaperLearner(cfg, N_INPUTS, np.random.default_rng(0)).params
    o, no, a, r, d = (data[k] for k in ("obs", "next_obs", "actions", "rewards", "terminated"))

    # agreement check first: same weights, same 20 transitions
    ref = PaperLearner(cfg, N_INPUTS, np.random.default_rng(0))
    net = _torch_net(torch, start, dtype)
    opt = torch.optim.SGD(net.parameters(), lr=cfg.lr)
    for j in range(20):
        ref.observe(o[j:j + 1], a[j:j + 1], r[j:j + 1], no[j:j + 1], d[j:j + 1])
        _torch_online_step(torch, net, opt, cfg, o[j:j + 1], int(a[j]), float(r[j]),
                           no[j:j + 1], bool(d[j]))
    diff = max(float(np.max(np.abs(net[0].weight.detach().numpy().T - ref.params["W1"]))),
               float(np.max(np.abs(net[2].weight.detach().numpy().T - ref.params["W2"]))))

    net = _torch_net(torch, start, dtype)
    target = _torch_net(torch, start, dtype)
    opt = torch.optim.SGD(net.parameters(), lr=cfg.lr)
    initial = {k: v.detach().clone() for k, v in net.state_dict().items()}

    def reset():
        net.load_state_dict(initial)

    def online(i):
        j = i % (POOL - 1)
        _torch_online_step(torch, net, opt, cfg, o[j:j + 1], int(a[j]), float(r[j]),
                           no[j:j + 1], bool(d[j]))

    def batch64(i):
        j = (i * 64) % (POOL - 64)
        s = slice(j, j + 64)
        obs, next_obs = torch.from_numpy(o[s]), torch.from_numpy(no[s])
        act = torch.from_numpy(a[s])
        rew, term = torch.from_numpy(r[s]).to(obs.dtype), torch.from_numpy(d[s])
        with torch.no_grad():
            q_next = target(next_obs).max(dim=1).values
        q_sa = net(obs).gather(1, act[:, None])[:, 0]
        q_det = q_sa.detach()
        y = q_det + cfg.alpha * (rew + cfg.gamma * torch.where(term, 0.0, q_next) - q_det)
        loss = 0.5 * ((q_sa - y) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()

    x1, big = o[:1], data["big"]

    def forward_1(i):
        with torch.no_grad():
            int(net(torch.from_numpy(x1)).argmax())

    def forward_1024(i):
        with torch.no_grad():
            net(torch.from_numpy(big))

    return {"online_update": _time(online, reset),
            "batch64_update": _time(batch64, reset),
            "forward_1": _time(forward_1, reset),
            "forward_1024": _time(forward_1024, reset)}, diff


# --------------------------------------------------------------------------- hook
def measure_train_step(worlds: tuple[int, ...] = (1, 8), episodes: int = 6) -> list[dict]:
    """Whole training steps per second on worlds/a.yaml: act (one batched forward + Boltzmann
    + the hybrid rule), step every world, learn (Eq. 4, paper profile), log. ``per_s`` counts
    environment steps (one per world per loop iteration), so B = 8 is comparable with B = 1."""
    import tempfile
    from pathlib import Path

    from navrl.run.train import Trainer
    from navrl.world import apply_overrides, load_world

    rows = []
    for b in worlds:
        world = apply_overrides(load_world(WORLD),
                                [f"train.episodes={episodes * b}", f"train.worlds={b}",
                                 "train.checkpoint_every=100000"])
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            res = Trainer(world, Path(tmp) / "run").run()
            dt = time.perf_counter() - t0
        rows.append({"measure": "train_step", "impl": "numpy", "hidden": world.agent.hidden,
                     "worlds": b, "per_s": res.env_steps / dt,
                     "env_steps": res.env_steps})
    return rows


# --------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="one JSON object per line")
    ap.add_argument("--hidden", default="32,64", help="hidden sizes, comma separated")
    ap.add_argument("--dtype", default="float64", choices=("float32", "float64"))
    ap.add_argument("--torch-threads", type=int, default=None,
                    help="torch intra-op threads (default: torch's own)")
    ap.add_argument("--no-torch", action="store_true")
    args = ap.parse_args(argv)

    torch = None
    if not args.no_torch:
        try:
            import torch  # noqa: F811
        except ImportError:
            torch = None
    if torch is not None and args.torch_threads:
        torch.set_num_threads(args.torch_threads)

    rows: list[dict] = []
    for hidden in (int(h) for h in args.hidden.split(",")):
        data = _data(1, args.dtype)
        common = {"hidden": hidden, "dtype": args.dtype, "activation": "tanh",
                  "n_inputs": N_INPUTS, "n_actions": N_ACTIONS,
                  "loadavg_1min": round(os.getloadavg()[0], 2)}
        rates = measure_numpy(hidden, args.dtype, data)
        t_rates, diff = (measure_torch(torch, hidden, args.dtype, data) if torch is not None
                         else ({}, None))
        for measure, per_s in rates.items():
            rows.append({"measure": measure, "impl": "numpy", "per_s": per_s, **common})
            if measure in t_rates:
                rows.append({"measure": measure, "impl": "torch", "per_s": t_rates[measure],
                             "torch_version": torch.__version__,
                             "torch_threads": torch.get_num_threads(),
                             "max_abs_diff_vs_numpy_after_20_updates": diff, **common})
    rows.extend(measure_train_step() or [])

    if args.json:
        for row in rows:
            print(json.dumps(row))
        return
    print(f"navrl learner speed: {N_INPUTS} -> hidden (tanh) -> {N_ACTIONS}, {args.dtype}, "
          f"median of {REPEATS} runs, per second (load average {os.getloadavg()[0]:.2f}: "
          "other processes share the CPUs)")
    print(f"{'measure':16} {'hidden':>6} {'numpy':>12} {'torch':>12} {'numpy/torch':>12}")
    by_key = {(r["measure"], r["hidden"], r.get("worlds"), r["impl"]): r["per_s"] for r in rows}
    for (measure, hidden, worlds, impl), per_s in by_key.items():
        if impl != "numpy":
            continue
        t = by_key.get((measure, hidden, worlds, "torch"))
        t_text = f"{t:12,.0f}" if t else f"{'-':>12}"
        ratio = f"{per_s / t:11.1f}x" if t else f"{'-':>12}"
        name = f"{measure} B={worlds}" if worlds else measure
        print(f"{name:16} {hidden:6d} {per_s:12,.0f} {t_text} {ratio}")
    if torch is not None:
        diffs = {r["hidden"]: r["max_abs_diff_vs_numpy_after_20_updates"] for r in rows
                 if r["impl"] == "torch"}
        print(f"torch {torch.__version__}, {torch.get_num_threads()} threads; max |numpy - "
              f"torch| weights after 20 identical online updates: "
              + ", ".join(f"H={h}: {d:.1e}" for h, d in diffs.items()))


if __name__ == "__main__":
    main()
