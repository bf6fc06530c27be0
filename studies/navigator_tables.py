"""The navigator study's tables and readings, from the sweep's rows and the cached
evaluations: the main table on worlds/a.yaml, the targets, the held-out worlds and their
bar, the ablations and their reading."""

from __future__ import annotations

import statistics

from navigator_evals import A_CASES, BASELINES, SHIPPED
from study_common import pct, pct_mean_sd


def per_leg(row: dict) -> tuple[float, float]:
    """(collisions, timeouts) per leg attempted, from a sweep.csv row."""
    n = int(row["cases"])
    wp = float(row["mean_waypoints_reached"]) * n
    failed = int(row["collision_count"]) + int(row["timeout_count"])
    legs = wp + failed
    return int(row["collision_count"]) / legs, int(row["timeout_count"]) / legs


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
                f"{pct_mean_sd([float(r['success_rate']) for r in nav])} | "
                f"{pct_mean_sd([float(r['collision_rate']) for r in nav])} | "
                f"{pct_mean_sd([float(r['timeout_rate']) for r in nav])} | | | |")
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
                         f"{pct_mean_sd([float(r['success_rate']) for r in got])} | "
                         f"{pct(min(float(r['success_rate']) for r in got))} | "
                         f"{pct_mean_sd([float(r['collision_rate']) for r in got])} | "
                         f"{pct_mean_sd([float(r['timeout_rate']) for r in got])} | "
                         f"{100 * statistics.fmean(c for c, _ in legs):.2f}% | "
                         f"{100 * statistics.fmean(t for _, t in legs):.2f}% | "
                         f"{statistics.fmean(float(r['train_s']) for r in got):.0f} | "
                         f"{int(statistics.fmean(int(r['env_steps']) for r in got)):,} |")
    return lines


