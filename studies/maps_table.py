"""docs/results.md's "Maps" part: the navigator (three training seeds), DWA and the potential
field on occupancy-grid worlds: the bundled floor plan and the three held-out grids.

    python studies/maps_table.py             # trains the seeds it lacks, then evaluates
    python studies/maps_table.py --print     # print the part instead of writing it

The navigator's seeds are ``navrl train a --profile navigator --seed S`` (trained on
worlds/a.yaml only, never on a map): seed 0 is the shipped network (worlds/weights/
navigator.npz, the navigator study's seed 0), seeds 1 and 2 are trained here into
runs/maps-study/seedS unless their best.npz is there already. Every row is
``navrl eval WORLD --weights W --policy learned --episodes N --seed 6000 --mission M --json``
(``--policy dwa`` / ``potential-field`` for the baselines) on report cases no study tunes on.
The held-out grids (studies/heldout_grids.py) are evaluation only. worlds/a.yaml's two
missions stand beside them, on the same report cases, for what the networks were trained on.

The "escape near motion" columns are the same three networks with the shield's escape
preference only where a hit off the map is within 1 m (``navigator.escape_prefer_range``,
chosen on validation draws alone: ``python studies/escape_range.py``), written into
runs/escape-range/ as weights files that carry the setting.
"""

from __future__ import annotations

import copy
import json
import statistics
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

from study_common import ROOT, pct, pct_mean_sd, section_main

BEGIN = "<!-- maps: written by studies/maps_table.py -->"
END = "<!-- /maps -->"
CASES, CASE_SEED = 300, 6000
RUNS = ROOT / "runs" / "maps-study"
SEEDS = (0, 1, 2)
WORLDS = [  # (label, world, mission)
    ("floorplan, rooms", "worlds/floorplan.yaml", "rooms"),
    ("floorplan, hall", "worlds/floorplan.yaml", "hall"),
    ("offices24 grid (held out)", "worlds/heldout/offices24-grid.yaml", "H"),
    ("maze16 grid (held out)", "worlds/heldout/maze16-grid.yaml", "H"),
    ("walls20 grid (held out)", "worlds/heldout/walls20-grid.yaml", "H"),
    ("a.yaml A (trained on)", "worlds/a.yaml", "A"),
    ("a.yaml B (trained on)", "worlds/a.yaml", "B"),
]
ESCAPE_RANGE = 1.0  # [m], the variant's navigator.escape_prefer_range
VARIANTS = ROOT / "runs" / "escape-range"
BASELINES = ("dwa", "potential-field")


def navrl(*args: str) -> str:
    out = subprocess.run([sys.executable, "-m", "navrl.cli", *args], capture_output=True,
                         text=True, cwd=ROOT)
    if out.returncode != 0:
        sys.exit(f"navrl {' '.join(args)} exited {out.returncode}: {out.stderr.strip()}")
    return out.stdout


def networks() -> dict[int, str]:
    """seed -> its weights file, training the seeds not yet trained."""
    found = {0: str(ROOT / "worlds" / "weights" / "navigator.npz")}
    for seed in SEEDS[1:]:
        best = RUNS / f"seed{seed}" / "best.npz"
        if not best.is_file():
            print(f"training seed {seed} into {best.parent} ...", flush=True)
            navrl("train", "worlds/a.yaml", "--profile", "navigator", "--seed", str(seed),
                  "--out", str(best.parent), "--force", "-q")
        found[seed] = str(best)
    return found


def escape_variant(weights: str, seed: int, reach: float = ESCAPE_RANGE) -> str:
    """The network of ``weights`` acting with navigator.escape_prefer_range = ``reach``: a
    copy of the file whose carried shield settings say so."""
    from navrl.agent.weights import load_weights, save_weights

    params, meta = load_weights(weights)
    meta = copy.deepcopy(meta)
    meta["navigator"]["escape_prefer_range"] = reach
    out = VARIANTS / f"seed{seed}-range{reach:g}.npz"
    out.parent.mkdir(parents=True, exist_ok=True)
    save_weights(out, params, meta)
    return str(out)


def evaluate(world: str, mission: str, policy: str, weights: str | None) -> dict:
    args = ["eval", world, "--policy", policy, "--episodes", str(CASES), "--seed",
            str(CASE_SEED), "--mission", mission, "--json"]
    return json.loads(navrl(*args, *(["--weights", weights] if weights else [])))


def section() -> str:
    nets = networks()
    near = {seed: escape_variant(w, seed) for seed, w in nets.items()}
    jobs = {}
    with ThreadPoolExecutor(2) as pool:  # two evaluations at a time: one a core
        for label, world, mission in WORLDS:
            for seed, w in nets.items():
                jobs[label, seed] = pool.submit(evaluate, world, mission, "learned", w)
                jobs[label, "near", seed] = pool.submit(evaluate, world, mission, "learned",
                                                        near[seed])
            for b in BASELINES:
                jobs[label, b] = pool.submit(evaluate, world, mission, b, None)
        got = {k: f.result() for k, f in jobs.items()}
    lines = [BEGIN, "",
             f"{CASES} report cases a world (case seed {CASE_SEED}); the navigator's columns "
             "are the mean ± sd over its three training seeds and the worst seed's success; "
             "success / collision for the baselines.", "",
             "| world, mission | navigator success | worst seed | navigator collision "
             f"| escape near motion ({ESCAPE_RANGE:g} m): success | worst seed | collision "
             "| dwa | potential-field |",
             "|---|---|---|---|---|---|---|---|---|"]
    for label, _, _ in WORLDS:
        cells = []
        for key in ((), ("near",)):
            s = [got[(label, *key, seed)]["success_rate"] for seed in nets]
            c = [got[(label, *key, seed)]["collision_rate"] for seed in nets]
            cells += [pct_mean_sd(s), pct(min(s)), pct_mean_sd(c)]
        base = [f"{pct(got[label, b]['success_rate'])} / {pct(got[label, b]['collision_rate'])}"
                for b in BASELINES]
        lines.append(f"| {label} | " + " | ".join(cells + base) + " |")
    maps = [label for label, world, _ in WORLDS if "a.yaml" not in world]
    mean_s, mean_near = (statistics.fmean(got[(label, *key, seed)]["success_rate"]
                                          for label in maps for seed in nets)
                         for key in ((), ("near",)))
    lines += ["", f"Over the map rows and seeds the navigator finishes {pct(mean_s)} of the "
              f"cases as trained, and {pct(mean_near)} with the escape preference near motion "
              "only.",
              "", "    navrl eval WORLD --weights W --policy learned --episodes "
              f"{CASES} --seed {CASE_SEED} --mission M --json",
              f"    navrl eval WORLD --policy dwa --episodes {CASES} --seed {CASE_SEED} "
              "--mission M --json", "", END]
    return "\n".join(lines)


def main() -> None:
    section_main(__doc__, section, BEGIN, END, "maps")


if __name__ == "__main__":
    main()
