"""The navrl command line: each command parses, loads, calls one library function, presents it.

The only module that imports click (or rich). Errors a user can fix (``NavrlError``) become one
line ``error: <message>`` on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import os
import signal

# Ctrl-C while the modules below load (NumPy, click, rich: ~0.3 s) would print Python's
# traceback; nothing has been written yet, so leave quietly. Restored once they are loaded.
signal.signal(signal.SIGINT, lambda signum, frame: os._exit(130))

# The networks here are tiny: BLAS threads only contend (a busy 2-core machine made 2-thread
# OpenBLAS 30x slower in benchmarks/learner_speed.py). Set before NumPy is first imported.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import json  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import click  # noqa: E402
import numpy as np  # noqa: E402

from navrl import __version__  # noqa: E402
from navrl.errors import NavrlError  # noqa: E402
from navrl.world import bundled  # noqa: E402
from navrl.world.loader import load_world  # noqa: E402
from navrl.world.schema import World  # noqa: E402

signal.signal(signal.SIGINT, signal.default_int_handler)

CONTEXT = {"help_option_names": ["-h", "--help"], "max_content_width": 100}


def example(*lines: str) -> str:
    """A help epilog, so that --help ends with how to use the command."""
    return "\b\nExample:\n" + "\n".join(f"  {line}" for line in lines)


VERSION = (f"%(prog)s %(version)s (NumPy {np.__version__}, Python {platform.python_version()}"
           f" {platform.python_implementation()})")


@click.group(context_settings=CONTEXT, epilog=example(
    "navrl worlds",
    "navrl check a",
    "navrl train tiny --episodes 50",
    "navrl eval a --weights a-shaped --profile shaped --episodes 100"))
@click.version_option(__version__, "--version", "-V", message=VERSION)
def cli() -> None:
    """Neural-network Q-learning for a mobile robot among moving obstacles.

    WORLD is a world file or the name of a bundled world (a, b, tiny ...; `navrl worlds`
    lists them); --weights likewise takes a file or a bundled weights name (a-shaped ...).
    A path that exists always wins over a name. Shell completion (bash):
    eval "$(_NAVRL_COMPLETE=bash_source navrl)"; zsh and fish in README.md.
    """


def _complete_names(names):
    """Shell completion: the bundled names that start with what was typed, then files."""
    from click.shell_completion import CompletionItem

    def complete(ctx, param, incomplete: str):
        return [CompletionItem(n) for n in names() if n.startswith(incomplete)] + \
            [CompletionItem(incomplete, type="file")]
    return complete


WORLD_NAMES = _complete_names(bundled.world_names)
WEIGHTS_NAMES = _complete_names(bundled.weights_names)


def fail(message: str) -> None:
    """Print one error line to stderr (the format main() uses too)."""
    click.echo(f"error: {message}", err=True)


# --------------------------------------------------------------------------- check
def format_summary(s: dict[str, Any]) -> str:
    w, h = s["arena_m"]
    st, dyn = s["static_obstacles"], s["dynamic_obstacles"]
    lines = [
        f"{s['file']}: ok",
        f"  arena {w:g} x {h:g} m, {s['walls']} walls ({s['boundary_walls']} boundary)",
        f"  static obstacles: {st['cylinders'] + st['boxes']} "
        f"({st['cylinders']} cylinders, {st['boxes']} boxes)",
        f"  dynamic obstacles: {dyn['listed'] + dyn['random']} "
        f"({dyn['listed']} listed, {dyn['random']} random)",
    ]
    for m in s["missions"]:
        lines.append(f"  mission {m['name']}: {m['waypoints']} waypoints, optimal tour "
                     f"{m['optimal_length_m']:.2f} m, step cap {m['step_cap']}")
    return "\n".join(lines)


@cli.command(context_settings=CONTEXT,
             epilog=example("navrl check a b tiny", "navrl check --json a"))
@click.argument("worlds", nargs=-1, required=True, type=click.Path(),
                shell_complete=WORLD_NAMES)
@click.option("--json", "as_json", is_flag=True, help="One JSON object per file on stdout.")
@click.pass_context
def check(ctx: click.Context, worlds: tuple[str, ...], as_json: bool) -> None:
    """Validate world files and summarise each: obstacles, missions, optimal tour lengths.

    Exits 0 when every file is valid, 2 otherwise (one error line per bad file).
    """
    from navrl.run.catalog import world_summary

    bad = 0
    for path in worlds:
        try:
            summary = world_summary(load_world(bundled.world_path(path)))
        except NavrlError as exc:
            bad += 1
            fail(str(exc))
            if as_json:
                click.echo(json.dumps({"file": path, "valid": False, "error": str(exc)}))
            continue
        click.echo(json.dumps(summary) if as_json else format_summary(summary))
    if bad:
        ctx.exit(2)


# --------------------------------------------------------------------------- worlds
def format_catalog(c: dict[str, Any]) -> str:
    """`navrl worlds` as text: a line per bundled world and per bundled weights file."""
    lines = [f"bundled worlds ({c['folder']}):"]
    width = max([len(w["name"]) for w in c["worlds"]] + [len(w["name"]) for w in c["weights"]]
                + [4])
    for w in c["worlds"]:
        st, dyn = w["static_obstacles"], w["dynamic_obstacles"]
        tours = ", ".join(f"{m['name']} ({m['waypoints']} waypoint"
                          f"{'s' if m['waypoints'] != 1 else ''}, {m['optimal_length_m']:.1f} m)"
                          for m in w["missions"])
        aw, ah = w["arena_m"]
        lines.append(f"  {w['name']:<{width}}  {aw:g} x {ah:g} m, {w['walls']} walls, "
                     f"{st['cylinders'] + st['boxes']} static + "
                     f"{dyn['listed'] + dyn['random']} moving obstacles; missions: {tours}")
    lines.append(f"bundled weights ({Path(c['folder']) / 'weights'}):")
    if not c["weights"]:
        lines.append("  none")
    for w in c["weights"]:
        if "error" in w:
            lines.append(f"  {w['name']:<{width}}  unreadable: {w['error']}")
            continue
        profile = f", --profile {w['profile']}" if w["profile"] else ""
        lines.append(f"  {w['name']:<{width}}  trained on {w['trained_on']} (seed {w['seed']}"
                     f"{profile}): encoding {w['encoding']}, hidden {w['hidden']} "
                     f"{w['activation']}")
    example_weights = next((w for w in c["weights"] if "error" not in w), None)
    if example_weights:
        profile = f" --profile {example_weights['profile']}" if example_weights["profile"] else ""
        lines.append(f"use a name for WORLD or --weights, e.g. navrl eval "
                     f"{example_weights['trained_on']} --weights {example_weights['name']}"
                     f"{profile}")
    return "\n".join(lines)


@cli.command(context_settings=CONTEXT, epilog=example("navrl worlds", "navrl worlds --json"))
@click.option("--json", "as_json", is_flag=True, help="One JSON object: folder, worlds, weights.")
def worlds(as_json: bool) -> None:
    """List the bundled worlds (size, obstacles, missions and optimal tour lengths) and the
    bundled weights (what their metadata says: the preset and world they were trained with,
    state encoding, hidden size). Their names work wherever WORLD or --weights is asked for."""
    from navrl.run.catalog import catalog

    c = catalog()
    click.echo(json.dumps(c, allow_nan=False) if as_json else format_catalog(c))


# --------------------------------------------------------------------------- train
def resolve_world(path: str, sets: tuple[str, ...] = (), profile: str | None = None,
                  **train: Any) -> World:
    """World file (or bundled name) < preset (--profile, only when given) < --set < explicit
    train flags, all validated alike."""
    from navrl.world.loader import apply_overrides
    from navrl.world.profiles import apply_preset

    world = load_world(bundled.world_path(path))
    extra = list(sets) + [f"train.{k}={v}" for k, v in train.items() if v is not None]
    return apply_overrides(world, extra) if profile is None else \
        apply_preset(world, profile, extra)


def resumed_world(out, world_file: str | None, sets: tuple[str, ...], profile: str | None,
                  options: dict[str, Any]) -> World:
    """The world of the run in ``out`` (its config.yaml), with whatever WORLD, --profile,
    --set and options were given applied over it: the trainer refuses any that differ."""
    from navrl.run.rundir import RunDir
    from navrl.world.loader import apply_overrides
    from navrl.world.profiles import apply_preset

    stored = RunDir(out).stored_world()
    base = load_world(bundled.world_path(world_file)) if world_file else stored
    extra = list(sets) + [f"train.{k}={v}" for k, v in options.items() if v is not None]
    if world_file is None and profile is None:
        return apply_overrides(base, extra) if extra else stored
    return apply_overrides(base, extra) if profile is None else apply_preset(base, profile, extra)


def policy_world(world_file: str, sets: tuple[str, ...], profile: str | None,
                 weights: str | None, policies: list[str]) -> World:
    """The world a policy runs on: as resolve_world, then, when a learned policy runs, the
    settings its weights carry (sensors, encoding, Safe-State move ...) applied over it; a
    --profile or --set that contradicts them is refused."""
    world = resolve_world(world_file, sets, profile)
    if weights is None or "learned" not in policies:
        return world
    from navrl.agent.settings import apply_weights_settings
    from navrl.agent.weights import load_weights
    from navrl.world.profiles import PRESETS

    _, meta = load_weights(weights)
    explicit = [s.partition("=")[0].strip() for s in
                (list(PRESETS[profile][1]) if profile else []) + list(sets)]
    return apply_weights_settings(world, meta, weights, explicit)


def _profile_option(what: str):
    from navrl.world.profiles import PRESETS

    return click.option("--profile", type=click.Choice(list(PRESETS)), help=what + " " + "; ".join(
        f"{k}: {v[0]}" for k, v in PRESETS.items()) + ".")


class _StopFlag:
    """Set by SIGINT / SIGTERM; the training loop finishes its step, checkpoints and returns."""

    def __init__(self) -> None:
        self.signal: str | None = None

    def __call__(self) -> bool:
        return self.signal is not None

    def install(self) -> None:
        import signal

        def handler(signum, frame):  # noqa: ARG001
            if self.signal is not None:  # a second Ctrl-C: stop now
                raise KeyboardInterrupt
            self.signal = signal.Signals(signum).name

        signal.signal(signal.SIGINT, handler)
        signal.signal(signal.SIGTERM, handler)


def _count(n: float) -> str:
    """1,234 / 12.3k / 4.56M: a count short enough for a progress line."""
    if n >= 10_000_000:
        return f"{n / 1e6:.1f}M"
    if n >= 1_000_000:
        return f"{n / 1e6:.2f}M"
    if n >= 100_000:
        return f"{n / 1e3:.0f}k"
    return f"{n:,.0f}"


def _duration(s: float) -> str:
    if s != s or s == float("inf"):
        return "?"
    s = int(round(s))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else \
        f"{s // 60}m{s % 60:02d}s" if s >= 60 else f"{s}s"


SPARK = "▁▂▃▄▅▆▇█"


def _spark(values: list[float]) -> str:
    """Success rates in [0, 1] as a bar per value."""
    return "".join(SPARK[min(len(SPARK) - 1, int(v * len(SPARK)))] for v in values)


def _progress_line(p) -> str:
    """One line: budget done with ETA, speed, recent rates, loss, exploration, validation."""
    if p.env_steps_total:
        done = f"steps {_count(p.env_steps)}/{_count(p.env_steps_total)}"
    else:
        done = f"episode {p.episodes_done}/{p.episodes_total}"
    parts = [f"{done} ({100 * p.fraction:3.0f}%)", f"ETA {_duration(p.eta_s)}",
             f"{p.steps_per_s:,.0f} steps/s"]
    if p.last is not None:
        if not p.env_steps_total:
            parts.append(f"[{p.last['mission']}] {p.last['outcome']:<9} reward "
                         f"{p.last['total_reward']:8.2f} waypoints "
                         f"{p.last['waypoints_reached']}/{p.last['waypoints_total']}")
        else:
            parts.append(f"episodes {p.episodes_done:,}")
        parts.append(f"success/collision(last {p.window}) {100 * p.success_rate:5.1f}%/"
                     f"{100 * p.collision_rate:5.1f}%")
    parts.append(f"explore {p.explore:.3f}  loss {p.mean_loss:.4f}")
    if p.replay_ratio is not None:
        parts.append(f"replay ratio {p.replay_ratio:.2f}")
    if p.validation:
        steps, success = p.validation[-1]
        parts.append(f"validation {_spark([v for _, v in p.validation[-20:]])} "
                     f"{100 * success:.1f}% @ {_count(steps)}")
    return "  ".join(parts)


class _TrainDisplay:
    """The progress of a run: a live line on a terminal (redrawn at most 8 times a second),
    else one line per 1/40 of the budget and one per validation."""

    def __init__(self, quiet: bool):
        self.quiet = quiet
        self.live = None
        self.next_mark = 0.0
        self.validations = 0
        if not quiet and sys.stderr.isatty():
            from rich.live import Live
            from rich.text import Text

            self.live = Live(Text("starting ..."), console=_console(stderr=True),
                             refresh_per_second=8, transient=True)

    def __call__(self, p) -> None:
        if self.quiet:
            return
        if self.live is not None:
            from rich.text import Text

            self.live.update(Text(_progress_line(p)))
        elif p.fraction >= self.next_mark or len(p.validation) > self.validations \
                or p.fraction >= 1.0:
            click.echo(_progress_line(p), err=True)
            while self.next_mark <= p.fraction:
                self.next_mark += 1 / 40
            self.validations = len(p.validation)

    def __enter__(self):
        if self.live is not None:
            self.live.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        if self.live is not None:
            self.live.__exit__(*exc)


@cli.command(context_settings=CONTEXT, epilog=example(
    "navrl train a --out runs/a",
    "navrl train tiny --episodes 200 --seed 3 --out runs/tiny",
    "navrl train a --profile shaped --out runs/a-shaped",
    "navrl train a --profile dqn --worlds 64 --steps 2000000 --set agent.hidden=64 "
    "--out runs/a-dqn",
    "navrl train --out runs/a --resume",
    "navrl train b --init a-paper --out runs/b"))
@click.argument("world_file", metavar="[WORLD]", type=click.Path(), required=False,
                shell_complete=WORLD_NAMES)
@click.option("--episodes", type=int, help="Training episodes (default: the world's train.episodes).")
@click.option("--steps", type=int, help="Training budget in env steps (one world stepped once is "
              "one step), instead of episodes.")
@click.option("--seed", type=int, help="Run seed (default: the world's train.seed).")
@click.option("--out", "out_dir", type=click.Path(), help="Run folder (default: runs/<world>, "
              "numbered -2, -3 ... when it exists).")
@_profile_option("Preset applied over the world file (default: none, the file as written).")
@click.option("--worlds", type=int, help="Worlds stepped at once, all feeding one network.")
@click.option("--resume", is_flag=True, help="Continue the run in --out from its checkpoint.")
@click.option("--force", is_flag=True, help="Overwrite an existing run folder.")
@click.option("--init", "init_weights", metavar="WEIGHTS",
              shell_complete=WEIGHTS_NAMES,
              help="Start from these weights (a file or a bundled name).")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="Override any config field, e.g. --set agent.hidden=64 (repeatable).")
@click.option("--checkpoint-every", type=int, help="Episodes between checkpoints.")
@click.option("--quiet", "-q", is_flag=True, help="No progress display, no chart.")
def train(world_file: str, episodes: int | None, steps: int | None, seed: int | None,
          out_dir: str | None, profile: str | None, worlds: int | None, resume: bool,
          force: bool, init_weights: str | None, sets: tuple[str, ...],
          checkpoint_every: int | None, quiet: bool) -> None:
    """Train the Q-network on WORLD and write a run folder.

    --resume continues the run in --out with the settings it was started with (WORLD and
    options may be left out; any given must agree with them). The folder gets weights.npz, episodes.csv (one row per episode, every reward term),
    config.yaml (the resolved settings), summary.json and checkpoint.npz; with
    train.validate_every also validation.csv and best.npz. Ctrl-C or SIGTERM saves a
    checkpoint; --resume continues it to the same result as an uninterrupted run. On
    the bundled world a the defaults are the paper's protocol: 400 episodes, mission A then B.
    """
    from navrl.memory import tune_malloc
    from navrl.run.train import Trainer, next_free_dir

    tune_malloc()
    options = {"episodes": episodes, "steps": steps, "seed": seed, "worlds": worlds,
               "checkpoint_every": checkpoint_every}
    if resume:
        if out_dir is None and world_file is None:
            raise click.UsageError("--resume needs --out RUN (or WORLD, for runs/<world>)")
        out = Path(out_dir) if out_dir else Path("runs") / Path(world_file).stem
        world = resumed_world(out, world_file, sets, profile, options)
    else:
        if world_file is None:
            raise click.UsageError("missing argument WORLD")
        world = resolve_world(world_file, sets, profile=profile, **options)
        out = Path(out_dir) if out_dir else next_free_dir(Path("runs") / Path(world_file).stem)
    stop = _StopFlag()
    stop.install()
    display = _TrainDisplay(quiet)
    trainer = Trainer(world, out, resume=resume, force=force,
                      init_weights=bundled.weights_path(init_weights) if init_weights else None,
                      callback=display, should_stop=stop)
    with display:
        result = trainer.run()
    if result.interrupted:
        click.echo(f"interrupted by {stop.signal} after {len(result.rows)} episodes: checkpoint "
                   f"saved in {out}", err=True)
        click.echo(f"resume with: navrl train --out {out} --resume", err=True)
        sys.exit(130)
    _train_report(result, world, quiet)


def _console(stderr: bool = False):
    from rich.console import Console

    return Console(stderr=stderr, highlight=False)


def _train_report(result, world: World, quiet: bool) -> None:
    from navrl.run.chart import reward_chart
    from navrl.run.train import summarize

    s = summarize(result.rows)
    rows = sorted(result.rows, key=lambda r: r["episode"])
    if not quiet:
        rewards = [r["total_reward"] for r in rows]
        click.echo(reward_chart(rewards, title="total reward"))
        segments = []
        for m, slope in s.get("trend_slope_by_mission", {}).items():
            ep = [r["episode"] for r in rows if r["mission"] == m]
            segments.append(f"episodes {ep[0]}-{ep[-1]} (mission {m}): slope {slope:+.4f}")
        click.echo(f"trend slope, episodes 1-{len(rows)}: {s['trend_slope']:+.4f} per episode"
                   + ("; " + "; ".join(segments) if segments else ""))
        from rich.table import Table

        table = Table(title=f"navrl train {world.source}", show_header=False)
        table.add_column("measure")
        table.add_column("value", justify="right")
        for name, value in (
                ("episodes", str(s["episodes"])),
                ("success / collision / timeout",
                 f"{100 * s['success_rate']:.1f}% / {100 * s['collision_rate']:.1f}% / "
                 f"{100 * s['timeout_rate']:.1f}%"),
                ("mean total reward", f"{s['mean_total_reward']:.2f}"),
                ("mean waypoints reached", f"{s['mean_waypoints_reached']:.2f}"),
                ("env steps", f"{result.env_steps:,}"),
                ("wall time", f"{result.elapsed_s:.1f} s")):
            table.add_row(name, value)
        _console().print(table)
    click.echo(f"wrote {result.out_dir}/weights.npz, episodes.csv, summary.json")


# --------------------------------------------------------------------------- eval
def _eval_progress(policy: str):
    """A progress callback for evaluate: a live line on a terminal, nothing otherwise."""
    if not sys.stderr.isatty():
        return None, None
    from rich.live import Live
    from rich.text import Text

    display = Live(Text(f"{policy}: starting ..."), console=_console(stderr=True),
                   refresh_per_second=8, transient=True)

    def callback(done: int, total: int) -> None:
        display.update(Text(f"{policy}: {done}/{total} cases"))

    return display, callback


def _pct_ci(s: dict, name: str) -> str:
    lo, hi = s[f"{name}_ci95"]
    return f"{100 * s[f'{name}_rate']:.1f}% [{100 * lo:.1f}, {100 * hi:.1f}]"


def _opt(value, fmt: str) -> str:
    return "-" if value is None else format(value, fmt)


def _eval_table(summaries: list[dict], title: str):
    from rich.table import Table

    table = Table(title=title, show_header=True)
    for col in ("policy", "success [95% CI]", "collision [95% CI]", "timeout", "SPL",
                "path/opt", "steps (succ.)", "waypoints", "min clear", "near-miss",
                "mean reward", "failed cases"):
        table.add_column(col, justify="left" if col in ("policy", "failed cases") else "right")
    for s in summaries:
        failed = s["failed_cases"]
        shown = " ".join(str(c) for c in failed[:4]) + (" ..." if len(failed) > 4 else "")
        table.add_row(s["policy"], _pct_ci(s, "success"), _pct_ci(s, "collision"),
                      f"{100 * s['timeout_rate']:.1f}%", f"{s['spl']:.3f}",
                      _opt(s["path_over_optimal"], ".3f"), _opt(s["mean_steps_success"], ".1f"),
                      f"{s['mean_waypoints_reached']:.2f}/{s['mean_waypoints_total']:.0f}",
                      f"{s['min_clearance']:.2f} m", f"{100 * s['near_miss_rate']:.1f}%",
                      f"{s['mean_total_reward']:.2f}",
                      f"{len(failed)}" + (f": {shown}" if failed else ""))
    return table


@cli.command("eval", context_settings=CONTEXT, epilog=example(
    "navrl eval a --weights a-shaped --profile shaped --policy learned "
    "--policy potential-field --episodes 200 --csv eval.csv",
    "navrl eval a --weights a-paper --episodes 200 --json",
    "navrl eval a --episodes 100 --mission B"))
@click.argument("world_file", metavar="WORLD", type=click.Path(),
                shell_complete=WORLD_NAMES)
@click.option("--weights", metavar="WEIGHTS", shell_complete=WEIGHTS_NAMES,
              help="Weights for the learned policy: a file "
              "(runs/a/weights.npz) or a bundled name (a-shaped).")
@click.option("--policy", "policies", multiple=True, metavar="NAME",
              help="learned, random, goal or potential-field (repeatable: one table row each, "
                   "same cases). Default: learned with --weights, else the three baselines.")
@click.option("--episodes", type=click.IntRange(1, 10_000_000), default=100, show_default=True,
              help="Cases 0..N-1.")
@click.option("--seed", type=click.IntRange(0), default=0, show_default=True,
              help="Case i depends on (seed, i) alone.")
@click.option("--mission", help="Mission for every case (default: the world's train.schedule).")
@click.option("--worlds", type=click.IntRange(1, 65536), default=1000, show_default=True,
              help="Worlds stepped at once.")
@click.option("--json", "as_json", is_flag=True, help="One JSON object per policy on stdout.")
@click.option("--csv", "csv_path", type=click.Path(), help="Write one row per episode here.")
@_profile_option("A preset over the world file (weights bring their own settings).")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="Override any config field (repeatable), as for train.")
def eval_command(world_file: str, weights: str | None, policies: tuple[str, ...], episodes: int,
                 seed: int, mission: str | None, worlds: int, as_json: bool,
                 csv_path: str | None, profile: str | None, sets: tuple[str, ...]) -> None:
    """Evaluate policies on the same N cases of WORLD: success, collision and timeout rates
    with 95 % Wilson intervals, SPL, path over the optimal tour, clearance, near misses,
    reward and the failed case ids (replay one with `navrl render --case N`)."""
    from navrl.agent.policies import BASELINES, make_policy
    from navrl.atomic import atomic_write_text
    from navrl.run.evaluate import check_mission, csv_text, evaluate, summarize_eval

    weights = str(bundled.weights_path(weights)) if weights else None
    names = list(policies) or (["learned"] if weights else list(BASELINES))
    world = policy_world(world_file, sets, profile, weights, names)
    check_mission(world, mission)
    chosen = [make_policy(name, world, weights) for name in names]  # every check first
    results, summaries = [], []
    for name, policy in zip(names, chosen):
        display, callback = _eval_progress(name)
        if display is not None:
            with display:
                res = evaluate(world, policy, episodes, seed, worlds, mission, callback)
        else:
            res = evaluate(world, policy, episodes, seed, worlds, mission)
        res.policy = name
        results.append(res)
        summaries.append(summarize_eval(res))
    if as_json:
        for s in summaries:
            click.echo(json.dumps(s, allow_nan=False))
    else:
        from rich.console import Console

        title = (f"navrl eval {world_file}: {episodes} cases, seed {seed}, mission "
                 f"{mission or 'per train.schedule'}")
        # piped: wide enough that no column is cut (a terminal uses its own width)
        wide = None if sys.stdout.isatty() else 180
        Console(highlight=False, width=wide).print(_eval_table(summaries, title))
    if csv_path:
        atomic_write_text(csv_path, csv_text(results))
        click.echo(f"wrote {csv_path} ({episodes * len(results)} rows)", err=True)


# --------------------------------------------------------------------------- render
def _styled(frame):
    from rich.text import Text

    from navrl.run.render import STYLES

    text = Text()
    for i, line in enumerate(frame.header):
        text.append(line + "\n", style="bold" if i == 0 or frame.final else "")
    for j, row in enumerate(frame.rows):
        start = 0
        while start < len(row):  # one span per run of equally styled characters
            style = STYLES.get(row[start], "")
            end = start + 1
            while end < len(row) and STYLES.get(row[end], "") == style:
                end += 1
            text.append(row[start:end], style=style)
            start = end
        if j < len(frame.rows) - 1:
            text.append("\n")
    return text


PICTURE_SUFFIXES = (".png", ".gif")


@cli.command("render", context_settings=CONTEXT, epilog=example(
    "navrl render a --weights a-shaped --profile shaped --seed 2026 --mission A --case 3 "
    "--every 50",
    "navrl render a --policy potential-field --case 17 --every 10 --live",
    "navrl render a --weights a-shaped --profile shaped --case 3 --out case3.png",
    "navrl render a --policy potential-field --case 3 --every 20 --out case3.gif",
    "navrl render tiny --policy goal --out frames.txt"))
@click.argument("world_file", metavar="WORLD", type=click.Path(),
                shell_complete=WORLD_NAMES)
@click.option("--weights", metavar="WEIGHTS", shell_complete=WEIGHTS_NAMES,
              help="Weights (policy learned): a file or a "
              "bundled name.")
@click.option("--policy", metavar="NAME", help="learned, random, goal or potential-field "
              "(default: learned with --weights).")
@click.option("--seed", type=click.IntRange(0), default=0, show_default=True)
@click.option("--case", type=click.IntRange(0), default=0, show_default=True,
              help="Replay evaluation case N exactly (same --seed and --mission as eval).")
@click.option("--mission", help="Mission (default: the world's train.schedule).")
@click.option("--steps", type=click.IntRange(1), help="Stop after this many steps.")
@click.option("--every", type=click.IntRange(1), default=1, show_default=True,
              help="Show every K-th step (the start and the end are always shown); a GIF gets "
                   "one frame per shown step.")
@click.option("--width", type=click.IntRange(8, 1000), default=60, show_default=True)
@click.option("--height", type=click.IntRange(4, 1000), default=30, show_default=True)
@click.option("--plain", is_flag=True, help="Plain ASCII, no colour (also when piped).")
@click.option("--live", is_flag=True, help="Play the episode in place on the terminal "
              "(piped: frames one after another).")
@click.option("--delay", type=click.FloatRange(0), default=0.05, show_default=True,
              help="--live: seconds between frames.")
@click.option("--out", "out_path", type=click.Path(), help="Write to FILE: FILE.png the "
              "episode as one picture, FILE.gif an animation of the shown steps (both need "
              "navrl[plot]), any other name the plain text frames.")
@click.option("--fps", type=click.FloatRange(0.1, 100), default=10.0, show_default=True,
              help="--out FILE.gif: frames per second.")
@_profile_option("A preset over the world file (weights bring their own settings).")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="Override any config field (repeatable), as for train.")
def render_command(world_file: str, weights: str | None, policy: str | None, seed: int,
                   case: int, mission: str | None, steps: int | None, every: int, width: int,
                   height: int, plain: bool, live: bool, delay: float, out_path: str | None,
                   fps: float, profile: str | None, sets: tuple[str, ...]) -> None:
    """Draw an episode of WORLD as text frames: walls, boxes (X), cylinders (O), the robot (@)
    and its heading, the seven sensor readings (.), waypoints (1-9, a-z; current *) and the
    trail (,). The last frame says how the episode ended. With --out FILE.png or FILE.gif, a
    picture instead: obstacles with their tracks, the robot's path coloured by state class,
    numbered waypoints and the collision marked."""
    import time

    from navrl.agent.policies import make_policy
    from navrl.atomic import atomic_write_text
    from navrl.run.evaluate import check_mission
    from navrl.run.render import replay

    if policy is None:
        if weights is None:
            raise click.UsageError("give --weights PATH or --policy NAME")
        policy = "learned"
    weights = str(bundled.weights_path(weights)) if weights else None
    world = policy_world(world_file, sets, profile, weights, [policy])
    check_mission(world, mission)
    chosen = make_policy(policy, world, weights)
    if out_path and Path(out_path).suffix.lower() in PICTURE_SUFFIXES:
        from navrl.run import picture
        from navrl.run.plot import matplotlib_figure

        matplotlib_figure()  # a missing extra says so before the episode runs
        title = f"navrl render {world_file}: {policy}, seed {seed}, case {case}"
        episode = picture.record(world, chosen, seed, case, steps, every, mission, title)
        n = picture.save(episode, out_path, fps)
        click.echo(f"wrote {out_path} ({n} frame{'s' if n != 1 else ''}, {episode.steps} "
                   f"steps)", err=True)
        return
    frames = replay(world, chosen, seed, case, steps, every, mission, width, height)
    if out_path:
        texts = [f.text() for f in frames]
        atomic_write_text(out_path, "\n\n".join(texts) + "\n")
        click.echo(f"wrote {out_path} ({len(texts)} frames)", err=True)
        return
    tty = sys.stdout.isatty()
    colour = tty and not plain
    if live and tty:
        from rich.live import Live

        console = _console()
        with Live(console=console, auto_refresh=False) as display:
            for f in frames:
                display.update(_styled(f) if colour else f.text(), refresh=True)
                if not f.final:
                    time.sleep(delay)
        return
    console = _console() if colour else None
    for f in frames:
        if console is not None:
            console.print(_styled(f))
        else:
            click.echo(f.text())
        if not f.final:
            click.echo("")


# --------------------------------------------------------------------------- plot
@cli.command(context_settings=CONTEXT, epilog=example(
    "navrl plot runs/tiny --out tiny.png",
    "navrl plot runs/a runs/a-shaped --out a.png",
    "navrl plot runs/a --reward-only --out fig5.png"))
@click.argument("runs", metavar="RUN...", nargs=-1, required=True, type=click.Path())
@click.option("--out", "out_path", required=True, type=click.Path(),
              help="Picture file: .png (or .svg, .pdf by its suffix).")
@click.option("--window", type=click.IntRange(1), default=50, show_default=True,
              help="Episodes behind each point of the rolling success and collision rates.")
@click.option("--reward-only", is_flag=True,
              help="Only total reward per episode with its trend line (the paper's Fig. 5).")
def plot(runs: tuple[str, ...], out_path: str, window: int, reward_only: bool) -> None:
    """Draw the learning curves of run folders (navrl train's --out) as one picture: total
    reward per episode with its least-squares trend line, rolling success and collision rates,
    loss and exploration, and the greedy validation curve of runs that validated. Several runs
    are overlaid, the legend naming each one's seed and preset. Needs navrl[plot]."""
    from navrl.run import plot as plots

    plots.matplotlib_figure()  # a missing extra says so before anything is read
    read = [plots.read_run(r) for r in runs]
    plots.save(read, out_path, window, reward_only=reward_only)
    click.echo(f"wrote {out_path} ({len(read)} run{'s' if len(read) != 1 else ''})", err=True)


# --------------------------------------------------------------------------- sweep
def _mean_sd(g: dict, name: str, pct: bool = True) -> str:
    """A summary group's mean ± sd of ``name``, in percent or with 3 decimals."""
    mean, sd = g[f"{name}_mean"], g[f"{name}_sd"]
    if mean is None:
        return "-"
    fmt, scale = (".1f", 100) if pct else (".3f", 1)
    text = format(scale * mean, fmt) + ("" if sd is None else f" ± {format(scale * sd, fmt)}")
    return text + ("%" if pct else "")


def _sweep_table(groups: list[dict], title: str):
    from rich.table import Table

    table = Table(title=title, show_header=True)
    for col in ("variant", "world", "mission", "seeds", "success", "pooled [95% CI]",
                "collision", "timeout", "SPL", "worst seed", "train s"):
        table.add_column(col, justify="left" if col in ("variant", "world", "mission")
                         else "right")
    for g in groups:
        seeds = f"{g['ok']}/{g['trials']}" + (f" ({g['failed']} failed)" if g["failed"] else "")
        pooled = "-" if g["success_pooled"] is None else (
            f"{100 * g['success_pooled']:.1f}% [{100 * g['success_ci95_low']:.1f}, "
            f"{100 * g['success_ci95_high']:.1f}]")
        worst = "-" if g["worst_seed"] is None else \
            f"s{g['worst_seed']}: {100 * g['worst_success_rate']:.1f}%"
        train = "-" if g["train_s_mean"] is None else f"{g['train_s_mean']:.1f}"
        table.add_row(g["variant"], g["world"], g["mission"], seeds,
                      _mean_sd(g, "success_rate"), pooled, _mean_sd(g, "collision_rate"),
                      _mean_sd(g, "timeout_rate"), _mean_sd(g, "spl", pct=False), worst, train)
    return table


def _trial_line(p) -> str:
    rec, spec = p.record, p.spec
    name = spec.variant + (f" s{spec.seed}" if spec.seed is not None else "")
    if rec["status"] != "ok":
        return f"[{p.done}/{p.total}] {name}: failed: {rec['error']}"
    rates = "; ".join(f"{r['world']}/{r['mission']} success {100 * r['success_rate']:.1f}% "
                      f"collision {100 * r['collision_rate']:.1f}%" for r in rec["rows"])
    took = ", ".join(f"{k.removesuffix('_s')} {v:.1f} s" for k, v in rec["timing"].items())
    return f"[{p.done}/{p.total}] {name}: {rates} ({took})"


@cli.command("sweep", context_settings=CONTEXT, epilog=example(
    "navrl sweep smoke --out runs/smoke",
    "navrl sweep smoke --out runs/smoke-quick --episodes 20 --cases 50 --jobs 1"))
@click.argument("sweep_file", metavar="SWEEP")
@click.option("--out", "out_dir", type=click.Path(), help="Sweep folder (default: "
              "runs/<sweep name>); run again over it to skip the finished trials.")
@click.option("--jobs", type=click.IntRange(1, 4096), help="Trials at a time on this machine "
              "(default: its cores; 1 runs them in this process); with --ray local, the "
              "CPUs of the Ray runtime.")
@click.option("--ray", "ray_address", metavar="local|ADDRESS", help="Run the trials on Ray: "
              "'local' starts a Ray runtime here, an ADDRESS joins a running cluster ('auto': "
              "the one this machine is part of). Needs pip install 'navrl[ray]'.")
@click.option("--episodes", type=click.IntRange(1, 10_000_000), help="Training episodes per "
              "trial instead of the sweep file's budget (a quick look: other trials, other "
              "folders).")
@click.option("--steps", type=click.IntRange(1, 10**12), help="Training env steps per trial "
              "instead of the sweep file's budget.")
@click.option("--cases", type=click.IntRange(1, 1_000_000), help="Evaluation cases per mission "
              "instead of the sweep file's.")
@click.option("--retry-failed", is_flag=True, help="Run the failed trials again (by default "
              "a failed trial is finished, like one that succeeded).")
@click.option("--quiet", "-q", is_flag=True, help="No line per finished trial.")
def sweep_command(sweep_file: str, out_dir: str | None, jobs: int | None,
                  ray_address: str | None, episodes: int | None, steps: int | None,
                  cases: int | None, retry_failed: bool, quiet: bool) -> None:
    """Train and evaluate every trial of a sweep file (each variant with each seed, then the
    baselines) and summarise them per variant, eval world and mission. SWEEP is a file, or
    the name of one in the checkout's sweeps/ (smoke, paper).

    --out gets sweep.csv (one row per trial and eval world and mission), summary.csv and
    summary.json (mean ± sd over seeds, the worst seed, Wilson intervals over the pooled
    cases) and trials/<variant>-s<seed>-<hash>/, each trial's run folder. A second run over
    the same folder skips the finished trials; Ctrl-C keeps them. Exit code 1 when a trial
    failed (its row says why), 130 when interrupted. On a Ray cluster: `ray start --head` on
    one machine, `ray start --address=HEAD:6379` on the others, then `navrl sweep SWEEP --ray
    auto` on the head.
    """
    from pathlib import Path

    from navrl.run.sweep import run_sweep
    from navrl.run.sweepfile import load_sweep, sweep_path

    if episodes is not None and steps is not None:
        raise click.UsageError("give --episodes or --steps, not both")
    sweep = load_sweep(sweep_path(sweep_file)).with_budget(episodes, steps, cases)
    out = Path(out_dir) if out_dir else Path("runs") / Path(sweep_file).stem
    stop = _StopFlag()
    stop.install()
    result = run_sweep(sweep, out, jobs=jobs, ray=ray_address, retry_failed=retry_failed,
                       should_stop=stop,
                       progress=None if quiet else lambda p: click.echo(_trial_line(p),
                                                                          err=True))
    wide = None if sys.stdout.isatty() else 160
    from rich.console import Console

    Console(highlight=False, width=wide).print(_sweep_table(
        result.summary, f"navrl sweep {sweep_file}: {sweep.spec.eval.cases} cases per mission, "
                        f"case seed {sweep.spec.eval.seed}"))
    click.echo(f"{result.trials} trials: {result.ran} run now, {result.skipped} finished "
               f"before, {result.failed} failed, {result.unfinished} unfinished; wrote {out}/"
               "sweep.csv, summary.csv, summary.json", err=True)
    if result.interrupted:
        click.echo(f"interrupted by {stop.signal}: finished trials are kept; run the same "
                   "command again to continue", err=True)
        sys.exit(130)
    if result.unfinished:
        click.echo("some trials did not finish (their worker was lost); run the same command "
                   "again to retry them", err=True)
        sys.exit(1)
    if result.failed:
        sys.exit(1)


# --------------------------------------------------------------------------- entry point
def main(argv: list[str] | None = None) -> None:
    """Console entry point: run the click group, turning NavrlError into one line and exit 2."""
    try:
        code = cli.main(args=argv, prog_name="navrl", standalone_mode=False)
    except NavrlError as exc:
        fail(str(exc))
        sys.exit(2)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)
    except click.ClickException as exc:  # usage errors: click's own message, exit 2
        exc.show()
        sys.exit(exc.exit_code)
    except (KeyboardInterrupt, click.exceptions.Abort):
        # Ctrl-C before a run could save anything: nothing was written, leave quietly
        sys.exit(130)
    sys.exit(code if isinstance(code, int) else 0)


if __name__ == "__main__":
    main()
