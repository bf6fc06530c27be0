"""The navigator study's evaluations: the sweep's rows and trial folders, each policy on the
held-out and validation worlds and the shipped weights on worlds/a.yaml (each cached in a
JSON file beside the sweep, so a second run evaluates only what is missing), and the
learning curves."""

from __future__ import annotations

import csv
import json
import statistics
from pathlib import Path

from study_common import ROOT

HELDOUT_CASES, CASE_SEED, A_CASES = 200, 6000, 1000
VALIDATION_CASES, VALIDATION_SEED = 100, 100  # the ablations' look at worlds/validation/
BASELINES = ("potential-field", "potential-field+shield", "potential-field+guide")
# The shipped weights of the other learned profiles, judged beside the navigator.
SHIPPED = (("shaped", ROOT / "worlds" / "weights" / "a-shaped.npz"),
           ("paper", ROOT / "worlds" / "weights" / "a-paper.npz"))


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


def _world_case(path: str, label: str, weights: str | None, cases: int = HELDOUT_CASES,
                seed: int = CASE_SEED) -> list[float]:
    """[success, collision, timeout] of one policy (``label``, or the learned one of
    ``weights``) on ``cases`` cases of seed ``seed`` of one world."""
    from navrl.agent.registry import make_policy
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
    from navrl.agent.registry import make_policy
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


