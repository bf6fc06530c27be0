# The navigator's ingredients, each removed once (issue 14's ablation table): 3 training seeds
# each, judged with each run's best.npz on 300 cases of missions A and B of worlds/a.yaml
# (case seed 6000). 45 trials; it resumes where it stopped. At half the profile's budget
# (docs/results.md's table) they took about 72 minutes of wall time, two at a time, on a 2-core AMD EPYC:
#   python studies/navigator_study.py --ablations --ablation-steps 500000
world: a
seeds: [0, 1, 2]
variants:
  - name: navigator
    profile: navigator
    about: the navigator profile, as a reference with these cases
  - name: no-predict
    base: navigator
    set: [navigator.predict=false]
    about: the shield measures from where the hits are, not where their motion takes them
  - name: no-shield
    base: navigator
    set: [navigator.shield=false]
    about: no action mask, in training or evaluation
  - name: no-static-map
    base: navigator
    set: [navigator.static_margin=null]
    about: the shield keeps d_col + margin from every ray hit, walls too, and nothing else
  - name: hint-all-hits
    base: navigator
    set: [navigator.hint_dynamic=false]
    about: the potential-field hint repels from the walls too
  - name: no-doorways
    base: navigator
    set: [navigator.doorways=0]
    about: no generated rooms with partitions and doorways
  - name: no-guide
    base: navigator
    set: [navigator.guide=false]
    about: no sub-goals from the map (the robot heads for the waypoint, as in the paper)
  - name: no-escape-prefer
    base: navigator
    set: [navigator.escape_prefer=0]
    about: the depth-2 shield asks no more of the escape than d_col + 2 margin
  - name: shield-depth-1
    base: navigator
    set: [navigator.depth=1]
    about: the one-step shield without the kept escape
  - name: no-teacher
    base: navigator
    set: [navigator.teacher_start=0, navigator.margin_loss=0]
    about: no potential-field steps and no margin loss
  - name: no-pf-hint
    base: navigator
    set: [navigator.pf_hint=false]
    about: the potential field's action is not observed
  - name: no-rear
    base: navigator
    set: ["navigator.rear_deg=[]"]
    about: no rear rays (B is blind, so the shield refuses it)
  - name: no-delta
    base: navigator
    set: [navigator.delta=false]
    about: the rays' change since the last step is not observed
  - name: own-world-only
    base: navigator
    set: [navigator.slots_own=8, navigator.slots_room=0, navigator.slots_generated=0]
    about: trained on worlds/a.yaml's tours only (no random tours, no generated worlds)
  - name: no-safe-state-rule
    base: navigator
    set: [agent.hybrid=false]
    about: the network acts in the Safe State too
eval:
  missions: [A, B]
  cases: 300
  seed: 6000
  baselines: [potential-field]
