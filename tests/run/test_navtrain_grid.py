"""What the navigator's trainer writes into its replay grid, against the episode's own count of
steps: an episode the step cap stops is ``cut`` on its last step (not ``done``), and a group
given a new world has its last step in the old one ``cut``, so no n-step window runs from one
episode or world into the next."""

from __future__ import annotations

import numpy as np
from support import WORLDS

from navrl.run.navtrain import NavTrainer
from navrl.world.loader import load_world
from navrl.world.profiles import apply_preset

CAP, SWAP_EVERY, SLOT, BATCHED = 5, 8, 3, 20


def test_step_caps_and_world_swaps_cut_the_grid_and_nothing_else_does(tmp_path):
    world = apply_preset(load_world(WORLDS / "tiny.yaml"), "navigator", [
        f"train.steps={2 * SLOT * BATCHED}", f"navigator.slot_worlds={SLOT}",
        "navigator.slots_own=1", "navigator.slots_room=1", "navigator.slots_generated=0",
        f"navigator.swap_every={SWAP_EVERY}", f"episode.step_cap={CAP}",
        "agent.learning_starts=1000000000",  # no updates: only what is stored matters here
        "missions.hop=[[1.3, 1.3]]"])  # 0.42 m ahead of the start: its tours end by success
    trainer = NavTrainer(world, tmp_path / "run")
    trainer.run()
    grid = trainer.replay
    assert grid.t == BATCHED - 1 and BATCHED <= grid.T  # every step is still in the grid
    done, cut = grid.done[:BATCHED], grid.cut[:BATCHED]
    swapped = [t for t in range(BATCHED) if (t + 1) % SWAP_EVERY == 0]
    for w in range(2 * SLOT):
        room = w >= SLOT  # the second group is the one given new worlds
        length = 0  # steps of the episode running in this world
        for t in range(BATCHED):
            length += 1
            swap = room and t in swapped
            capped = length == CAP and not done[t, w]
            assert cut[t, w] == (capped or swap), (t, w)  # the room keeps the step cap
            assert length <= CAP
            if done[t, w] or cut[t, w]:
                length = 0
    # the test saw all three: ends by success (own group), caps (the room's long tours), swaps
    assert done[:, :SLOT].any()
    not_swapped = np.setdiff1d(np.arange(BATCHED), swapped)
    assert cut[not_swapped][:, SLOT:].any()
    assert cut[swapped][:, SLOT:].all()
