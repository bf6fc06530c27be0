# The navigator (issue 14): `navrl train a --profile navigator` with 3 training seeds, judged on
# 1,000 cases of each mission of worlds/a.yaml beside the potential field (plain, behind the
# navigator's shield, and heading for its sub-goals). Case seed 6000 was never looked at while
# the recipe was tuned (tuning used seeds 100-101). Each trial trains for 1 M env steps and is
# evaluated with its best.npz (chosen on validation seed 101). studies/navigator_study.py runs this sweep,
# evaluates the same weights on worlds/heldout/ and writes docs/results.md's navigator part.
#   navrl sweep sweeps/navigator.yaml --out runs/navigator
world: a
seeds: [0, 1, 2]
variants:
  - name: navigator
    profile: navigator
    about: the navigator profile (docs/paper.md, "The navigator")
eval:
  missions: [A, B]
  cases: 1000
  seed: 6000
  baselines: [potential-field, potential-field+shield, potential-field+guide]
