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

    python benchmarks/navigator_study.py --jobs 2                # runs, then writes the doc
    python benchmarks/navigator_study.py --ship worlds/weights   # also ships seed 0's best.npz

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
BEGIN, END = "<!-- navigator: written by benchmarks/navigator_study.py -->", "<!-- /navigator -->"
HELDOUT_CASES, CASE_SEED = 200, 6000
BASELINES = ("potential-field", "potential-field+shield")


def sweep(name: str, out: Path, jobs: int) -> None:
    cmd = [sys.executable, "-m", "navrl.cli", "sweep", str(ROOT / "sweeps" / f"{name}.yaml"),
           "--out", str(out), "--jobs", str(jobs), "-q"]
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


def heldout(out: Path, trials: dict[int, Path]) -> dict:
    """{world: {policy label: [success, collision, timeout]}}, cached in OUT/heldout.json."""
    from navrl.agent.policies import make_policy
    from navrl.agent.settings import apply_weights_settings
    from navrl.agent.weights import load_weights
    from navrl.run.evaluate import evaluate, summarize_eval
    from navrl.world import load_world

    cache_path = out / "heldout.json"
    cache = json.loads(cache_path.read_text()) if cache_path.exists() else {}
    for path in sorted((ROOT / "worlds" / "heldout").glob("*.yaml")):
        got = cache.setdefault(path.stem, {})
        base = load_world(path)
        jobs = [(f"navigator s{s}", folder / "best.npz") for s, folder in trials.items()]
        jobs += [(b, None) for b in BASELINES]
        for label, weights in jobs:
            if label in got:
                continue
            world = base
            if weights is not None:
                world = apply_weights_settings(base, load_weights(weights)[1], str(weights))
            policy = make_policy("learned" if weights else label, world, weights)
            s = summarize_eval(evaluate(world, policy, HELDOUT_CASES, CASE_SEED,
                                        worlds=HELDOUT_CASES))
            got[label] = [s["success_rate"], s["collision_rate"], s["timeout_rate"]]
            print(f"{path.stem} {label}: {got[label]}", flush=True)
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


def main_table(rows: list[dict]) -> list[str]:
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
    return lines


def heldout_table(results: dict, seeds: list[int]) -> list[str]:
    labels = [f"navigator s{s}" for s in seeds] + list(BASELINES)
    lines = ["| world | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
    for world, got in sorted(results.items()):
        cells = [f"{pct(got[lab][0])} / {pct(got[lab][1])}" if lab in got else "-"
                 for lab in labels]
        lines.append(f"| {world} | " + " | ".join(cells) + " |")
    return lines


def ablation_table(rows: list[dict]) -> list[str]:
    lines = ["| variant | mission | seeds | success | collision | timeout | train s (mean) |",
             "|---|---|---|---|---|---|---|"]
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
            lines.append(f"| {v} | {mission} | {len(got)} | "
                         f"{mean_sd([float(r['success_rate']) for r in got])} | "
                         f"{mean_sd([float(r['collision_rate']) for r in got])} | "
                         f"{mean_sd([float(r['timeout_rate']) for r in got])} | "
                         f"{statistics.fmean(float(r['train_s']) for r in got):.0f} |")
    return lines


def document(rows, held, curve, img, seeds, ablations, timing) -> str:
    out = [BEGIN, "", "## The navigator", "",
           "Written by `python benchmarks/navigator_study.py` (the sweep `sweeps/navigator.yaml`"
           ", then the held-out worlds). Training: `navrl train a --profile navigator --seed S`"
           f" ({timing}). Every table judges each seed's best.npz, chosen on validation seed "
           "101; the report cases (seed 6000) were not used while tuning.", "",
           "### worlds/a.yaml, 1,000 cases per mission (case seed 6000)", ""]
    out += main_table(rows)
    out += ["", "### Held-out worlds (worlds/heldout/, never trained or tuned on), "
            f"{HELDOUT_CASES} cases each: success / collision", ""]
    out += heldout_table(held, seeds)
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
    if ablations:
        out += ["", "### Ablations: each ingredient removed once (sweeps/navigator-ablations.yaml)",
                ""] + ablation_table(ablations)
    out += ["", END]
    return "\n".join(out)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "runs" / "navigator"))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--ablations", action="store_true")
    ap.add_argument("--ship", help="copy seed 0's best.npz to DIR/navigator.npz")
    args = ap.parse_args(argv)
    out = Path(args.out)
    sweep("navigator", out, args.jobs)
    rows = rows_of(out)
    trials = trial_folders(out, "navigator")
    held = heldout(out, trials)
    curve = curves(trials)
    img = picture(curve, ROOT / "docs" / "img" / "navigator-validation.png")
    ablations = None
    if args.ablations:
        abl = out.parent / "navigator-ablations"
        sweep("navigator-ablations", abl, args.jobs)
        ablations = rows_of(abl)
    train_s = [float(r["train_s"]) for r in rows if r["variant"] == "navigator"
               and r["mission"] == "A" and r["train_s"]]
    steps = {r["env_steps"] for r in rows if r["variant"] == "navigator" and r["env_steps"]}
    timing = (f"{', '.join(sorted(steps))} env steps, {min(train_s):.0f}-{max(train_s):.0f} s "
              "of training per seed here, two at a time on the 2 cores")
    text = RESULTS.read_text()
    section = document(rows, held, curve, img, sorted(trials), ablations, timing)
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
