# The smoke sweep: 2 variants x 2 seeds on the tiny world, about a minute on the project's
# 2-core machine (README, "Sweeps"). `navrl sweep smoke --out runs/smoke`
world: tiny                       # a bundled world (or a path relative to this file)
variants:
  - name: paper
    about: the paper's learner, one world
    profile: paper
  - name: shaped
    about: the reward options, V one-hot, a 60 deg Safe-State turn, 8 worlds
    profile: shaped
seeds: [0, 1]
train:
  episodes: 150
eval:
  cases: 200
  seed: 2026
  baselines: [potential-field]
