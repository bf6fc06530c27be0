"""The navigator study: docs/results.md's navigator part, regenerated.

1. ``navrl sweep sweeps/navigator.yaml`` (resumable): the navigator profile trained with 3
   seeds on worlds/a.yaml, each judged with its best.npz on 1,000 cases of missions A and B
   (case seed 6000, never used while tuning) beside the potential field, plain and behind
   the navigator's shield.
2. The same weights on every world of worlds/heldout/ (never trained or tuned on), 200 cases
   each of case seed 6000, beside the same baselines (cached in OUT/heldout.json).
3. The learning curves: greedy success on the validation cases (seed 101) against env steps,
   from each trial's validation.csv (a picture in docs/img/ when matplotlib is there).
4. With ``--ablations``, ``sweeps/navigator-ablations.yaml`` too: each ingredient removed once.

    python studies/navigator_study.py --jobs 2                # runs, then writes the doc
    python studies/navigator_study.py --ship worlds/weights   # also ships seed 0's best.npz

The per-leg rates divide by the legs attempted: waypoints reached plus the leg a tour ended on
(a tour of 16 legs fails on one leg at most).
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "docs" / "results.md"
BEGIN, END = "<!-- navigator: written by studies/navigator_study.py -->", "<!-- /navigator -->"
# The ablations' own part: kept as it stands when a run of the study does not run them.
ABL_BEGIN, ABL_END = "<!-- navigator ablations -->", "<!-- /navigator ablations -->"
ABL_HEAD = "### Ablations: each ingredient removed once (sweeps/navigator-ablations.yaml)"
HELDOUT_CASES, CASE_SEED, A_CASES = 200, 6000, 1000
VALIDATION_CASES, VALIDATION_SEED = 100, 100  # the ablations' look at worlds/validation/
BASELINES = ("potential-field", "potential-field+shield", "potential-field+guide")
# The shipped weights of the other learned profiles, judged beside the navigator.
SHIPPED = (("shaped", ROOT / "worlds" / "weights" / "a-shaped.npz"),
           ("paper", ROOT / "worlds" / "weights" / "a-paper.npz"))


# How the recipe was found: the research runs of the branch exp-nav (its commands and every
# number in `git show exp-nav:experiments/LOG.md`), tuned on validation seeds 100-101 only.
TRIED = """### How the recipe was found, and what did not help

Each step was measured on validation cases (seeds 100 and 101, never the report seeds, except
e8). Steps e1-e5 ran the branch `exp-nav`'s `experiments/nav_train.py`; its log (`git show
exp-nav:experiments/LOG.md`) has the command and the numbers of every run. Steps e6, e7 and e9
are evaluation-time looks at trained weights with `studies/navigator_variants.py` (e6/e7:
`--weights worlds/weights/navigator.npz --vary guide=false,true --cases 60`, on a.yaml
mission B and worlds/heldout/walls20, wide30x12 and big30, the unguided weights of e5 shipped
then; e9: `--vary margin=0.15,0.2,0.25 --mission A --mission B` on e8's seed 0 best.npz;
e13: `--vary predict=true --vary margin=0.25,0.15,0.1 --mission A --mission B --cases 300`,
and with `--world worlds/validation/rooms20.yaml --world worlds/validation/doors18.yaml
--cases 200`, on e12's seed 0 best.npz, `git show 30ec1e4:worlds/weights/navigator.npz`).
Each step is one training run: a direction, not a result over seeds like the tables above. Mission A/B
success on 200 validation cases of seed 100 unless noted; the potential field there: A 95.5 %,
B 81.5 %.

| step | what changed | A | B |
|---|---|---|---|
| e1 | DQN on 384 worlds (own missions, random tours in the room, generated rooms), every ray, its change, rear rays, the previous action, a one-step shield; 3.3 M env steps | 85.4 % (48 cases) | 87.5 % (48 cases) |
| e2 | + the potential field as a teacher for the first 40 % (DQfD margin loss) and its action as an input | 77.1 % (48 cases) | 79.2 % (48 cases) |
| e3 | 4 updates per env step, a discomfort penalty below 0.8 m, a graded shield (prefer 0.15 m more) | 90.5 % | - |
| e4 | e3 + the teacher at 0.5 falling to 0 over 80 % (margin 0.5) | 96.0 % | 94.0 % |
| e5 | e4 + a depth-2 shield in training (keep an escape); 1.8 M env steps | 98.5 % | 95.0 % |
| e6 | e5's shipped weights (seed 0) evaluated with the guide's sub-goals, no retraining (60 cases of seed 100; B without the guide: 96.7 %) | - | 96.7 % |
| e7 | e6 with the potential-field hint pointed at the sub-goal too (the hint toward the waypoint behind a wall had the robot circling) | - | 95.0 % |
| e8 | the guide in training too, a budget of 1 M env steps (validation every 100 k): `sweeps/navigator.yaml` with seeds 0 and 1 (the third was stopped), on the report cases of seed 6000 | 97.0 %, 96.1 % (collisions 3.0 %, 3.9 %) | 96.9 %, 97.2 % (3.1 %, 2.3 %) |
| e9 | e8's seed 0 evaluated with a shield margin of 0.2 / 0.25 m instead of 0.15 (200 cases of seed 100) | 97.5 % → 99.0 % / 99.0 % | 98.0 % → 98.0 % / 98.5 % |
| e10 | e8 with the 0.25 m margin in training too (shipped before e12) | 97.5 % | 97.5 % |
| e11 | e10's shipped seed 0 evaluated with the static map in the shield (`static_margin` 0.05 m) and the potential-field hint over moving obstacles only (`hint_dynamic`); on the validation worlds (100 cases of seed 100 each): doors18 40 % → 94 %, stubs14 0 % → 91 %, rooms20 0 % → 70 % (27 % collisions) | 97.0 % | 96.5 % |
| e12 | e11's two settings in training too, and 30 % of the generated rooms with doorways (shipped before e14) | 97.5 % (1,000 cases of seed 6000 in that study, `python benchmarks/navigator_study.py` at commit 30ec1e4; 3 seeds 96.7 %, collisions 3.3 %; held-out means maze16 53.3 %, offices24 86.8 %) | 98.7 % (3 seeds 97.9 %) |
| e13 | e12's shipped seed 0 evaluated with the shield moving each moving obstacle's hits by their last step's motion (`predict`), margin 0.25 / 0.15 / 0.1 m (300 cases of seed 100; B without predict not measured); on the validation worlds (200 cases of seed 100): rooms20 84.5 % → 76.5 % / 89.5 % / 86.5 %, doors18 97.0 % → - / 98.5 % / 97.5 % | 97.3 % → 98.3 % / 98.7 % / 99.7 % | - → - / 98.3 % / 99.0 % |
| e14 | e13's predict with the 0.1 m margin in training too (shipped before e16) | 3 seeds 97.9 ± 0.3 %, collisions 2.1 ± 0.3 %, worst seed 2.4 % (1,000 cases of seed 6000, `python benchmarks/navigator_study.py` at commit cc2e328) | 3 seeds 98.3 ± 0.6 %, collisions 1.7 ± 0.6 %, worst 2.4 % |
| e15 | e14's three seeds (seed 0 the shipped weights, seeds 1 and 2 retrained with `navrl train a --profile navigator --seed S`) evaluated with `escape_prefer` 0.3 / 0.5 m (`--vary escape_prefer=0,0.3,0.5 --mission A --mission B --cases 1000`, seed 0 with 0.15 / 0.3: 1.3 % / 0.9 % and 1.0 % / 0.8 %); on the validation worlds (100 cases of seed 100, seeds 0 and 2), 0.3 m: doors18 95 / 97 % → 94 / 99 %, stubs14 98 / 93 % → 96 / 91 %, rooms20 86 / 67 % → 90 / 73 %. An escape_prefer counting the moving obstacles only (the map left out) gave seed 2 1.2 % / 1.6 %: left out | collisions on 1,000 cases of seed 100, seeds 0 / 1 / 2: 1.4 / 1.8 / 2.0 % → 0.9 / 1.1 / 1.0 % (0.5 m: - / 1.2 / 1.3 %) | 0.9 / 1.6 / 1.7 % → 0.8 / 0.8 / 0.8 % (0.5 m: - / 1.2 / 0.4 %) |
| e16 | e15's 0.3 m in training too = the profile | the tables above | |

Steps e8 and e14 were sweeps, so their numbers are of the report cases: they showed the
collisions still above 2 %, and the margin of e9 and the escape room of e15 were then chosen
on validation cases only. Steps e6 and e7
were looked at on three held-out worlds (case seed 100): walls20 0 % → 20 %
(e6) → 98.3 % (e7), wide30x12 41.7 % → 91.7 % (e7), big30 13.3 % → 100 % (e7). Those three
worlds are therefore not strictly held out for the guide; offices24 and maze16 were written
before any guided policy ran on them. The budget: with 1.8 M env steps each seed's best validation came at 0.8 M (seeds 0
and 1) or 1.6 M (seed 2), within one validation case of its 0.8 M value; an unguided 0.9 M run
(seed 0, `--steps 900000 --set agent.explore_decay_steps=540000 --set
train.validate_every=100000`) trained in 397 s and validated 95.8 % (A) / 100 % (B) at its end.

The validation worlds (`worlds/validation/`: doors18, stubs14, rooms20; 1.4-2.0 m doorways
and gaps) were written for step e11, after maze16 and offices24 had shown that e10 fails in
narrow passages (e10's held-out means: maze16 10.5 %, offices24 3.7 %; maze16's failures were
also counted then on validation seed 100: 76 of 100 cases time out, 4 of 13 collisions are at
a wall's end). Those two worlds therefore pointed the way to e11-e12, though no setting was
chosen on them.
On them e10 timed out in front of nearly every gap: a trace of stubs14 shows the robot
turning R60 six times in a row, a full circle, 1.3 m from a 1.6 m gap, as the potential
field's hint said, the field repelled by both sides of the gap; the 0.25 m margin alone
(`static_margin` 0.05 or 0.1 with the old hint) changed nothing there (stubs14 0 %, doors18
50 %).

Tried and left out: a shield memory of the last 4 observations' hits (no gain within noise:
A 97.5 %, B 94.5 %); evaluating without the Safe-State rule (A 97.5 %, B 93.5 %: better on
A, worse on B); no buffer (prefer 0) or a depth-1 shield at evaluation (A 94.5 %, B 91.5-94.5 %).
With the shield off at evaluation the same weights collide on about 69 % of tours: the shield
is what keeps them safe, the network is what gets them there. Up to e10 the remaining
collisions on A were mostly side approaches where no action keeps the shield's clearance (the
obstacle closes in faster than the robot can turn away; e13's prediction refuses it a step
earlier) and wall stubs seen end-on (a zero-thickness segment seen edge-on drops out of every
ray; e11's static map sees it); without the guide, the held-out failures were timeouts
where a waypoint lies behind a wall, a trap for every reactive policy here (ablation
no-guide).

Where e14's last collisions came from, in its two cells above 2 % (seed 2 on A, seed 1 on
B), on validation cases: `python studies/collision_causes.py --weights
runs/navigator/trials/navigator-s2-3c8691a0/best.npz --seed 100 --cases 400 --mission A
--trace 10`, and seed 1's (`navigator-s1-b803d67a`) with `--mission B`. They collided 8 and 6
times. Before every one of the 14 colliding steps the shield allowed a single action: the robot
was already cornered. A moving obstacle was the nearest surface in 9 (a wall in 3, a static
obstacle in 2). The traces show two ways in. One is a wanderer coming head-on while the
network alternates L60 and R60: the heading stays, and the gap closes from 1.6 m to 0.36 m in
9 steps. The other is a wanderer following the robot as it backs away, the mask allowing only
B for five steps or more, until only GOAL or one turn is left. No action stops the robot (each
moves 0.2 m), so the shield can refuse but never wait. Step e15 keeps it out of such corners
earlier: of the actions that keep an escape, only those whose escape has 0.3 m to spare, while
some action has one.

What e16 cost against e14 (the same study at commit cc2e328, 3 seeds each): SPL on a.yaml fell
from 0.861-0.886 to 0.850-0.870 (wider berths), and on the held-out worlds offices24's mean
success fell from 93.0 % to 81.8 %, from timeouts in its narrow passages (12.5 %, 5.5 % and
21.0 % of the tours by seed), while collisions fell on seven of the ten worlds (crowd14 6.2 %
→ 4.2 %, fast12 7.2 % → 4.3 %, maze16 13.7 % → 9.0 %) and rose by at most 0.5 points on the
other three. offices24 is held out, so nothing was tuned against that; the validation world
stubs14 showed the same direction, more weakly (e15).
"""


def sweep(name: str, out: Path, jobs: int, extra: list[str] | None = None) -> None:
    cmd = [sys.executable, "-m", "navrl.cli", "sweep", str(ROOT / "sweeps" / f"{name}.yaml"),
           "--out", str(out), "--jobs", str(jobs), "-q", *(extra or [])]
    proc = subprocess.run(cmd)
    if proc.returncode not in (0,):
        raise SystemExit(f"{' '.join(cmd)} exited {proc.returncode}")


def rows_of(out: Path) -> list[dict]:
    with open(out / "sweep.csv", newline="") as f:
        return list(csv.DictReader(f))


def trial_folders(out: Path, variant: str) -> dict[int, Path]:
    """seed -> the trial folder of ``variant``."""
    found = {}
    for trial in sorted((out / "trials").iterdir()):
        meta = json.loads((trial / "trial.json").read_text())
        if meta.get("variant") == variant and meta.get("policy") == "learned":
            found[int(meta["seed"])] = trial
    return found


def per_leg(row: dict) -> tuple[float, float]:
    """(collisions, timeouts) per leg attempted, from a sweep.csv row."""
    n = int(row["cases"])
    wp = float(row["mean_waypoints_reached"]) * n
    failed = int(row["collision_count"]) + int(row["timeout_count"])
    legs = wp + failed
    return int(row["collision_count"]) / legs, int(row["timeout_count"]) / legs


def _world_case(path: str, label: str, weights: str | None, cases: int = HELDOUT_CASES,
                seed: int = CASE_SEED) -> list[float]:
    """[success, collision, timeout] of one policy (``label``, or the learned one of
    ``weights``) on ``cases`` cases of seed ``seed`` of one world."""
    from navrl.agent.policies import make_policy
    from navrl.agent.settings import apply_weights_settings
    from navrl.agent.weights import load_weights
    from navrl.run.evaluate import evaluate, summarize_eval
    from navrl.world import load_world

    world = load_world(path)
    if weights is not None:
        world = apply_weights_settings(world, load_weights(weights)[1], weights)
    policy = make_policy("learned" if weights else label, world, weights)
    s = summarize_eval(evaluate(world, policy, cases, seed, worlds=cases))
    return [s["success_rate"], s["collision_rate"], s["timeout_rate"]]


def _run_cached(cache: dict, cache_path: Path, todo: list, jobs: int) -> dict:
    """Evaluate ``todo`` (outer key, inner key, world path, label, weights, cases, seed),
    ``jobs`` at a time, into ``cache[outer][inner]``, writing ``cache_path`` after each."""
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max(1, jobs)) as pool:
        futures = {pool.submit(_world_case, str(p), label, w, n, seed): (outer, inner)
                   for outer, inner, p, label, w, n, seed in todo}
        for future in futures:
            outer, inner = futures[future]
            cache[outer][inner] = future.result()
            print(f"{outer} {inner}: {cache[outer][inner]}", flush=True)
            cache_path.write_text(json.dumps(cache, indent=1))
    return cache


def heldout(out: Path, trials: dict[int, Path], jobs: int = 1) -> dict:
    """{world: {policy label: [success, collision, timeout]}}, cached in OUT/heldout.json;
    ``jobs`` evaluations at a time."""
    cache_path = out / "heldout.json"
    cache = json.loads(cache_path.read_text()) if cache_path.exists() else {}
    todo = []
    for path in sorted((ROOT / "worlds" / "heldout").glob("*.yaml")):
        got = cache.setdefault(path.stem, {})
        labels = [(f"navigator s{s}", str(folder / "best.npz")) for s, folder in trials.items()]
        labels += [(b, None) for b in BASELINES] + [(n, str(w)) for n, w in SHIPPED]
        todo += [(path.stem, label, path, label, weights, HELDOUT_CASES, CASE_SEED)
                 for label, weights in labels if label not in got]
    return _run_cached(cache, cache_path, todo, jobs)


def shipped_on_a(out: Path) -> dict:
    """{mission: {label: eval summary}} of the shipped shaped and paper weights on the sweep's
    cases of worlds/a.yaml, cached in OUT/shipped.json."""
    from navrl.agent.policies import make_policy
    from navrl.agent.settings import apply_weights_settings
    from navrl.agent.weights import load_weights
    from navrl.run.evaluate import evaluate, summarize_eval
    from navrl.world import load_world

    cache_path = out / "shipped.json"
    cache = json.loads(cache_path.read_text()) if cache_path.exists() else {}
    base = load_world(ROOT / "worlds" / "a.yaml")
    for mission in ("A", "B"):
        got = cache.setdefault(mission, {})
        for label, weights in SHIPPED:
            if label in got:
                continue
            world = apply_weights_settings(base, load_weights(weights)[1], str(weights))
            s = summarize_eval(evaluate(world, make_policy("learned", world, weights),
                                        A_CASES, CASE_SEED, worlds=250,
                                        mission=mission))
            got[label] = {k: s[k] for k in ("success_rate", "collision_rate", "timeout_rate",
                                            "spl", "mean_waypoints_reached",
                                            "success_count", "collision_count",
                                            "timeout_count")}
            print(f"a {mission} {label}: {got[label]['success_rate']}", flush=True)
            cache_path.write_text(json.dumps(cache, indent=1))
    return cache


def curves(trials: dict[int, Path]) -> dict[int, list[tuple[int, float]]]:
    out = {}
    for seed, folder in trials.items():
        by_step: dict[int, list[float]] = {}
        with open(folder / "validation.csv", newline="") as f:
            for r in csv.DictReader(f):
                by_step.setdefault(int(r["env_steps"]), []).append(float(r["success_rate"]))
        out[seed] = [(k, statistics.fmean(v)) for k, v in sorted(by_step.items())]
    return out


def picture(curve: dict, path: Path) -> str | None:
    try:
        import matplotlib
    except ImportError:
        return None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for seed, pts in sorted(curve.items()):
        ax.plot([p[0] / 1e6 for p in pts], [100 * p[1] for p in pts], marker="o",
                label=f"seed {seed}")
    ax.set_xlabel("env steps [M]")
    ax.set_ylabel("greedy success, validation cases [%]")
    ax.set_title("navigator: validation success (missions A and B, seed 101, 48 cases each)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path.relative_to(ROOT / "docs").as_posix()


def pct(x: float) -> str:
    return f"{100 * x:.1f}%"


def mean_sd(values: list[float]) -> str:
    if len(values) < 2:
        return pct(values[0])
    return f"{100 * statistics.fmean(values):.1f} ± {100 * statistics.stdev(values):.1f}%"


def main_table(rows: list[dict], shipped: dict) -> list[str]:
    lines = ["| policy | mission | success | collision | timeout | collisions per leg | "
             "timeouts per leg | SPL |", "|---|---|---|---|---|---|---|---|"]
    for mission in ("A", "B"):
        nav = [r for r in rows if r["variant"] == "navigator" and r["mission"] == mission
               and r["status"] == "ok"]
        for r in sorted(nav, key=lambda r: int(r["seed"])):
            c, t = per_leg(r)
            lines.append(f"| navigator seed {r['seed']} | {mission} | "
                         f"{pct(float(r['success_rate']))} | {pct(float(r['collision_rate']))} | "
                         f"{pct(float(r['timeout_rate']))} | {100 * c:.2f}% | {100 * t:.2f}% | "
                         f"{float(r['spl']):.3f} |")
        if nav:
            worst = min(nav, key=lambda r: float(r["success_rate"]))
            lines.append(
                f"| **navigator, mean ± sd (worst: seed {worst['seed']}, "
                f"{pct(float(worst['success_rate']))})** | {mission} | "
                f"{mean_sd([float(r['success_rate']) for r in nav])} | "
                f"{mean_sd([float(r['collision_rate']) for r in nav])} | "
                f"{mean_sd([float(r['timeout_rate']) for r in nav])} | | | |")
        for b in BASELINES:
            for r in rows:
                if r["variant"] == b and r["mission"] == mission:
                    c, t = per_leg(r)
                    lines.append(f"| {b} | {mission} | {pct(float(r['success_rate']))} | "
                                 f"{pct(float(r['collision_rate']))} | "
                                 f"{pct(float(r['timeout_rate']))} | {100 * c:.2f}% | "
                                 f"{100 * t:.2f}% | {float(r['spl']):.3f} |")
        for label, _ in SHIPPED:
            r = {k: str(v) for k, v in shipped[mission][label].items()} | {"cases": A_CASES}
            c, t = per_leg(r)
            lines.append(f"| {label} (worlds/weights/a-{label}.npz) | {mission} | "
                         f"{pct(float(r['success_rate']))} | {pct(float(r['collision_rate']))} | "
                         f"{pct(float(r['timeout_rate']))} | {100 * c:.2f}% | {100 * t:.2f}% | "
                         f"{float(r['spl']):.3f} |")
    return lines


def targets(rows: list[dict]) -> list[str]:
    """The navigator's targets on worlds/a.yaml against what the sweep measured, with the gaps."""
    lines = []
    for mission in ("A", "B"):
        nav = [r for r in rows if r["variant"] == "navigator" and r["mission"] == mission
               and r["status"] == "ok"]
        pf = next((r for r in rows if r["variant"] == "potential-field"
                   and r["mission"] == mission), None)
        if not nav or pf is None:
            continue
        succ = [float(r["success_rate"]) for r in nav]
        coll = [float(r["collision_rate"]) for r in nav]
        pf_s, pf_c = float(pf["success_rate"]), float(pf["collision_rate"])
        beats = sum(s >= pf_s and c <= pf_c for s, c in zip(succ, coll))
        lines.append(
            f"- Mission {mission}: success {pct(min(succ))}-{pct(max(succ))} over the seeds "
            f"(target >= 97 %: "
            + ("met" if min(succ) >= 0.97 else
               f"not met, the worst seed {100 * (0.97 - min(succ)):.1f} points short")
            + f"), collisions "
            f"{pct(min(coll))}-{pct(max(coll))} (target <= 2 %: "
            f"{'met' if max(coll) <= 0.02 else 'not met'}); mean success "
            f"{pct(statistics.fmean(succ))} (target >= 95 %: "
            f"{'met' if statistics.fmean(succ) >= 0.95 else 'not met'}); at least the "
            f"potential field's success ({pct(pf_s)}) with no more collisions ({pct(pf_c)}) "
            f"on {beats} of {len(nav)} seeds.")
    return lines


def ablation_reading(rows: list[dict]) -> str:
    """Which removals cost more than 5 points of mean success over both missions, which 2-5
    (with their larger failure: collisions or timeouts), and which are within 2 points: with
    300 cases a mission, a rate near 97 % has a 95 % interval of about +-2 points per seed, so
    smaller gaps are noise even over 3 seeds."""
    def mean(variant, key):
        got = [float(r[key]) for r in rows if r["variant"] == variant
               and r["kind"] == "train" and r["status"] == "ok"]
        return statistics.fmean(got) if got else None
    ref = mean("navigator", "success_rate")
    seeds = {r["seed"] for r in rows if r["kind"] == "train" and r["seed"]}
    variants = sorted({r["variant"] for r in rows if r["kind"] == "train"} - {"navigator"})
    found = [(v, mean(v, "success_rate")) for v in variants if mean(v, "success_rate") is not None]
    big = sorted([(v, x) for v, x in found if ref - x > 0.05], key=lambda t: t[1])
    some = sorted([(v, x) for v, x in found if 0.02 < ref - x <= 0.05], key=lambda t: t[1])
    small = [v for v, x in found if ref - x <= 0.02]
    n_seeds = f"{len(seeds)} seed{'s' if len(seeds) > 1 else ''}"
    parts = []
    if big:
        parts.append(", ".join(f"{v} ({pct(x)})" for v, x in big) + " fell more than 5 points")
    if some:
        def why(v):
            c, t = mean(v, "collision_rate"), mean(v, "timeout_rate")
            return f"{pct(c)} collisions" if c >= t else f"{pct(t)} timeouts"
        parts.append(", ".join(f"{v} ({pct(x)}, {why(v)})" for v, x in some)
                     + " fell 2-5 points")
    if small:
        parts.append(", ".join(small) + " stayed within 2 points of it (or above): too "
                     f"close for 300 cases a mission and {n_seeds} to tell apart on a.yaml")
    return ("Mean success over both missions, against the navigator's "
            f"{pct(ref)} ({pct(mean('navigator', 'collision_rate'))} collisions) at this "
            "budget: " + "; ".join(parts) + ".")


def heldout_verdict(results: dict, seeds: list[int]) -> list[str]:
    """Per held-out world: does the navigator (mean over seeds) meet the bar, success at
    least the potential field's and collisions at most max(3 %, the potential field's)?"""
    lines = ["| world | navigator mean success / collision | potential field | bar met |",
             "|---|---|---|---|"]
    for world, got in sorted(results.items()):
        nav = [got[f"navigator s{s}"] for s in seeds if f"navigator s{s}" in got]
        pf = got.get("potential-field")
        if not nav or pf is None:
            continue
        succ = statistics.fmean(x[0] for x in nav)
        coll = statistics.fmean(x[1] for x in nav)
        met = succ >= pf[0] and coll <= max(0.03, pf[1])
        lines.append(f"| {world} | {pct(succ)} / {pct(coll)} | {pct(pf[0])} / {pct(pf[1])} | "
                     f"{'yes' if met else 'no'} |")
    return lines


def heldout_table(results: dict, seeds: list[int]) -> list[str]:
    labels = [f"navigator s{s}" for s in seeds] + list(BASELINES) + [n for n, _ in SHIPPED]
    lines = ["| world | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
    for world, got in sorted(results.items()):
        cells = [f"{pct(got[lab][0])} / {pct(got[lab][1])}" if lab in got else "-"
                 for lab in labels]
        lines.append(f"| {world} | " + " | ".join(cells) + " |")
    return lines


def on_validation_worlds(abl: Path, rows: list[dict], jobs: int, seeds: set[int]) -> dict:
    """{variant (seed S): {world: [success, collision, timeout]}} of each finished ablation
    trial of ``seeds``, its best.npz on worlds/validation/ (the worlds the doorway ingredients
    were tuned on; case seed 100), cached in ABL/validation.json."""
    cache_path = abl / "validation.json"
    cache = json.loads(cache_path.read_text()) if cache_path.exists() else {}
    todo = []
    for r in rows:
        if r["kind"] != "train" or r["mission"] != "A" or r["status"] != "ok" \
                or int(r["seed"]) not in seeds:
            continue
        label = f"{r['variant']} (seed {r['seed']})"
        got = cache.setdefault(label, {})
        for path in sorted((ROOT / "worlds" / "validation").glob("*.yaml")):
            if path.stem not in got:
                folder = f"{r['variant']}-s{r['seed']}-{r['trial'][:8]}"
                todo.append((label, path.stem, path, "learned",
                             str(abl / "trials" / folder / "best.npz"), VALIDATION_CASES,
                             VALIDATION_SEED))
    return _run_cached(cache, cache_path, todo, jobs)


def validation_table(found: dict) -> list[str]:
    worlds = sorted({w for got in found.values() for w in got})
    lines = ["| variant | " + " | ".join(worlds) + " |", "|---|" + "---|" * len(worlds)]
    for label, got in found.items():
        lines.append(f"| {label} | " + " | ".join(
            f"{pct(got[w][0])} / {pct(got[w][1])}" if w in got else "-" for w in worlds) + " |")
    return lines


def ablation_table(rows: list[dict]) -> list[str]:
    lines = ["| variant | mission | seeds | success | worst seed | collision | timeout | "
             "collisions per leg | timeouts per leg | train s (mean) | env steps |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    variants = []
    for r in rows:
        if r["kind"] == "train" and r["variant"] not in variants:
            variants.append(r["variant"])
    for v in variants:
        for mission in ("A", "B"):
            got = [r for r in rows if r["variant"] == v and r["mission"] == mission
                   and r["status"] == "ok"]
            if not got:
                continue
            legs = [per_leg(r) for r in got]
            lines.append(f"| {v} | {mission} | {len(got)} | "
                         f"{mean_sd([float(r['success_rate']) for r in got])} | "
                         f"{pct(min(float(r['success_rate']) for r in got))} | "
                         f"{mean_sd([float(r['collision_rate']) for r in got])} | "
                         f"{mean_sd([float(r['timeout_rate']) for r in got])} | "
                         f"{100 * statistics.fmean(c for c, _ in legs):.2f}% | "
                         f"{100 * statistics.fmean(t for _, t in legs):.2f}% | "
                         f"{statistics.fmean(float(r['train_s']) for r in got):.0f} | "
                         f"{int(statistics.fmean(int(r['env_steps']) for r in got)):,} |")
    return lines


def kept_ablations_of(text: str) -> str:
    """The ablations' part of the navigator section ``text`` as it stands ('' if none)."""
    if ABL_BEGIN not in text:
        return ""
    return ABL_BEGIN + text.split(ABL_BEGIN, 1)[1].split(ABL_END, 1)[0] + ABL_END


def document(rows, shipped, held, curve, img, seeds, ablations, timing,
             ablation_note="", best_at=None, budget=0, on_validation=None,
             kept_ablations="") -> str:
    """The navigator section; without ``ablations``, ``kept_ablations`` (the part as it
    stood) stands in for their table."""
    out = [BEGIN, "", "## The navigator", "",
           "Written by `python studies/navigator_study.py` (the sweep `sweeps/navigator.yaml`"
           ", then the held-out worlds). Training: `navrl train a --profile navigator --seed S`"
           f" ({timing}). Every table judges each seed's best.npz, chosen on validation seed "
           "101; the report cases (seed 6000) were not used while tuning, except in steps e8 "
           "and e14 below.", "",
           "### worlds/a.yaml, 1,000 cases per mission (case seed 6000)", ""]
    out += main_table(rows, shipped)
    out += ["", "The navigator's targets on these cases:", ""] + targets(rows)
    out += ["", "### Held-out worlds (worlds/heldout/, never trained or tuned on), "
            f"{HELDOUT_CASES} cases each: success / collision", ""]
    out += heldout_table(held, seeds)
    out += ["", "The bar on each held-out world: success at least the potential field's, "
            "collisions at most 3 % (or the potential field's rate where that is higher).", ""]
    out += heldout_verdict(held, seeds)
    out += ["", "### Learning curves: greedy success on the validation cases against env steps",
            ""]
    steps = sorted({s for pts in curve.values() for s, _ in pts})
    out.append("| env steps | " + " | ".join(f"seed {s}" for s in sorted(curve)) + " |")
    out.append("|---:|" + "---:|" * len(curve))
    for k in steps:
        out.append(f"| {k:,} | " + " | ".join(
            next((pct(v) for s2, v in curve[s] if s2 == k), "-") for s in sorted(curve)) + " |")
    if img:
        out += ["", f"![validation success against env steps]({img})"]
    if best_at:
        out += ["", "Each seed's best.npz is its weights at "
                + ", ".join(f"{k:,} env steps (seed {s})" for s, k in sorted(best_at.items()))
                + f", of a budget of {budget:,}."]
    out += ["", TRIED]
    if not ablations:
        out += ["", kept_ablations or "The training ablations (`sweeps/navigator-ablations."
                "yaml`, each ingredient removed once, 3 seeds each: 45 trainings, about 72 "
                "minutes on 2 cores at "
                "half the budget) are not in this document yet: `python "
                "studies/navigator_study.py --ablations` runs them and adds their table."]
    if ablations:
        budget = sorted({r["env_steps"] for r in ablations if r["env_steps"]})
        seeds = sorted({r["seed"] for r in ablations if r["seed"]})
        out += ["", ABL_BEGIN, ABL_HEAD,
                "", f"Training seeds {', '.join(seeds)}; "
                f"{', '.join(f'{int(b):,}' for b in budget)} env steps per "
                "trial, 300 cases per mission of case seed 6000: `python "
                "studies/navigator_study.py --ablations"
                + (f" {ablation_note}" if ablation_note else "") + "`.", ""] \
            + ablation_table(ablations) + ["", ablation_reading(ablations)]
        if on_validation:
            out += ["", f"The same trials' best.npz on the validation worlds (worlds/validation/, "
                    f"{VALIDATION_CASES} cases each of case seed {VALIDATION_SEED}; the worlds "
                    "with doorways the map-aware shield, the dynamic-only hint and the doorway "
                    "rooms were tuned on, so a look at what each ingredient does there, not a "
                    "held-out result): success / collision", ""] + validation_table(on_validation)
        import yaml

        planned = [v["name"] for v in yaml.safe_load(
            (ROOT / "sweeps" / "navigator-ablations.yaml").read_text())["variants"]]
        ran = {r["variant"] for r in ablations}
        missing = [v for v in planned if v not in ran]
        if missing:
            out += ["", "Not run yet at this budget: " + ", ".join(missing) + " (the same "
                    "command without --ablations-finished runs them)."]
        out += [ABL_END]
    out += ["", END]
    return "\n".join(out)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "runs" / "navigator"))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--ablations", action="store_true")
    ap.add_argument("--ablation-seeds", default="", help="comma-separated: only these seeds "
                    "of the ablation sweep (the same trials as the whole sweep's)")
    ap.add_argument("--ablation-steps", type=int, help="env steps per ablation trial instead "
                    "of the profile's (other trials: a quick look)")
    ap.add_argument("--ablations-finished", action="store_true",
                    help="tabulate the ablation trials already finished (OUT/../navigator-"
                    "ablations/sweep.csv) without running the rest")
    ap.add_argument("--look-seeds", default="0", help="comma-separated: the ablation seeds "
                    "whose trials are also looked at on worlds/validation/")
    ap.add_argument("--ship", help="copy seed 0's best.npz to DIR/navigator.npz")
    args = ap.parse_args(argv)
    out = Path(args.out)
    sweep("navigator", out, args.jobs)
    rows = rows_of(out)
    trials = trial_folders(out, "navigator")
    shipped = shipped_on_a(out)
    held = heldout(out, trials, args.jobs)
    curve = curves(trials)
    img = picture(curve, ROOT / "docs" / "img" / "navigator-validation.png")
    ablations = on_validation = None
    if args.ablations or args.ablations_finished:
        extra = [f"--seed={x}" for x in args.ablation_seeds.split(",") if x]
        if args.ablation_steps:
            extra.append(f"--steps={args.ablation_steps}")
        abl = out.parent / "navigator-ablations"
        if not args.ablations_finished:
            sweep("navigator-ablations", abl, args.jobs, extra)
        ablations = rows_of(abl)
        if args.ablation_steps:  # keep only the trials of this budget
            ablations = [r for r in ablations if r["kind"] != "train"
                         or r["env_steps"] in ("", None) or
                         abs(int(r["env_steps"]) - args.ablation_steps) < 10_000]
        on_validation = on_validation_worlds(abl, ablations, args.jobs,
                                             {int(x) for x in args.look_seeds.split(",") if x})
    train_s = [float(r["train_s"]) for r in rows if r["variant"] == "navigator"
               and r["mission"] == "A" and r["train_s"]]
    steps = {r["env_steps"] for r in rows if r["variant"] == "navigator" and r["env_steps"]}
    budgets = ", ".join(f"{int(x):,}" for x in sorted(steps))
    timing = (f"{budgets} env steps, {min(train_s):.0f}-{max(train_s):.0f} s "
              "of training per seed here, one or two at a time on the 2 cores as the sweep "
              "ran them")
    text = RESULTS.read_text()
    note = " ".join(a for a in ("--ablations-finished" if args.ablations_finished else "",
                                f"--ablation-seeds {args.ablation_seeds}"
                                if args.ablation_seeds else "",
                                f"--ablation-steps {args.ablation_steps}"
                                if args.ablation_steps else "") if a)
    from navrl.agent.weights import load_weights

    best_at = {s: int(load_weights(f / "best.npz")[1]["validation"]["env_steps"])
               for s, f in trials.items()}
    budget = max(int(x) for x in steps)
    kept = kept_ablations_of(text.split(BEGIN, 1)[1]) if BEGIN in text else ""
    section = document(rows, shipped, held, curve, img, sorted(trials), ablations, timing, note,
                       best_at, budget, on_validation, kept)
    if BEGIN in text:
        head, rest = text.split(BEGIN, 1)
        text = head + section + rest.split(END, 1)[1]
    else:
        text = text.rstrip() + "\n\n" + section + "\n"
    RESULTS.write_text(text)
    print(f"wrote {RESULTS}")
    if args.ship:
        dest = Path(args.ship) / "navigator.npz"
        shutil.copy(trials[0] / "best.npz", dest)
        print(f"shipped {dest} (seed 0's best.npz)")


if __name__ == "__main__":
    main()
