"""The shield's escape preference everywhere, or only near what may move
(``navigator.escape_prefer_range``), on validation draws alone: the three navigator seeds of
studies/maps_table.py, each network as trained and the same network with the range set.

    python studies/escape_range.py            # writes its part of docs/results.md
    python studies/escape_range.py --print    # prints it instead

Validation only: a.yaml's two missions and the validation worlds (worlds/validation/) on case
seed 5000, and BARN-like draws 5000-5059 (``studies/barn_worlds.py``, case seed 0). No report
seed (6000) and no held-out world is read here, so that a setting chosen from this table can
then be reported on them.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor

from maps_table import ESCAPE_RANGE, VARIANTS, escape_variant, networks
from study_common import ROOT, pct, section_main

from navrl.agent.registry import make_policy
from navrl.cli.common import policy_world
from navrl.errors import NavrlError
from navrl.run.evaluate import evaluate
from navrl.spaces import COLLISION, SUCCESS

BEGIN = "<!-- escape-range: written by studies/escape_range.py -->"
END = "<!-- /escape-range -->"
CASE_SEED = 5000
BARN_DRAWS = range(5000, 5060)
CASES = 300  # a.yaml, a mission
WORLD_CASES = 100  # a validation world, over its missions
SETS = [("a.yaml A", "worlds/a.yaml", "A", CASES), ("a.yaml B", "worlds/a.yaml", "B", CASES)] + [
    (name, f"worlds/validation/{name}.yaml", None, WORLD_CASES)
    for name in ("doors18", "rooms20", "stubs14")]


def rates(world_file: str, mission: str | None, cases: int, seed: int, weights: str
          ) -> tuple[int, int, int]:
    """(successes, collisions, cases) of the learned policy on ``cases`` cases."""
    world = policy_world(world_file, (), None, weights, ["learned"])
    rec = evaluate(world, make_policy("learned", world, weights), cases, seed,
                   mission=mission).records
    return int((rec.outcome == SUCCESS).sum()), int((rec.outcome == COLLISION).sum()), cases


def barn(files: list[str], weights: str) -> tuple[int, int, int]:
    """(successes, collisions, crossable worlds) of one case each on the BARN draws."""
    s = c = n = 0
    for f in files:
        try:
            got, col, _ = rates(f, None, 1, 0, weights)
        except NavrlError:  # no way across for the robot: counted apart, as barn_table does
            continue
        s, c, n = s + got, c + col, n + 1
    return s, c, n


def section() -> str:
    folder = VARIANTS / "barn-validation"
    first, last = BARN_DRAWS[0], BARN_DRAWS[-1]
    subprocess.run([sys.executable, str(ROOT / "studies" / "barn_worlds.py"), str(folder),
                    "--seeds", f"{first}-{last}"], check=True, capture_output=True)
    files = [str(folder / f"barn{s:04d}.yaml") for s in BARN_DRAWS]
    nets = networks()
    runs = {(seed, label): w for seed, plain in nets.items()
            for label, w in (("as trained", plain),
                             (f"range {ESCAPE_RANGE:g} m", escape_variant(plain, seed)))}
    jobs = {}
    with ProcessPoolExecutor(2) as pool:  # one evaluation a core
        for (seed, label), w in runs.items():
            for name, world, mission, cases in SETS:
                jobs[seed, label, name] = pool.submit(rates, str(ROOT / world), mission, cases,
                                                      CASE_SEED, w)
            jobs[seed, label, "BARN"] = pool.submit(barn, files, w)
    columns = [name for name, *_ in SETS] + ["BARN"]
    lines = [BEGIN, "",
             f"validation draws (case seed {CASE_SEED}; BARN draws {first}-{last}, case seed "
             "0): success / collisions, mean over the seeds (worst seed's success)", "",
             "| shield | " + " | ".join(columns) + " |",
             "|---|" + "---|" * len(columns)]
    for label in dict.fromkeys(label for _, label in runs):
        cells = []
        for name in columns:
            got = [jobs[seed, label, name].result() for seed in nets]
            succ = [s / n for s, _, n in got]
            col = [c / n for _, c, n in got]
            cells.append(f"{pct(statistics.mean(succ))} / {pct(statistics.mean(col))} "
                         f"({pct(min(succ))})")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += ["", "    python studies/escape_range.py", "", END]
    return "\n".join(lines)


def main() -> None:
    section_main(__doc__, section, BEGIN, END, "escape-range")


if __name__ == "__main__":
    main()
