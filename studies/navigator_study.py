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
import shutil
from pathlib import Path

from navigator_evals import (HELDOUT_CASES, VALIDATION_CASES, VALIDATION_SEED, curves, heldout,
                             on_validation_worlds, picture, rows_of, shipped_on_a, trial_folders)
from navigator_recipe import TRIED
from navigator_tables import (ablation_reading, ablation_table, heldout_table, heldout_verdict,
                              main_table, targets, validation_table)
from study_common import RESULTS, ROOT, pct, run_sweep, section_of, write_section

SWEEPS = ROOT / "sweeps"
BEGIN, END = "<!-- navigator: written by studies/navigator_study.py -->", "<!-- /navigator -->"
# The ablations' own part: kept as it stands when a run of the study does not run them.
ABL_BEGIN, ABL_END = "<!-- navigator ablations -->", "<!-- /navigator ablations -->"
ABL_HEAD = "### Ablations: each ingredient removed once (sweeps/navigator-ablations.yaml)"


def kept_ablations_of(text: str) -> str:
    """The ablations' part of the navigator section ``text`` as it stands ('' if none)."""
    return section_of(text, ABL_BEGIN, ABL_END)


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
            (SWEEPS / "navigator-ablations.yaml").read_text())["variants"]]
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
    run_sweep(SWEEPS / "navigator.yaml", out, "--jobs", str(args.jobs), "-q")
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
            run_sweep(SWEEPS / "navigator-ablations.yaml", abl, "--jobs", str(args.jobs), "-q",
                      *extra)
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
    write_section(RESULTS, BEGIN, END, section)
    print(f"wrote {RESULTS}")
    if args.ship:
        dest = Path(args.ship) / "navigator.npz"
        shutil.copy(trials[0] / "best.npz", dest)
        print(f"shipped {dest} (seed 0's best.npz)")


if __name__ == "__main__":
    main()
