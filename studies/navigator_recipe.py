"""How the navigator's recipe was found, and what did not help: the part of docs/results.md
that no run of the study measures (the research steps e1-e16), kept as written."""

# How the recipe was found: the research runs of the branch exp-nav (its commands and every
# number in `git show exp-nav:experiments/LOG.md`), tuned on validation seeds 100-101 only.
TRIED = """### How the recipe was found, and what did not help

Each step was measured on validation cases (seeds 100 and 101, never the report seeds, except
e8). Steps e1-e5 ran the branch `exp-nav`'s `experiments/nav_train.py`; its log (`git show
exp-nav:experiments/LOG.md`) has the command and the numbers of every run. Steps e6, e7 and e9
are evaluation-time looks at trained weights with `studies/navigator_variants.py` (e6/e7:
`--weights worlds/weights/navigator.npz --vary guide=false,true --cases 60`, on a.yaml
mission B and worlds/heldout/walls20, wide30x12 and big30, the unguided weights of e5 shipped
then; e9: `--vary margin=0.15,0.2,0.25 --mission A --mission B` on e8's seed 0 best.npz;
e13: `--vary predict=true --vary margin=0.25,0.15,0.1 --mission A --mission B --cases 300`,
and with `--world worlds/validation/rooms20.yaml --world worlds/validation/doors18.yaml
--cases 200`, on e12's seed 0 best.npz, `git show 30ec1e4:worlds/weights/navigator.npz`).
Each step is one training run: a direction, not a result over seeds like the tables above. Mission A/B
success on 200 validation cases of seed 100 unless noted; the potential field there: A 95.5 %,
B 81.5 %.

| step | what changed | A | B |
|---|---|---|---|
| e1 | DQN on 384 worlds (own missions, random tours in the room, generated rooms), every ray, its change, rear rays, the previous action, a one-step shield; 3.3 M env steps | 85.4 % (48 cases) | 87.5 % (48 cases) |
| e2 | + the potential field as a teacher for the first 40 % (DQfD margin loss) and its action as an input | 77.1 % (48 cases) | 79.2 % (48 cases) |
| e3 | 4 updates per env step, a discomfort penalty below 0.8 m, a graded shield (prefer 0.15 m more) | 90.5 % | - |
| e4 | e3 + the teacher at 0.5 falling to 0 over 80 % (margin 0.5) | 96.0 % | 94.0 % |
| e5 | e4 + a depth-2 shield in training (keep an escape); 1.8 M env steps | 98.5 % | 95.0 % |
| e6 | e5's shipped weights (seed 0) evaluated with the guide's sub-goals, no retraining (60 cases of seed 100; B without the guide: 96.7 %) | - | 96.7 % |
| e7 | e6 with the potential-field hint pointed at the sub-goal too (the hint toward the waypoint behind a wall had the robot circling) | - | 95.0 % |
| e8 | the guide in training too, a budget of 1 M env steps (validation every 100 k): `sweeps/navigator.yaml` with seeds 0 and 1 (the third was stopped), on the report cases of seed 6000 | 97.0 %, 96.1 % (collisions 3.0 %, 3.9 %) | 96.9 %, 97.2 % (3.1 %, 2.3 %) |
| e9 | e8's seed 0 evaluated with a shield margin of 0.2 / 0.25 m instead of 0.15 (200 cases of seed 100) | 97.5 % → 99.0 % / 99.0 % | 98.0 % → 98.0 % / 98.5 % |
| e10 | e8 with the 0.25 m margin in training too (shipped before e12) | 97.5 % | 97.5 % |
| e11 | e10's shipped seed 0 evaluated with the static map in the shield (`static_margin` 0.05 m) and the potential-field hint over moving obstacles only (`hint_dynamic`); on the validation worlds (100 cases of seed 100 each): doors18 40 % → 94 %, stubs14 0 % → 91 %, rooms20 0 % → 70 % (27 % collisions) | 97.0 % | 96.5 % |
| e12 | e11's two settings in training too, and 30 % of the generated rooms with doorways (shipped before e14) | 97.5 % (1,000 cases of seed 6000 in that study, `python benchmarks/navigator_study.py` at commit 30ec1e4; 3 seeds 96.7 %, collisions 3.3 %; held-out means maze16 53.3 %, offices24 86.8 %) | 98.7 % (3 seeds 97.9 %) |
| e13 | e12's shipped seed 0 evaluated with the shield moving each moving obstacle's hits by their last step's motion (`predict`), margin 0.25 / 0.15 / 0.1 m (300 cases of seed 100; B without predict not measured); on the validation worlds (200 cases of seed 100): rooms20 84.5 % → 76.5 % / 89.5 % / 86.5 %, doors18 97.0 % → - / 98.5 % / 97.5 % | 97.3 % → 98.3 % / 98.7 % / 99.7 % | - → - / 98.3 % / 99.0 % |
| e14 | e13's predict with the 0.1 m margin in training too (shipped before e16) | 3 seeds 97.9 ± 0.3 %, collisions 2.1 ± 0.3 %, worst seed 2.4 % (1,000 cases of seed 6000, `python benchmarks/navigator_study.py` at commit cc2e328) | 3 seeds 98.3 ± 0.6 %, collisions 1.7 ± 0.6 %, worst 2.4 % |
| e15 | e14's three seeds (seed 0 the shipped weights, seeds 1 and 2 retrained with `navrl train a --profile navigator --seed S`) evaluated with `escape_prefer` 0.3 / 0.5 m (`--vary escape_prefer=0,0.3,0.5 --mission A --mission B --cases 1000`, seed 0 with 0.15 / 0.3: 1.3 % / 0.9 % and 1.0 % / 0.8 %); on the validation worlds (100 cases of seed 100, seeds 0 and 2), 0.3 m: doors18 95 / 97 % → 94 / 99 %, stubs14 98 / 93 % → 96 / 91 %, rooms20 86 / 67 % → 90 / 73 %. An escape_prefer counting the moving obstacles only (the map left out) gave seed 2 1.2 % / 1.6 %: left out | collisions on 1,000 cases of seed 100, seeds 0 / 1 / 2: 1.4 / 1.8 / 2.0 % → 0.9 / 1.1 / 1.0 % (0.5 m: - / 1.2 / 1.3 %) | 0.9 / 1.6 / 1.7 % → 0.8 / 0.8 / 0.8 % (0.5 m: - / 1.2 / 0.4 %) |
| e16 | e15's 0.3 m in training too = the profile | the tables above | |

Steps e8 and e14 were sweeps, so their numbers are of the report cases: they showed the
collisions still above 2 %, and the margin of e9 and the escape room of e15 were then chosen
on validation cases only. Steps e6 and e7
were looked at on three held-out worlds (case seed 100): walls20 0 % → 20 %
(e6) → 98.3 % (e7), wide30x12 41.7 % → 91.7 % (e7), big30 13.3 % → 100 % (e7). Those three
worlds are therefore not strictly held out for the guide; offices24 and maze16 were written
before any guided policy ran on them. The budget: with 1.8 M env steps each seed's best validation came at 0.8 M (seeds 0
and 1) or 1.6 M (seed 2), within one validation case of its 0.8 M value; an unguided 0.9 M run
(seed 0, `--steps 900000 --set agent.explore_decay_steps=540000 --set
train.validate_every=100000`) trained in 397 s and validated 95.8 % (A) / 100 % (B) at its end.

The validation worlds (`worlds/validation/`: doors18, stubs14, rooms20; 1.4-2.0 m doorways
and gaps) were written for step e11, after maze16 and offices24 had shown that e10 fails in
narrow passages (e10's held-out means: maze16 10.5 %, offices24 3.7 %; maze16's failures were
also counted then on validation seed 100: 76 of 100 cases time out, 4 of 13 collisions are at
a wall's end). Those two worlds therefore pointed the way to e11-e12, though no setting was
chosen on them.
On them e10 timed out in front of nearly every gap: a trace of stubs14 shows the robot
turning R60 six times in a row, a full circle, 1.3 m from a 1.6 m gap, as the potential
field's hint said, the field repelled by both sides of the gap; the 0.25 m margin alone
(`static_margin` 0.05 or 0.1 with the old hint) changed nothing there (stubs14 0 %, doors18
50 %).

Tried and left out: a shield memory of the last 4 observations' hits (no gain within noise:
A 97.5 %, B 94.5 %); evaluating without the Safe-State rule (A 97.5 %, B 93.5 %: better on
A, worse on B); no buffer (prefer 0) or a depth-1 shield at evaluation (A 94.5 %, B 91.5-94.5 %).
With the shield off at evaluation the same weights collide on about 69 % of tours: the shield
is what keeps them safe, the network is what gets them there. Up to e10 the remaining
collisions on A were mostly side approaches where no action keeps the shield's clearance (the
obstacle closes in faster than the robot can turn away; e13's prediction refuses it a step
earlier) and wall stubs seen end-on (a zero-thickness segment seen edge-on drops out of every
ray; e11's static map sees it); without the guide, the held-out failures were timeouts
where a waypoint lies behind a wall, a trap for every reactive policy here (ablation
no-guide).

Where e14's last collisions came from, in its two cells above 2 % (seed 2 on A, seed 1 on
B), on validation cases: `python studies/collision_causes.py --weights
runs/navigator/trials/navigator-s2-3c8691a0/best.npz --seed 100 --cases 400 --mission A
--trace 10`, and seed 1's (`navigator-s1-b803d67a`) with `--mission B`. They collided 8 and 6
times. Before every one of the 14 colliding steps the shield allowed a single action: the robot
was already cornered. A moving obstacle was the nearest surface in 9 (a wall in 3, a static
obstacle in 2). The traces show two ways in. One is a wanderer coming head-on while the
network alternates L60 and R60: the heading stays, and the gap closes from 1.6 m to 0.36 m in
9 steps. The other is a wanderer following the robot as it backs away, the mask allowing only
B for five steps or more, until only GOAL or one turn is left. No action stops the robot (each
moves 0.2 m), so the shield can refuse but never wait. Step e15 keeps it out of such corners
earlier: of the actions that keep an escape, only those whose escape has 0.3 m to spare, while
some action has one.

What e16 cost against e14 (the same study at commit cc2e328, 3 seeds each): SPL on a.yaml fell
from 0.861-0.886 to 0.850-0.870 (wider berths), and on the held-out worlds offices24's mean
success fell from 93.0 % to 81.8 %, from timeouts in its narrow passages (12.5 %, 5.5 % and
21.0 % of the tours by seed), while collisions fell on seven of the ten worlds (crowd14 6.2 %
→ 4.2 %, fast12 7.2 % → 4.3 %, maze16 13.7 % → 9.0 %) and rose by at most 0.5 points on the
other three. offices24 is held out, so nothing was tuned against that; the validation world
stubs14 showed the same direction, more weakly (e15).
"""
