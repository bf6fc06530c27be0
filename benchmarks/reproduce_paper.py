"""Reproduce the paper's experiment and write docs/results.md from what this run measures.

For every variant (the paper profile, dqn, ablations) and every seed: the 400-episode protocol
on worlds/a.yaml (episodes 1-200 on mission A, 201-400 on mission B, learning carried across),
its wall time and the Fig. 5 trend slopes over 1-400, 1-200 and 201-400; then a greedy
evaluation of the trained network on 500 cases of each mission (the same cases for every
variant, seed and baseline), beside the random, go-to-goal and potential-field baselines.

    python benchmarks/reproduce_paper.py                    # 5 seeds, every variant
    python benchmarks/reproduce_paper.py --seeds 2 --cases 100 --variants paper,dqn  # quicker
    python benchmarks/reproduce_paper.py --jobs 2           # two training runs at a time

Every number in the document it writes is one this script printed; the evaluation cases are
fixed by --eval-seed (default 2026), which no training run uses. With matplotlib (the extra
navrl[plot]) it also draws Fig. 5 of the first variant's seed 0 into docs/img/fig5.png (what
`navrl plot RUN --reward-only` draws) and the document links it; without, the text chart only.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parent.parent
WORLD = ROOT / "worlds" / "a.yaml"

# name -> (preset, extra --set overrides, what it tests); presets live in navrl.world.profiles
VARIANTS: dict[str, tuple[str, list[str], str]] = {
    "paper": ("paper", [], "the paper's method as SPEC.md reads it, one world"),
    "paper-8": ("paper", ["train.worlds=8"], "the same, 8 worlds feeding one network"),
    "paper-8+r6": ("paper", ["train.worlds=8", "reward.r6=-0.6"],
                   "ablation of paper-8: R6 = -0.6 (the lost-sign reading)"),
    "paper-8+step_cost": ("paper", ["train.worlds=8", "reward.step_cost=0.05"],
                          "ablation of paper-8: 0.05 per non-safe step"),
    "paper-8-hybrid": ("paper", ["train.worlds=8", "agent.hybrid=false"],
                       "ablation of paper-8: the network acts everywhere"),
    "dqn-8": ("dqn", ["train.worlds=8"], "replay, target network, double Q, Adam, Huber"),
    "shaped": ("shaped", [], "paper-8 + R6, step cost, progress, V one-hot, 60 deg Safe-State "
                             "turn"),
    "shaped-dqn": ("shaped-dqn", [], "dqn-8 on the shaped world"),
}


def variant_world(name: str, extra: list[str]):
    from navrl.world import load_world
    from navrl.world.profiles import apply_preset

    preset, overrides, _ = VARIANTS[name]
    return apply_preset(load_world(WORLD), preset, overrides + extra)


def train_one(job: tuple[str, list[str], int, str, int]) -> dict:
    """One protocol run in its own process; returns its row (no network kept in memory)."""
    name, seed, out_root, episodes = job
    from navrl.memory import tune_malloc
    from navrl.run.chart import trend
    from navrl.run.train import Trainer, summarize

    tune_malloc()
    half = episodes // 2
    protocol = [f"train.episodes={episodes}", "train.schedule=[{mission: A, from_episode: 1}, "
                f"{{mission: B, from_episode: {half + 1}}}]"]
    world = variant_world(name, protocol + [f"train.seed={seed}"])
    out = Path(out_root) / f"{name}-s{seed}"
    t0 = time.perf_counter()
    res = Trainer(world, out, force=True).run()
    wall = time.perf_counter() - t0
    rows = sorted(res.rows, key=lambda r: r["episode"])
    rewards = [r["total_reward"] for r in rows]
    s = summarize(rows)
    from navrl.engine.reward import TERMS

    terms = {t: sum(r[f"r_{t}"] for r in rows) / len(rows) for t in TERMS}
    return {"variant": name, "seed": seed, "run": str(out), "wall_s": wall, "terms": terms,
            "env_steps": res.env_steps,
            "slope_all": trend(rewards)[0], "slope_a": trend(rewards[:half])[0],
            "slope_b": trend(rewards[half:])[0], "train_success": s["success_rate"],
            "train_collision": s["collision_rate"], "rewards": rewards}


def eval_one(job: tuple[str, int, str | None, str, int, int]) -> dict:
    """Greedy evaluation of one trained network (or one baseline) on one mission's cases."""
    name, seed, weights, mission, cases, eval_seed = job
    from navrl.agent.policies import make_policy
    from navrl.memory import tune_malloc
    from navrl.run.evaluate import evaluate, summarize_eval
    from navrl.world import load_world

    tune_malloc()
    world = variant_world(name, []) if weights else load_world(WORLD)
    policy = make_policy("learned" if weights else name, world, weights)
    res = evaluate(world, policy, cases, seed=eval_seed, worlds=min(cases, 250), mission=mission)
    s = summarize_eval(res)
    return {"variant": name, "seed": seed, "mission": mission, "cases": cases,
            "success": s["success_rate"], "collision": s["collision_rate"],
            "timeout": s["timeout_rate"], "spl": s["spl"],
            "path_over_optimal": s["path_over_optimal"], "waypoints": s["mean_waypoints_reached"],
            "waypoints_total": s["mean_waypoints_total"], "eval_s": res.elapsed_s}


def mean_sd(values: list[float]) -> str:
    vals = [v for v in values if v is not None]
    if not vals:
        return "-"
    if len(vals) == 1:
        return f"{vals[0]:.3f}"
    return f"{statistics.mean(vals):.3f} ± {statistics.stdev(vals):.3f}"


def pct(values: list[float]) -> str:
    vals = [100 * v for v in values if v is not None]
    if len(vals) == 1:
        return f"{vals[0]:.1f}%"
    return f"{statistics.mean(vals):.1f} ± {statistics.stdev(vals):.1f}%"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--episodes", type=int, default=400,
                    help="protocol length; mission B from the second half (a smoke test: 20)")
    ap.add_argument("--cases", type=int, default=500, help="evaluation cases per mission")
    ap.add_argument("--eval-seed", type=int, default=2026)
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--jobs", type=int, default=2, help="processes at a time")
    ap.add_argument("--out", default=str(ROOT / "runs" / "reproduce"))
    ap.add_argument("--doc", default=str(ROOT / "docs" / "results.md"))
    ap.add_argument("--img", default=str(ROOT / "docs" / "img"),
                    help="folder of the figures (with matplotlib)")
    ap.add_argument("--no-doc", action="store_true", help="print only")
    ap.add_argument("--ship", metavar="DIR", help="copy seed 0's weights of paper and shaped "
                    "to DIR/a-paper.npz and DIR/a-shaped.npz")
    args = ap.parse_args()
    names = [v for v in args.variants.split(",") if v]
    for v in names:
        if v not in VARIANTS:
            sys.exit(f"unknown variant {v!r}; known: {', '.join(VARIANTS)}")

    t_start = time.perf_counter()
    jobs = [(v, s, args.out, args.episodes) for v in names for s in range(args.seeds)]
    with ProcessPoolExecutor(args.jobs) as pool:
        runs = list(pool.map(train_one, jobs))
    for r in runs:
        print(json.dumps({k: v for k, v in r.items() if k != "rewards"}), flush=True)

    ejobs = [(r["variant"], r["seed"], str(Path(r["run"]) / "weights.npz"), m, args.cases,
              args.eval_seed) for r in runs for m in ("A", "B")]
    ejobs += [(b, 0, None, m, args.cases, args.eval_seed)
              for b in ("random", "goal", "potential-field") for m in ("A", "B")]
    with ProcessPoolExecutor(args.jobs) as pool:
        evals = list(pool.map(eval_one, ejobs))
    for e in evals:
        print(json.dumps(e), flush=True)
    total = time.perf_counter() - t_start

    shipped = {}
    if args.ship:
        import shutil

        Path(args.ship).mkdir(parents=True, exist_ok=True)
        for v in ("paper", "shaped"):
            src = next((r for r in runs if r["variant"] == v and r["seed"] == 0), None)
            if src is not None:
                dst = Path(args.ship) / f"a-{v}.npz"
                shutil.copyfile(Path(src["run"]) / "weights.npz", dst)
                shipped[v] = dst
                print(f"shipped {dst}", flush=True)
    figure = None if args.no_doc else fig5(args, names, runs)
    doc = render(args, names, runs, evals, total, shipped, figure)
    print(doc)
    if not args.no_doc:
        from navrl.atomic import atomic_write_text

        atomic_write_text(args.doc, doc)
        print(f"wrote {args.doc}")


def first_run(names, runs) -> dict:
    """The run Fig. 5 shows: the first variant's seed 0."""
    return next((r for r in runs if r["variant"] == names[0] and r["seed"] == 0), runs[0])


def fig5(args, names, runs) -> Path | None:
    """docs/img/fig5.png from the first run's folder, or None without matplotlib."""
    from navrl.errors import NavrlError
    from navrl.run import plot

    try:
        plot.matplotlib_figure()
    except NavrlError as exc:
        print(f"no figure: {exc}", flush=True)
        return None
    path = Path(args.img) / "fig5.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    plot.save([plot.read_run(first_run(names, runs)["run"])], path, reward_only=True)
    print(f"wrote {path}", flush=True)
    return path


def render(args, names, runs, evals, total, shipped=None, figure: Path | None = None) -> str:
    from navrl.engine.reward import TERMS
    from navrl.run.chart import reward_chart

    cmd = "python benchmarks/reproduce_paper.py " + " ".join(sys.argv[1:])
    load = os.getloadavg()
    lines = [
        "# Results: the paper's experiment, reproduced and extended",
        "",
        f"Written by `{cmd.strip()}` in {total / 60:.1f} min on {platform.machine()} "
        f"({os.cpu_count()} cores, Python {platform.python_version()}, load average "
        f"{load[0]:.1f} at the end). Every number below is what that run printed; rerun the "
        "command to regenerate this file.",
        "",
        f"Protocol: worlds/a.yaml, {args.episodes} episodes (1-{args.episodes // 2} mission A, "
        f"optimal tour 204 m; {args.episodes // 2 + 1}-{args.episodes} mission B, 166 m), 7 "
        f"dynamic obstacles placed anew each episode; {args.seeds} training "
        f"seeds per variant. Evaluation: the greedy policy (the Safe-State rule plus the "
        f"network's argmax) on {args.cases} cases of each mission, cases seeded by "
        f"(--eval-seed {args.eval_seed}, case index), the same cases for every row.",
        "",
        "## Fig. 5: total reward per training episode (paper profile, seed 0)",
        "",
        "```",
    ]
    first = first_run(names, runs)
    lines += [reward_chart(first["rewards"], title=f"total reward ({first['variant']})"), "```",
              ""]
    if figure is not None:
        rel = os.path.relpath(figure, Path(args.doc).resolve().parent)
        lines += [f"![Fig. 5: total reward per episode of {first['variant']} seed 0, with its "
                  f"least-squares trend line]({Path(rel).as_posix()})", ""]
    lines += ["## Trend slopes (total reward per episode), mean ± sd over seeds", "",
              f"| variant | what it tests | 1-{args.episodes} | 1-{args.episodes // 2} (A) | "
              f"{args.episodes // 2 + 1}-{args.episodes} (B) | wall time per run [s] | "
              "env steps per run |",
              "|---|---|---|---|---|---|---|"]
    for v in names:
        rs = [r for r in runs if r["variant"] == v]
        lines.append(f"| {v} | {VARIANTS[v][2]} | {mean_sd([r['slope_all'] for r in rs])} | "
                     f"{mean_sd([r['slope_a'] for r in rs])} | "
                     f"{mean_sd([r['slope_b'] for r in rs])} | "
                     f"{mean_sd([r['wall_s'] for r in rs])} | "
                     f"{statistics.mean([r['env_steps'] for r in rs]):,.0f} |")
    lines += ["", "## Greedy evaluation, mean ± sd over training seeds", "",
              "| policy | mission | success | collision | timeout | SPL | path / optimal "
              "(successes) | waypoints | wall time per run [s] |",
              "|---|---|---|---|---|---|---|---|---|"]
    order = names + ["random", "goal", "potential-field"]
    for v in order:
        for m in ("A", "B"):
            es = [e for e in evals if e["variant"] == v and e["mission"] == m]
            if not es:
                continue
            wall = [r["wall_s"] for r in runs if r["variant"] == v]
            lines.append(
                f"| {v} | {m} | {pct([e['success'] for e in es])} | "
                f"{pct([e['collision'] for e in es])} | {pct([e['timeout'] for e in es])} | "
                f"{mean_sd([e['spl'] for e in es])} | "
                f"{mean_sd([e['path_over_optimal'] for e in es])} | "
                f"{mean_sd([e['waypoints'] for e in es])} / {es[0]['waypoints_total']:.0f} | "
                f"{mean_sd(wall) if wall else '-'} |")
    lines += ["", "## Where the training reward goes: mean per episode, by term, mean over seeds",
              "", "| variant | total | " + " | ".join(TERMS) + " |",
              "|---|---:|" + "---:|" * len(TERMS)]
    for v in names:
        rs = [r for r in runs if r["variant"] == v]
        tot = statistics.mean(statistics.mean(r["rewards"]) for r in rs)
        lines.append(f"| {v} | {tot:.2f} | " + " | ".join(
            f"{statistics.mean(r['terms'][t] for r in rs):.2f}" for t in TERMS) + " |")
    lines += ["", reading(names, runs, evals, args, shipped or {}), ""]
    return "\n".join(lines)


def reading(names, runs, evals, args, shipped) -> str:
    """The findings, with every number taken from this run's rows."""
    def ev(v, m, key):
        vals = [e[key] for e in evals if e["variant"] == v and e["mission"] == m]
        return statistics.mean(vals) if vals else float("nan")

    def wall(v):
        return statistics.mean(r["wall_s"] for r in runs if r["variant"] == v)

    learned = [v for v in names]
    best = max(learned, key=lambda v: ev(v, "A", "success"))
    out = ["## Reading the results", ""]
    if "paper" in names:
        rs = [r for r in runs if r["variant"] == "paper"]
        t = {k: statistics.mean(r["terms"][k] for r in rs) for k in rs[0]["terms"]}
        slope = statistics.mean(r["slope_all"] for r in rs)
        rises = "rises" if slope > 0 else "does not rise"
        out.append(
            f"- **Fig. 5{' reproduces, and it is not navigation' if slope > 0 else ''}.** The "
            f"paper profile's total reward {rises} over the {args.episodes} episodes (slope "
            f"{slope:+.3f} per episode, mean of {len(rs)} seeds; the paper's trend line rises), "
            "while its "
            f"greedy policy succeeds on {100 * ev('paper', 'A', 'success'):.1f} % of mission A. "
            f"The rise is paid by the evading ({t['evade']:.1f} per episode) and DS -> CS "
            f"({t['ds_to_cs']:.1f}) terms, against {t['winning']:.2f} for reaching waypoints: "
            "Table 1 as printed rewards dodging around obstacles, not reaching the goal "
            "(SPEC.md's farming risk, measured).")
    out.append(
        f"- **Targets.** Mission A, greedy: the best learned variant here is `{best}` with "
        f"{100 * ev(best, 'A', 'success'):.1f} % success and {100 * ev(best, 'A', 'collision'):.1f}"
        f" % collisions (mean over seeds), "
        f"{'meeting' if ev(best, 'A', 'success') >= 0.95 and ev(best, 'A', 'collision') <= 0.03 else 'short of'}"
        " the >= 95 % / <= 3 % target; the "
        f"potential-field baseline on the same sensors and actions reaches "
        f"{100 * ev('potential-field', 'A', 'success'):.1f} % / "
        f"{100 * ev('potential-field', 'A', 'collision'):.1f} %, so the world allows it. What holds "
        "the learners back: Table 1's farming (above), the Safe-State rule's instant turn (the "
        "`shaped` rows limit it to 60 deg; docs/paper.md has the measurement), and the "
        "variance between training seeds (the ± columns).")
    if "paper" in names:
        fast = min((v for v in names if v != "paper"), key=wall, default=None)
        out.append(
            f"- **Time.** The {args.episodes}-episode protocol with one world (the paper profile) "
            f"took {wall('paper'):.0f} s per run here "
            f"({'over' if wall('paper') > 60 else 'within'} the 60 s target); with 8 worlds feeding one "
            f"network" + (f" (`{fast}`) {wall(fast):.0f} s" if fast else "") + ". Runs went "
            f"{args.jobs} at a time on the 2 cores.")
    for v, path in shipped.items():
        shown = path.resolve().relative_to(ROOT) if path.resolve().is_relative_to(ROOT) else path
        out.append(f"- **Shipped weights** `{shown}` are `{v}` seed 0: on these "
                   f"cases mission A " + ", ".join(
                       f"{100 * e['success']:.1f} % success, {100 * e['collision']:.1f} % "
                       f"collisions" for e in evals if e["variant"] == v and e["seed"] == 0
                       and e["mission"] == "A") + ".")
    return "\n".join(out)


if __name__ == "__main__":
    main()
