"""A sweep's summaries: per variant and eval world and mission, mean ± sd over the training
seeds, the worst seed, and Wilson intervals over the cases of all seeds pooled; per variant,
the training runs' trend slopes, reward terms, env steps and wall time."""

from __future__ import annotations

import csv
import io
import statistics

from navrl.run.evaluate import wilson
from navrl.run.sweepfile import Sweep
from navrl.run.trial import TrialSpec

OUTCOMES = ("success", "collision", "timeout")
METRICS = ("success_rate", "collision_rate", "timeout_rate", "spl", "path_over_optimal",
           "mean_waypoints_reached")
GROUP_FIELDS = (["variant", "kind", "world", "mission", "trials", "ok", "failed", "cases"]
                + [f"{m}_{s}" for m in METRICS for s in ("mean", "sd")]
                + [f"{o}_{s}" for o in OUTCOMES for s in ("pooled", "ci95_low", "ci95_high")]
                + ["mean_waypoints_total", "worst_seed", "worst_success_rate",
                   "worst_collision_rate", "env_steps_mean", "train_s_mean", "train_s_sd"])


def mean_sd(values: list[float]) -> tuple[float | None, float | None]:
    """Mean and sample standard deviation; None where undefined (no value; sd of one)."""
    if not values:
        return None, None
    return statistics.fmean(values), statistics.stdev(values) if len(values) > 1 else None


def by_variant(specs: list[TrialSpec]) -> dict[tuple[str, str], list[TrialSpec]]:
    """The trials of each (variant, policy), in the order the pairs first appear: one pass."""
    out: dict[tuple[str, str], list[TrialSpec]] = {}
    for s in specs:
        out.setdefault((s.variant, s.policy), []).append(s)
    return out


def _group(variant: str, policy: str, label: str, mission: str, trials: list[TrialSpec],
           records: dict[str, dict]) -> dict:
    done = [(s, records[s.key]) for s in trials if s.key in records]
    ok = [(s, r) for s, r in done if r["status"] == "ok"]
    per = [(s, r, row) for s, r in ok for row in r["rows"]
           if row["world"] == label and row["mission"] == mission]
    g: dict = {"variant": variant, "kind": "train" if policy == "learned" else "baseline",
               "world": label, "mission": mission, "trials": len(trials), "ok": len(per),
               "failed": len(done) - len(ok), "cases": trials[0].cases}
    for m in METRICS:
        g[f"{m}_mean"], g[f"{m}_sd"] = mean_sd([row[m] for _, _, row in per
                                                if row[m] is not None])
    n = sum(row["cases"] for _, _, row in per)
    for o in OUTCOMES:
        k = sum(row[f"{o}_count"] for _, _, row in per)
        g[f"{o}_pooled"] = k / n if n else None
        g[f"{o}_ci95_low"], g[f"{o}_ci95_high"] = wilson(k, n) if n else (None, None)
    g["mean_waypoints_total"] = per[0][2]["mean_waypoints_total"] if per else None
    worst = min(per, key=lambda p: (p[2]["success_rate"], -p[2]["collision_rate"],
                                    p[0].seed or 0), default=None)
    g["worst_seed"] = worst[0].seed if worst else None
    g["worst_success_rate"] = worst[2]["success_rate"] if worst else None
    g["worst_collision_rate"] = worst[2]["collision_rate"] if worst else None
    g["env_steps_mean"] = mean_sd([r["training"]["env_steps"] for _, r, _ in per
                                   if r["training"]])[0]
    g["train_s_mean"], g["train_s_sd"] = mean_sd([r["timing"]["train_s"] for _, r, _ in per
                                                  if "train_s" in r["timing"]])
    g["per_seed"] = [{"seed": s.seed, **{m: row[m] for m in METRICS}} for s, _, row in per]
    return g


def _training(trials: list[TrialSpec], records: dict[str, dict]) -> dict:
    ok = [(s, records[s.key]) for s in trials
          if s.key in records and records[s.key]["status"] == "ok"]
    tr = [r["training"] for _, r in ok]
    out: dict = {"ok": len(ok)}
    if not tr:
        return out
    out["trend_slope_mean"], out["trend_slope_sd"] = mean_sd([t["trend_slope"] for t in tr])
    missions = list(tr[0]["trend_slope_by_mission"])
    out["trend_slope_by_mission"] = {
        m: dict(zip(("mean", "sd"), mean_sd([t["trend_slope_by_mission"][m] for t in tr
                                             if m in t["trend_slope_by_mission"]])))
        for m in missions}
    out["episodes_mean"] = statistics.fmean(t["episodes"] for t in tr)
    out["env_steps_mean"] = statistics.fmean(t["env_steps"] for t in tr)
    out["mean_total_reward"] = statistics.fmean(t["mean_total_reward"] for t in tr)
    out["mean_terms"] = {k: statistics.fmean(t["mean_terms"][k] for t in tr)
                         for k in tr[0]["mean_terms"]}
    out["train_s_mean"], out["train_s_sd"] = mean_sd([r["timing"]["train_s"] for _, r in ok])
    out["per_seed"] = [{"seed": s.seed, "folder": s.folder,
                        "trend_slope": r["training"]["trend_slope"],
                        "env_steps": r["training"]["env_steps"],
                        "train_s": r["timing"]["train_s"]} for s, r in ok]
    return out


def summarize_sweep(sweep: Sweep, specs: list[TrialSpec], records: dict[str, dict]
                    ) -> tuple[list[dict], dict]:
    """(summary.csv's rows, summary.json's document) from the finished trials' records;
    each trial's record is read a bounded number of times (once per eval world and mission
    of its group, and for the counts), so the work is linear in the trials."""
    groups, training = [], {}
    for (variant, policy), trials in by_variant(specs).items():
        for e in trials[0].evals:
            for mission in e.missions:
                groups.append(_group(variant, policy, e.label, mission, trials, records))
        if policy == "learned":
            training[variant] = _training(trials, records)
    spec = sweep.spec
    about = {v.name: v for v in sweep.variants()}
    doc = {
        "sweep": sweep.file, "world": spec.world, "profile": spec.profile,
        "seeds": list(spec.seeds),
        "budget": {"episodes": spec.train.episodes, "steps": spec.train.steps},
        "eval": {"worlds": [e.source for e in specs[0].evals] if specs else [],
                 "cases": spec.eval.cases, "seed": spec.eval.seed,
                 "baselines": list(spec.eval.baselines)},
        "trials": len(specs), "finished": sum(s.key in records for s in specs),
        "failed": sum(records[s.key]["status"] == "failed" for s in specs if s.key in records),
        "variants": [{"name": v.name, "about": v.about, "profile": v.profile,
                      "set": list(v.sets)} for v in about.values()],
        "groups": groups, "training": training,
    }
    return groups, doc


def summary_csv(groups: list[dict]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=GROUP_FIELDS, lineterminator="\n",
                            extrasaction="ignore")
    writer.writeheader()
    writer.writerows(groups)
    return buf.getvalue()


__all__ = ["summarize_sweep", "summary_csv", "mean_sd", "GROUP_FIELDS"]
