"""`navrl eval` in a stream: memory that does not grow with --episodes, a summary equal to a slow
reference computed from the CSV alone, exact sums however the cases are chunked, and
failed_cases capped with a count of the rest."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from dataclasses import fields

import numpy as np
import pytest
from support import WORLDS

from navrl.agent.registry import make_policy
from navrl.engine.env import Episodes
from navrl.engine.reward import TERMS
from navrl.run import caseslabs
from navrl.run.evalsummary import FAILED_LISTED, ExactSum, wilson
from navrl.run.cases import CaseRun
from navrl.run.evaluate import CsvStream, evaluate
from navrl.world.loader import apply_overrides, load_world

TINY = str(WORLDS / "tiny.yaml")
# cases end within 5 steps: many cases, cheaply; the goal policy fails most of them
CASES = ["--policy", "goal", "--worlds", "256", "--set", "episode.step_cap=5"]

# `navrl eval ...` in this process under tracemalloc (NumPy reports its buffers to it), after
# the imports: the peak is what the command allocates, printed as the last line of stderr
PEAK = """
import sys, tracemalloc
import navrl.agent.policies, navrl.atomic, navrl.engine.footprint, navrl.run.evaluate
import rich.console, rich.table
from navrl.cli import main
tracemalloc.start()
try:
    main(sys.argv[1:])
except SystemExit as e:
    code = e.code
print(f"peak {tracemalloc.get_traced_memory()[1]} exit {code}", file=sys.stderr)
"""


def traced_eval(tmp_path, episodes: int, processes: int = 1) -> tuple[int, dict, list[dict]]:
    """(peak traced bytes, the JSON summary, the CSV's rows) of one `navrl eval` process
    (with ``processes`` > 1: of the process that hands the cases on, not of its workers)."""
    out = tmp_path / f"e{episodes}.csv"
    proc = subprocess.run([sys.executable, "-c", PEAK, "eval", TINY, *CASES, "--episodes",
                           str(episodes), "--json", "--csv", str(out), "--processes",
                           str(processes)],
                          capture_output=True, text=True, timeout=600)
    last = proc.stderr.splitlines()[-1].split()
    assert proc.returncode == 0 and last[0] == "peak" and last[3] == "0", proc.stderr
    with out.open() as f:
        rows = list(csv.DictReader(f))
    return int(last[1]), json.loads(proc.stdout), rows


def reference(rows: list[dict]) -> dict:
    """The summary, slowly, from the CSV's columns alone: counts, exact sums (math.fsum) over
    the parsed floats, a plain minimum, the failed ids in case order."""
    n = len(rows)
    col = {k: [float(r[k]) for r in rows] for k in rows[0] if k not in ("policy", "mission",
                                                                       "outcome")}
    ok = [r["outcome"] == "success" for r in rows]
    k = sum(ok)
    out: dict = {"episodes": n}
    for name in ("success", "collision", "timeout"):
        c = sum(r["outcome"] == name for r in rows)
        out.update({f"{name}_count": c, f"{name}_rate": c / n,
                    f"{name}_ci95": list(wilson(c, n))})
    steps = [int(r["steps"]) for r in rows]
    out["mean_waypoints_reached"] = sum(int(r["waypoints_reached"]) for r in rows) / n
    out["mean_waypoints_total"] = sum(int(r["waypoints_total"]) for r in rows) / n
    out["mean_steps_success"] = sum(s for s, g in zip(steps, ok) if g) / k if k else None
    out["path_over_optimal"] = math.fsum(
        p / o for p, o, g in zip(col["path_length"], col["optimal_length"], ok) if g) / k \
        if k else None
    out["spl"] = math.fsum(col["spl"]) / n
    out["min_clearance"] = min(col["min_clearance"])
    out["mean_min_clearance"] = math.fsum(col["min_clearance"]) / n
    out["near_miss_rate"] = sum(int(r["near_miss_steps"]) for r in rows) / max(sum(steps), 1)
    out["mean_total_reward"] = math.fsum(col["total_reward"]) / n
    out["mean_terms"] = {t: math.fsum(col[f"r_{t}"]) / n for t in TERMS}
    failed = [int(r["case"]) for r, g in zip(rows, ok) if not g]
    out["failed_cases"] = failed[:FAILED_LISTED]
    out["failed_cases_omitted"] = len(failed) - len(failed[:FAILED_LISTED])
    return out


def record_bytes() -> float:
    """What holding one case's record takes: every per-case array of Episodes."""
    world = apply_overrides(load_world(TINY), ["episode.step_cap=5"])
    r = evaluate(world, make_policy("goal", world), 64, worlds=64).records
    arrays = [getattr(r, f.name) for f in fields(Episodes) if f.name != "terms"]
    return sum(a.nbytes for a in arrays + list(r.terms.values())) / len(r)


@pytest.mark.slow  # two evaluations under tracemalloc, 2,000 and 16,000 or 40,000 cases
@pytest.mark.parametrize("processes, large_n", [(1, 16_000), (2, 40_000)])
def test_eval_memory_is_flat_in_episodes_and_the_summary_is_the_csvs(tmp_path, processes,
                                                                      large_n):
    small, _, _ = traced_eval(tmp_path, 2_000, processes)
    large, summary, rows = traced_eval(tmp_path, large_n, processes)
    assert small > 1 << 20  # traced all along: the 256 worlds' state alone is more
    # What a stream holds at once does not depend on the number of cases: the cases finished
    # ahead of an earlier one (each of B = 256 worlds finishes at most step_cap = 5 while one
    # runs), the chunk handed on (HANDED), each as the records, a merged copy and a sorted
    # one; the CSV's buffer (FLUSH characters: 4 bytes each in a StringIO, its value, its
    # encoding). The peak may grow by these at most, where holding the 14,000 more records
    # would take 14,000 x 168 bytes more (2.4 MB; the code before this grew by 6.5 MB).
    # In several processes this one also holds up to 2 x processes slabs of records, each as
    # the slab's records, their merged copy and the message that brought them.
    held = (CaseRun.HANDED + 256 * 5) * record_bytes() * 3 + CsvStream.FLUSH * 6
    if processes > 1:
        held += 2 * processes * caseslabs.SLAB * record_bytes() * 3
    assert held < (large_n - 2_000) * record_bytes()  # so the bound tells a stream from a list
    assert large - small < held, (small, large, held)
    assert len(rows) == large_n and [int(r["case"]) for r in rows] == list(range(large_n))
    want = reference(rows)
    got = {k: summary[k] for k in want}
    assert got == want
    assert summary["failed_cases_omitted"] > 0  # the cap is reached: the test sees it work


def test_exact_sums_do_not_depend_on_how_the_values_are_chunked():
    rng = np.random.default_rng(3)
    # magnitudes 1e-20 .. 1e20 of both signs: a plain running sum loses most of them
    values = rng.standard_normal(5_000) * 10.0 ** rng.integers(-20, 21, 5_000)
    want = math.fsum(values.tolist())
    # the exact sum is a multiple of the smallest value's ulp; each part held is below half an
    # ulp of the one before (53 bits down) and at least that ulp: so this many at most
    most = 1 + math.log2(abs(want) / math.ulp(float(np.abs(values).min()))) / 53
    for cuts in ([], [1], [7, 1_000, 1_001, 4_999], list(range(0, 5_000, 97))):
        s = ExactSum()
        for part in np.split(values, cuts):
            s.add(part)
        assert s.value() == want
        assert len(s.parts) <= most  # what is held stays small, whatever the count
    assert float(np.sum(values)) != want  # NumPy's pairwise sum differs: the test can tell


def test_exact_sums_of_values_that_are_not_finite_are_numpys():
    for chunks in ([[1.0, math.inf], [2.0]], [[math.inf], [-math.inf]], [[math.nan, 1.0]],
                   [[1e308], [1e308]]):
        s = ExactSum()
        for c in chunks:
            s.add(np.array(c))
        with np.errstate(over="ignore", invalid="ignore"):
            want = float(np.sum(np.concatenate([np.array(c) for c in chunks])))
        got = s.value()
        assert got == want or (math.isnan(got) and math.isnan(want)), (chunks, got, want)


def test_failed_cases_are_the_first_ones_with_a_count_of_the_rest(capsys):
    from support import run_navrl

    code, out, err = run_navrl(["eval", TINY, *CASES, "--episodes", "400", "--json"], capsys)
    assert code == 0, err
    s = json.loads(out)
    failed = s["collision_count"] + s["timeout_count"]
    assert failed > FAILED_LISTED  # the goal policy on tiny with 5 steps fails nearly all
    assert len(s["failed_cases"]) == FAILED_LISTED
    assert s["failed_cases_omitted"] == failed - FAILED_LISTED
    assert s["failed_cases"] == sorted(s["failed_cases"])
    assert s["failed_cases"][-1] < 400
