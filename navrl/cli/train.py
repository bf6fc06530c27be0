"""`navrl train`: a training run with its progress display and final report."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import click

from navrl.cli.app import CONTEXT, WEIGHTS_NAMES, WORLD_NAMES, cli, example
from navrl.cli.common import (
    StopFlag,
    console,
    not_empty,
    print_table,
    profile_option,
    resolve_world,
    resumed_world,
    weights_file,
)
from navrl.world.schema import World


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
AUTO_SHARDED_WORLDS = 2048  # --sim-processes defaults to 2 from this many worlds on
PLAIN_MARKS = 40  # a plain progress line every 1/40 of the budget ...
PLAIN_EVERY_S = 30.0  # ... and at least every 30 s (a 10 M-episode run's 1/40 takes hours)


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
    else plain lines for a log: one per 1/PLAIN_MARKS of the budget, one per validation,
    and one whenever ``every_s`` seconds have passed since the last (so a long run's log
    shows it is alive), each a whole line."""

    def __init__(self, quiet: bool, every_s: float = PLAIN_EVERY_S, clock=time.monotonic):
        self.quiet = quiet
        self.live = None
        self.next_mark = 0.0
        self.validations = 0
        self.every_s, self.clock = every_s, clock
        self.last_line_at = clock()
        if not quiet and sys.stderr.isatty():
            from rich.live import Live
            from rich.text import Text

            self.live = Live(Text("starting ..."), console=console(stderr=True),
                             refresh_per_second=8, transient=True)

    def __call__(self, p) -> None:
        if self.quiet:
            return
        if self.live is not None:
            from rich.text import Text

            self.live.update(Text(_progress_line(p)))
            return
        now = self.clock()
        if p.fraction >= self.next_mark or len(p.validation) > self.validations \
                or p.fraction >= 1.0 or now - self.last_line_at >= self.every_s:
            click.echo(_progress_line(p), err=True)
            while self.next_mark <= p.fraction:
                self.next_mark += 1 / PLAIN_MARKS
            self.validations = len(p.validation)
            self.last_line_at = now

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
    "navrl train a --profile dqn --worlds 4096 --steps 20000000 --sim-processes 2 "
    "--out runs/a-dqn-4k",
    "navrl train --out runs/a --resume",
    "navrl train b --init a-paper --out runs/b"))
@click.argument("world_file", metavar="[WORLD]", type=click.Path(), required=False,
                shell_complete=WORLD_NAMES)
@click.option("--episodes", type=int,
              help="Training episodes (default: the world's train.episodes).")
@click.option("--steps", type=int, help="Training budget in env steps (one world stepped once is "
              "one step), instead of episodes.")
@click.option("--seed", type=int, help="Run seed (default: the world's train.seed).")
@click.option("--out", "out_dir", type=click.Path(), callback=not_empty,
              help="Run folder (default: runs/<world>, numbered -2, -3 ... when it exists).")
@profile_option("Preset applied over the world file (default: none, the file as written).")
@click.option("--learner", metavar="NAME", callback=not_empty,
              help="The learner (train.profile): paper, dqn, navigator or one a --plugin "
              "module registers (navrl.run.learners); set after --profile and --set.")
@click.option("--worlds", type=int, help="Worlds stepped at once, all feeding one network.")
@click.option("--resume", is_flag=True, help="Continue the run in --out from its checkpoint.")
@click.option("--force", is_flag=True, help="Overwrite an existing run folder.")
@click.option("--init", "init_weights", metavar="WEIGHTS",
              shell_complete=WEIGHTS_NAMES, callback=not_empty,
              help="Start from these weights (a file or a bundled name).")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="Override any config field, e.g. --set agent.hidden=64 (repeatable).")
@click.option("--checkpoint-every", type=int, help="Episodes between checkpoints.")
@click.option("--validate-in-background/--validate-in-line", "background", default=None,
              help="The navigator's and the crowd learner's validations in a second process "
              "while training goes on, "
              "or in line (the same files either way; default: in the background when this "
              "process may use two or more cores).")
@click.option("--sim-processes", type=click.IntRange(1, 64), metavar="N",
              help="Processes the worlds are stepped in: this one and N - 1 workers (the "
              "same files for any N; default, when this process may use two or more cores: "
              f"2 from {AUTO_SHARDED_WORLDS:,} worlds, and 2 for the navigator, whose groups "
              "of worlds are dealt out to them; else 1).")
@click.option("--progress-every", "progress_every", type=click.FloatRange(0, min_open=True),
              default=PLAIN_EVERY_S, show_default=True, metavar="SECONDS",
              help="When stderr is not a terminal: seconds between plain progress lines "
              f"(there is also one every 1/{PLAIN_MARKS} of the budget and one per "
              "validation).")
@click.option("--quiet", "-q", is_flag=True, help="No progress display, no chart.")
def train(world_file: str, episodes: int | None, steps: int | None, seed: int | None,
          out_dir: str | None, profile: str | None, learner: str | None, worlds: int | None,
          resume: bool,
          force: bool, init_weights: str | None, sets: tuple[str, ...],
          checkpoint_every: int | None, background: bool | None, sim_processes: int | None,
          progress_every: float, quiet: bool) -> None:
    """Train the Q-network on WORLD and write a run folder.

    --resume continues the run in --out with the settings it was started with (WORLD and
    options may be left out; any given must agree with them). The folder gets weights.npz,
    episodes.csv (one row per episode, every reward term), config.yaml (the resolved
    settings), summary.json and checkpoint.npz; with train.validate_every also
    validation.csv and best.npz. Ctrl-C or SIGTERM saves a checkpoint; --resume continues it
    to the same result as an uninterrupted run. On the bundled world a, the defaults are the
    paper's protocol: 400 episodes, mission A then B.
    """
    from navrl.memory import tune_malloc
    from navrl.run.folderlock import claim_folder
    from navrl.run.rundir import removed_if_left_empty, tidy_folder
    from navrl.run.train import next_free_dir

    _refuse_contradictions(episodes, steps, resume, force, init_weights)
    tune_malloc()
    options = {"episodes": episodes, "steps": steps, "seed": seed, "worlds": worlds,
               "checkpoint_every": checkpoint_every}
    if learner is not None:  # the last of the --set overrides
        sets = (*sets, f"train.profile={learner}")
    if resume:
        if out_dir is None and world_file is None:
            raise click.UsageError("--resume needs --out RUN (or WORLD, for runs/<world>)")
        out = Path(out_dir) if out_dir else Path("runs") / Path(world_file).stem
        tidy_folder(out)  # a killed --force run's previous run goes back before it is read
        world = resumed_world(out, world_file, sets, profile, options)
        created = False
    else:
        if world_file is None:
            raise click.UsageError("missing argument WORLD")
        world = resolve_world(world_file, sets, profile=profile, **options)
        # made here by one mkdir, or there already: only a folder this process made is
        # removed again when the run is refused (never a folder another run is using)
        out = Path(out_dir) if out_dir else next_free_dir(Path("runs") / Path(world_file).stem)
        created = claim_folder(out) if out_dir else True
    with removed_if_left_empty(out, created):
        _start(world, out, resume, force, init_weights, quiet, background, sim_processes,
               progress_every)


def _refuse_contradictions(episodes: int | None, steps: int | None, resume: bool,
                           force: bool, init_weights: str | None) -> None:
    """Options that cannot hold together, refused before anything is read or created."""
    if episodes is not None and steps is not None:
        raise click.UsageError("give --episodes or --steps, not both (the budget is one of "
                               "them)")
    if resume and force:
        raise click.UsageError("--resume continues the run in --out and --force replaces it: "
                               "give one of them")
    if resume and init_weights is not None:
        raise click.UsageError("--resume continues from the run's checkpoint, not from --init "
                               "weights: give one of them")


def _sim_processes(asked: int | None, worlds: int | None) -> int:
    """--sim-processes, checked against the worlds; by default 2 where it pays: from
    AUTO_SHARDED_WORLDS worlds on (below, the per-step cost that does not shrink with the
    worlds eats the gain: benchmarks/train_speed.py --sim-processes 1,2), and always for a
    learner that makes its own worlds (``worlds`` None: the navigator's groups of worlds each
    cost a step's whole overhead, so splitting them pays at any size)."""
    from navrl.engine.shards import can_fork, usable_cores

    if asked is None:
        pays = worlds is None or worlds >= AUTO_SHARDED_WORLDS
        return 2 if pays and usable_cores() >= 2 and can_fork() else 1
    if worlds is not None and asked > worlds:
        raise click.BadParameter(f"{asked} processes for {worlds} worlds: at most one process "
                                 "per world", param_hint="--sim-processes")
    if asked > 1 and not can_fork():
        raise click.BadParameter("worlds stepped in several processes need the fork start "
                                 "method (Linux, macOS); use 1", param_hint="--sim-processes")
    return asked


def _start(world: World, out: Path, resume: bool, force: bool, init_weights: str | None,
           quiet: bool, background: bool | None, sim_processes: int | None,
           progress_every: float = PLAIN_EVERY_S) -> None:
    """Check what a run needs and what its learner can do, then train and report."""
    from navrl.engine.footprint import check_worlds_fit
    from navrl.run.learners import RunOptions, learner, start_run

    entry = learner(world.train.profile)
    name = entry.name
    why = entry.refusal(RunOptions(
        resume=resume, init_weights=Path(init_weights) if init_weights else None,
        sim_processes=sim_processes or 1))
    if why is not None:
        raise click.UsageError(why)
    if not entry.own_worlds:  # a learner that makes its own worlds bounds them itself
        check_worlds_fit(world, world.train.worlds, "--worlds")
    if entry.background_validation and background is None:
        from navrl.engine.shards import usable_cores

        background = usable_cores() >= 2
    stop = StopFlag()
    stop.install()
    display = _TrainDisplay(quiet, progress_every)
    run = start_run(world, out, RunOptions(
        resume=resume, force=force,
        init_weights=weights_file(init_weights) if init_weights else None,
        callback=display, should_stop=stop,
        sim_processes=_sim_processes(sim_processes,
                                     None if entry.own_worlds else world.train.worlds)
        if entry.sim_processes else 1,
        background=bool(background)))
    with display:
        result = run.run()
    if result.interrupted:
        if entry.resumable:
            done = (f"{len(result.rows)} episodes" if result.rows
                    else f"{result.env_steps:,} env steps")
            click.echo(f"interrupted by {stop.signal} after {done}: checkpoint saved in {out}",
                       err=True)
            click.echo(f"resume with: navrl train --out {out} --resume", err=True)
        else:
            click.echo(f"interrupted by {stop.signal} after {result.env_steps:,} env steps; a "
                       f"{name} run cannot be resumed (best.npz, if any, is in {out})",
                       err=True)
        sys.exit(130)
    if result.rows:
        _train_report(result, world, quiet)
    else:
        _steps_report(result, out, quiet)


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
        print_table(table)
    click.echo(f"wrote {result.out_dir}/weights.npz, episodes.csv, summary.json")


def _steps_report(result, out: Path, quiet: bool) -> None:
    """The report of a run that logs no episodes (the navigator's): env steps, time, the
    best validation, and the files in the run folder."""
    summary = json.loads((out / "summary.json").read_text())
    if not quiet:
        best = summary.get("best_validation")
        click.echo(f"env steps {result.env_steps:,} in {result.elapsed_s:.1f} s"
                   + (f"; best validation success {100 * best['success_rate']:.1f}% "
                      f"(collisions {100 * best['collision_rate']:.1f}%)" if best else ""))
    files = sorted(p.name for p in out.iterdir() if p.is_file()
                   and p.name not in ("config.yaml", "timing.json", "lock"))
    click.echo(f"wrote {out}/" + ", ".join(files))
