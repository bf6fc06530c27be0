"""Learners by name (``train.profile``): the one place that maps a learner's name to the run
that trains it and what that run can do.

A learner that acts and learns one batched step at a time (``navrl.agent.learners.
StepLearner``, as the paper's and dqn's do) is registered with its factory and is trained by
the shared run loop (``navrl.run.train.Trainer``): checkpoints and resume, --init, validation
-> best.npz, the progress display, the summary, the run lock, any number of simulator
processes. A learner with a run of its own (the navigator's world mix, ``run/navtrain.py``)
registers that run and says which of these it lacks. Code outside this module asks for a
learner by name and never compares names itself (docs/design.md, "Adding a learner").
"""

from __future__ import annotations

import difflib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from navrl.agent.learners import LearnerFactory, dqn_learner, paper_learner, register_factory
from navrl.errors import NavrlError
from navrl.run.crowdtrain import CrowdTrainer
from navrl.run.navtrain import NavTrainer
from navrl.run.runloop import Progress, TrainResult
from navrl.run.train import Trainer
from navrl.world import learnernames
from navrl.world.schema import World


@dataclass(frozen=True)
class RunOptions:
    """How a run is started, whatever its learner (what it cannot do, ``LearnerEntry`` says
    and the command line refuses before a run is made)."""

    resume: bool = False
    force: bool = False
    init_weights: Path | None = None
    callback: Callable[[Progress], None] | None = None
    should_stop: Callable[[], bool] = lambda: False
    sim_processes: int = 1
    background: bool = False  # validations in a second process, where the run can


#: ``(world, out_dir, options) -> a run``; ``run.run()`` trains and returns a TrainResult
RunFactory = Callable[[World, Path, RunOptions], object]


def _shared_run(world: World, out: Path, o: RunOptions) -> Trainer:
    return Trainer(world, out, resume=o.resume, force=o.force, init_weights=o.init_weights,
                   callback=o.callback, should_stop=o.should_stop,
                   sim_processes=o.sim_processes)


@dataclass(frozen=True)
class LearnerEntry:
    name: str
    doc: str
    start: RunFactory
    resumable: bool = True  # --resume (and a checkpoint to resume from)
    initable: bool = True  # --init (starting from a weights file)
    sim_processes: bool = True  # its worlds can be stepped in several processes
    own_worlds: bool = False  # it makes its own worlds (train.worlds is not what it steps)
    background_validation: bool = False  # it can validate in a second process

    def refusal(self, options: RunOptions) -> str | None:
        """Why this learner's run cannot start with ``options``, or None."""
        if not self.resumable and options.resume:
            return f"a {self.name} run cannot be resumed: --resume is not available for it"
        if not self.initable and options.init_weights is not None:
            return (f"a {self.name} run starts from its own initial network: --init is not "
                    "available for it")
        if not self.sim_processes and options.sim_processes > 1:
            return (f"the {self.name} trainer steps its worlds in one process: "
                    "--sim-processes is not available for it")
        return None


_LEARNERS: dict[str, LearnerEntry] = {}


def register_learner(name: str, make: LearnerFactory | None = None, *, doc: str = "",
                     run: RunFactory | None = None, resumable: bool = True,
                     initable: bool = True, sim_processes: bool = True, own_worlds: bool = False,
                     background_validation: bool = False) -> LearnerEntry:
    """Make ``name`` a learner ``train.profile`` (and ``navrl train --learner``) may name.

    Give ``make`` (``(world, n_inputs, rng) -> StepLearner``) to be trained by the shared run
    loop, or ``run`` (``(world, out_dir, RunOptions) -> run``) for a run of its own, with the
    flags saying what that run can do."""
    if (make is None) == (run is None):
        raise ValueError(f"learner {name!r}: give make (a step learner) or run, not both")
    if make is not None:
        register_factory(name, make)
        run = _shared_run
    entry = LearnerEntry(name, doc, run, resumable, initable, sim_processes, own_worlds,
                         background_validation)
    _LEARNERS[name] = entry
    learnernames.declare(name, doc)
    return entry


def learner_names() -> tuple[str, ...]:
    return tuple(_LEARNERS)


def learner(name: str) -> LearnerEntry:
    """The entry of learner ``name`` (NavrlError with a did-you-mean when there is none)."""
    entry = _LEARNERS.get(name)
    if entry is None:
        close = difflib.get_close_matches(str(name), _LEARNERS, n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        raise NavrlError(f"unknown learner '{name}'{hint}; choose from "
                         f"{', '.join(_LEARNERS)}")
    return entry


def start_run(world: World, out: Path, options: RunOptions = RunOptions()):
    """The run of ``world``'s learner (train.profile) into ``out``, made (folder prepared
    and locked) but not yet run; NavrlError where the learner cannot run with ``options``."""
    entry = learner(world.train.profile)
    why = entry.refusal(options)
    if why is not None:
        raise NavrlError(why)
    return entry.start(world, Path(out), options)


def train(world: World, out: Path, options: RunOptions = RunOptions()) -> TrainResult:
    """Train ``world``'s learner into ``out`` to its budget (or until options.should_stop)."""
    return start_run(world, out, options).run()


def _navigator_run(world: World, out: Path, o: RunOptions) -> NavTrainer:
    return NavTrainer(world, out, resume=o.resume, force=o.force, callback=o.callback,
                      should_stop=o.should_stop, background=o.background,
                      processes=o.sim_processes)


def _crowd_run(world: World, out: Path, o: RunOptions) -> CrowdTrainer:
    return CrowdTrainer(world, out, resume=o.resume, force=o.force, callback=o.callback,
                        should_stop=o.should_stop, background=o.background)


register_learner("paper", paper_learner, doc=learnernames.doc("paper"))
register_learner("dqn", dqn_learner, doc=learnernames.doc("dqn"))
register_learner("navigator", run=_navigator_run, doc=learnernames.doc("navigator"),
                 initable=False, own_worlds=True, background_validation=True)
register_learner("crowd", run=_crowd_run, doc=learnernames.doc("crowd"), initable=False,
                 sim_processes=False, own_worlds=True, background_validation=True)


__all__ = ["RunOptions", "LearnerEntry", "register_learner", "learner_names", "learner",
           "start_run", "train"]
