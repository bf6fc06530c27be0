"""The world file's schema: one frozen dataclass per YAML section, each field documented.

Every field carries its documentation and unit in ``metadata["doc"]`` and its constraint in
``metadata`` (``gt``, ``ge``, ``lt``, ``le``, ``choices``, ``min_len``, ``max_len``). The loader
(``navrl.world.loader``) walks these dataclasses generically, so one spelling per key, a
did-you-mean for unknown keys at every level, and ``--set a.b=value`` validated exactly like
the YAML; relations between fields are checked in ``navrl.world.checks``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from navrl.world import learnernames, motions

Point = tuple[float, float]


REQUIRED = object()  # marker for fields that have no default (the loader insists on them)


def f(default: Any = None, doc: str = "", *, factory: Any = None, omit_default: bool = False,
      **check: Any) -> Any:
    """A documented, constrained dataclass field.

    ``omit_default=True``: ``world_to_dict`` leaves the field out while it equals its default,
    so adding the field changes neither the metadata that existing weights files embed nor
    ``world_hash``. Every field added to the schema from now on is marked so; the fields
    that weights files already carry are not.
    """
    if omit_default and default is REQUIRED:
        raise TypeError("a required field has no default to leave out")
    meta = {"doc": doc, **check}
    if omit_default:
        meta["omit_default"] = True
    if factory is not None:
        return field(default_factory=factory, metadata=meta)
    return field(default=default, metadata=meta)


# --------------------------------------------------------------------------- geometry sections
@dataclass(frozen=True)
class Arena:
    width: float = f(20.0, "Arena extent along x [m]; the arena spans [0, width].", gt=0, le=1000)
    height: float = f(20.0, "Arena extent along y [m]; the arena spans [0, height].", gt=0, le=1000)
    boundary_walls: bool = f(True, "Put four walls on the arena boundary.")


@dataclass(frozen=True)
class Wall:
    start: Point = f(REQUIRED, "First end of the wall segment (x, y) [m].")
    end: Point = f(REQUIRED, "Second end of the wall segment (x, y) [m].")


@dataclass(frozen=True)
class Motion:
    kind: str = f("static", "How the obstacle moves: a registered behaviour "
                            "(navrl.world.motions; built in: static, bounce, wander, patrol, "
                            "orca, social-force).",
                  choices=motions.names)
    speed: float = f(0.0, "Speed along its path [m/s].", ge=0, le=50)
    heading_deg: float | None = f(None, "bounce: initial direction of travel [deg]; "
                                        "null = drawn at random each episode.")
    points: tuple[Point, ...] = f((), "patrol: the points visited in a loop; orca, "
                                      "social-force: the goals in order, the last kept for "
                                      "good (x, y) [m].",
                                  max_len=1000)


@dataclass(frozen=True)
class Obstacle:
    shape: str = f(REQUIRED, "cylinder or box.", choices=("cylinder", "box"))
    center: Point = f(REQUIRED, "Centre (x, y) [m] at the start of an episode.")
    radius: float = f(0.3, "cylinder: radius [m].", gt=0, le=100)
    size: Point = f((0.6, 0.4), "box: (length along its heading, width) [m].")
    heading_deg: float = f(0.0, "box: orientation of its length axis [deg].")
    motion: Motion = f(factory=Motion, doc="Motion model; static when omitted.")


SPAWN_RULES = ("uniform", "circle_crossing", "square_crossing")


@dataclass(frozen=True)
class Spawn:
    """Where the drawn obstacles start and, for a crossing, the goal each heads for (docs/
    crowds.md): CrowdNav's circle and square crossings, in navrl's coordinates."""

    rule: str = f("uniform", "uniform: anywhere in the arena (no goal); circle_crossing: a start "
                             "on the circle with uniform noise of +-speed/2 in x and y, the goal "
                             "opposite it through the centre; square_crossing: a start on one "
                             "side of the square, the goal on the other (CrowdNav's rules).",
                  choices=SPAWN_RULES)
    center: Point | None = f(None, "The crossing's centre (x, y) [m], CrowdNav's origin; null = "
                                   "the arena's centre.")
    circle_radius: float = f(4.0, "circle_crossing: radius of the circle [m].", gt=0, le=1000)
    square_width: float = f(10.0, "square_crossing: side of the square [m].", gt=0, le=1000)
    tries: int = f(1000, "Draws per obstacle (per start and per goal) before the rule counts as "
                         "infeasible.", ge=1, le=100000)


@dataclass(frozen=True)
class RandomObstacles:
    count: int = f(0, "How many obstacles to draw anew each episode.", ge=0, le=500)
    shapes: tuple[str, ...] = f(("cylinder", "box"), "Shapes, assigned to obstacle i as "
                                "shapes[i % len(shapes)].", choices=("cylinder", "box"),
                                min_len=1)
    radius: Point = f((0.2, 0.5), "cylinder radius range (low, high) [m].")
    length: Point = f((0.4, 1.0), "box length range (low, high) [m].")
    width: Point = f((0.3, 0.6), "box width range (low, high) [m].")
    speed: Point = f((0.1, 0.4), "speed range (low, high) [m/s].")
    motion: str = f("wander", "Motion model of every drawn obstacle: a registered behaviour "
                              "that needs no points (built in: static, bounce, wander; orca with a "
                              "crossing spawn rule).",
                    choices=motions.drawn_names)
    clearance: float = f(0.5, "Minimum free gap to other obstacles, walls, the robot's start "
                              "and every waypoint when placed [m]; a crossing spawn's "
                              "discomfort distance.", ge=0)
    spawn: Spawn = f(factory=Spawn, doc="The spawn rule: where they start and head for.",
                     omit_default=True)


@dataclass(frozen=True)
class Orca:
    """The settings of every ``orca`` pedestrian (RVO2's agent parameters; CrowdNav's values)."""

    neighbor_dist: float = f(10.0, "Other agents farther than this are not considered [m].",
                             gt=0, le=1000)
    max_neighbors: int = f(10, "At most this many nearest agents are considered.", ge=0,
                           le=1000)
    time_horizon: float = f(5.0, "Time ahead over which other agents are avoided [s].", gt=0,
                            le=1000)
    time_horizon_obst: float = f(5.0, "Time ahead over which walls and static shapes are "
                                      "avoided [s].", gt=0, le=1000)
    radius_margin: float = f(0.01, "Added to every agent's radius in the ORCA solve [m].", ge=0,
                             le=10)
    sees_robot: bool = f(False, "The robot is an agent pedestrians avoid (its position, "
                                "velocity and radius); false = CrowdNav's invisible robot.")


@dataclass(frozen=True)
class SocialForce:
    """The settings of every ``social-force`` pedestrian: Helbing and Molnar's model (Phys. Rev.
    E 51, 4282, 1995) and its parameters, the paper's by default. The obstacle's speed is its
    preferred speed v0."""

    relaxation_time: float = f(0.5, "tau: the time to reach the preferred velocity [s].", gt=0,
                               le=100)
    ped_strength: float = f(2.1, "V0: strength of the repulsion between pedestrians "
                                 "[m^2/s^2].", ge=0, le=1000)
    ped_range: float = f(0.3, "sigma: range of the repulsion between pedestrians [m].", gt=0,
                         le=100)
    step_time: float = f(2.0, "dt of the step v dt that stretches another's repulsion along "
                              "its way [s].", ge=0, le=100)
    wall_strength: float = f(10.0, "U0: strength of the repulsion of walls and static shapes "
                                   "[m^2/s^2].", ge=0, le=1000)
    wall_range: float = f(0.2, "R: range of the repulsion of walls and static shapes [m].", gt=0,
                          le=100)
    view_angle_deg: float = f(200.0, "2 phi: the field of view, centred on the way to the goal "
                                     "[deg].", ge=0, le=360)
    out_of_view: float = f(0.5, "c: the weight of a repulsion from outside the field of view.",
                           ge=0, le=1)
    max_speed_factor: float = f(1.3, "The speed cap, times the preferred speed.", gt=0, le=100)
    sees_robot: bool = f(False, "The robot repels pedestrians as a pedestrian does (its "
                                "position and velocity); false = an invisible robot.")


@dataclass(frozen=True)
class Dynamic:
    obstacles: tuple[Obstacle, ...] = f((), "Moving obstacles listed one by one.", max_len=500)
    random: RandomObstacles = f(factory=RandomObstacles, doc="Obstacles drawn each episode.")
    orca: Orca = f(factory=Orca, doc="Settings of the orca pedestrians.", omit_default=True)
    social_force: SocialForce = f(factory=SocialForce, doc="Settings of the social-force "
                                  "pedestrians.", omit_default=True)


# --------------------------------------------------------------------------- robot and sensing
@dataclass(frozen=True)
class Pose:
    x: float = f(REQUIRED, "x [m].")
    y: float = f(REQUIRED, "y [m].")
    heading_deg: float = f(0.0, "Heading [deg], 0 = +x, counter-clockwise positive.")


@dataclass(frozen=True)
class Robot:
    radius: float = f(0.2, "Robot disc radius [m].", gt=0, le=10)
    wheel_base: float = f(0.3, "Distance between the two wheels [m]. Sets the wheel speeds "
                               "reported for each step (Sim.wheel_speeds: gym info "
                               "['wheel_speeds'], the render status line); the motion, each "
                               "action's arc, does not depend on it.", gt=0, le=10)
    step_length: float = f(0.2, "Step length L: distance travelled per action [m].", gt=0, le=10)
    goal_turn_max_deg: float | None = f(
        None, "The Safe-State move (GOAL): the largest turn toward the waypoint in one step "
              "[deg]. null = face it at once, then step (docs/paper.md's reading); 60 = no sharper "
              "than L60/R60, an arc like the other actions.", gt=0, le=180)
    start: Pose = f(factory=lambda: Pose(1.0, 1.0, 0.0), doc="Start pose of every episode.")
    kinematics: str = f("diff-drive", "diff-drive: the paper's six arcs and GOAL; holonomic: "
                                      "velocity commands, p += v dt, the heading kept "
                                      "(docs/crowds.md): an action is an index into "
                                      "robot.actions or a velocity (vx, vy) [m/s].",
                        choices=("diff-drive", "holonomic"), omit_default=True)
    v_pref: float = f(1.0, "holonomic: preferred speed [m/s]: the fastest action of "
                           "robot.actions, and the speed that CrowdNav's discount and its ORCA "
                           "robot use.", gt=0, le=50, omit_default=True)
    actions: str = f("crowdnav81", "holonomic: the discrete action set; crowdnav81: stop, then "
                                   "16 headings x 5 speeds (exp((i + 1) / 5) - 1) / (e - 1) "
                                   "v_pref (docs/crowds.md).", choices=("crowdnav81",),
                     omit_default=True)


@dataclass(frozen=True)
class Sensors:
    sectors: int = f(7, "Number of sensor sectors (the paper's state has 7).", ge=7, le=7)
    sector_width_deg: float = f(30.0, "Angular width of each sector [deg]; sectors are "
                                      "centred at -90, -60, ..., 90 deg.", gt=0, le=60)
    rays_per_sector: int = f(3, "Rays cast per sector, spread evenly across it.", ge=1, le=64)
    range: float = f(2.0, "Sensor range d_bou [m]: the boundary of the Safe State.", gt=0,
                     le=100)
    noise_std: float = f(0.0, "Standard deviation of Gaussian range noise [m], on every ray: "
                              "the sensors' and the navigator's rear rays (each set drawn "
                              "apart).", ge=0, le=100)


@dataclass(frozen=True)
class Thresholds:
    d_col: float = f(0.25, "Collision distance d_col from the robot's centre [m].", gt=0)
    d_warn: float = f(0.6, "Warning distance d_warn [m].", gt=0)
    d_cozy: float = f(1.0, "Cozy distance d_cozy [m].", gt=0)
    d_win: float = f(0.3, "Winning radius d_win around a waypoint [m].", gt=0)
    level_width: float = f(0.2, "Distance-level width q [m]: l(d) = min(floor(d/q), N), "
                                "N = round(d_bou / q).", gt=0)


@dataclass(frozen=True)
class Perception:
    target_regions: str = f("front7", "front7: regions 1-7 = the seven sectors, 8 rear-left, "
                                      "9 rear-right; uniform9: nine 40 deg sectors.",
                            choices=("front7", "uniform9"))
    target_detection: str = f("line_of_sight", "I = 1 when the waypoint is within d_bou and "
                                               "visible (line_of_sight) or just within range.",
                              choices=("line_of_sight", "range"))
    encoding: str = f("scaled", "scaled: the paper's 16 values in [0, 1]; onehot: V one-hot "
                                "(24 values).", choices=("scaled", "onehot"))


@dataclass(frozen=True)
class Mission:
    name: str = f(REQUIRED, "Mission name (used by --mission and schedules).")
    waypoints: tuple[Point, ...] = f(REQUIRED, "Waypoints visited in order (x, y) [m].",
                                     min_len=1, max_len=10000)


@dataclass(frozen=True)
class Episode:
    dt: float = f(0.5, "Time step [s]: one action lasts dt.", gt=0, le=60)
    step_cap_factor: float = f(3.0, "Step cap = ceil(factor x optimal tour length / L).", gt=0,
                               le=1000)
    step_cap: int | None = f(None, "Explicit step cap [steps]; overrides step_cap_factor.", ge=1,
                             le=10_000_000)
    collision: str = f("contact", "contact: a collision is the robot within d_col of a surface "
                                  "after the move; swept: CrowdNav's test before the move, each "
                                  "cylinder's relative motion over dt (its velocity of the "
                                  "previous step minus the robot's command) passing within the "
                                  "two radii, walls and boxes by contact (docs/crowds.md).",
                       choices=("contact", "swept"), omit_default=True)
    time_limit: float | None = f(None, "CrowdNav's time limit [s]: the episode times out when "
                                       "the time before a step is >= time_limit - 1 s, ahead "
                                       "of collision and arrival (above 1 s, else every "
                                       "episode times out at its first step); null = the step "
                                       "cap only.",
                                 gt=1, le=1e7, omit_default=True)


@dataclass(frozen=True)
class Reward:
    r1: float = f(-1.0, "Reward for reaching the Failure State (R1, a collision). Table 1: -1.",
                  ge=-100, le=0)
    r7: float = f(0.6, "Reward for Dangerous -> Safe (R7), a transition Table 1 does not list; "
                       "read like R5 (DS -> CS).", ge=-10, le=10)
    r6: float = f(0.0, "Reward for Cozy -> Dangerous (R6). The paper prints 0; -0.6 is the "
                       "lost-sign reading.", ge=-10, le=10)
    step_cost: float = f(0.0, "Cost subtracted each step spent in a non-safe state.", ge=0, le=10)
    progress: float = f(0.0, "Weight of the progress term: metres gained toward the waypoint.",
                        ge=0, le=100)


# --------------------------------------------------------------------------- learning sections
@dataclass(frozen=True)
class ScheduleEntry:
    mission: str = f(REQUIRED, "Mission name.")
    from_episode: int = f(1, "First episode (1-based) that runs this mission.", ge=1)


# ``unread_by``: the learners (train.profile) that do not read a key, each with the value it
# acts as (UNREAD: none, the key means nothing to it). world/checks.py refuses any other
# value there, so that no setting is silently ignored.
UNREAD = "unread"
_PAPER = {"paper": UNREAD}
_NAVIGATOR = {"navigator": UNREAD}
_PAPER_AND_NAVIGATOR = {"paper": UNREAD, "navigator": UNREAD}


@dataclass(frozen=True)
class Agent:
    hidden: int = f(32, "Hidden units of the three-layer network.", ge=1, le=4096)
    activation: str = f("tanh", "Hidden activation.", choices=("tanh", "relu", "sigmoid"))
    dtype: str = f("float64", "Network float type.", choices=("float32", "float64"),
                   unread_by={"navigator": "float32"})
    alpha: float = f(0.5, "Eq. 4 learning rate alpha.", gt=0, le=1, unread_by=_NAVIGATOR)
    gamma: float = f(0.9, "Discount factor gamma.", ge=0, lt=1)
    lr: float = f(0.01, "SGD step size eta.", gt=0, le=10)
    optimizer: str = f("sgd", "Optimiser.", choices=("sgd", "momentum", "adam"),
                       unread_by={"navigator": "adam"})
    momentum: float = f(0.9, "Momentum coefficient (optimizer: momentum).", ge=0, lt=1,
                        unread_by=_NAVIGATOR)
    grad_clip: float | None = f(None, "Clip the gradient's global norm to this value.", gt=0)
    loss: str = f("squared", "Loss on the taken action's output.", choices=("squared", "huber"))
    exploration: str = f("boltzmann", "Exploration rule.", choices=("boltzmann", "epsilon"),
                         unread_by={"navigator": "epsilon"})
    explore_start: float = f(1.0, "Temperature (boltzmann) or epsilon at episode 1.", ge=0)
    explore_decay: float = f(0.99, "Multiplied into the exploration value each episode.",
                             gt=0, le=1, unread_by=_NAVIGATOR)
    explore_min: float = f(0.05, "Floor of the exploration value.", ge=0)
    hybrid: bool = f(True, "Safe State: head straight for the waypoint (the paper's rule); "
                           "false lets the network act everywhere.")
    learn_safe_state: bool = f(False, "Also learn from Safe-State steps, each labelled with the "
                                      "network action whose turn is nearest the move made; "
                                      "false: only the network's own choices train (SPEC).",
                              unread_by=_NAVIGATOR)
    # dqn profile
    replay_size: int = f(50000, "dqn: replay buffer capacity [transitions].", ge=1,
                         le=10_000_000, unread_by=_PAPER_AND_NAVIGATOR)
    batch_size: int = f(64, "dqn: minibatch size.", ge=1, le=65536, unread_by=_PAPER)
    learning_starts: int = f(1000, "dqn: transitions stored before learning starts.", ge=0,
                             unread_by=_PAPER)
    train_every: int = f(1, "dqn: environment steps between updates.", ge=1,
                         unread_by=_PAPER_AND_NAVIGATOR)
    target_update: int = f(500, "dqn: updates between target-network copies.", ge=1,
                           unread_by=_PAPER_AND_NAVIGATOR)
    double_q: bool = f(True, "dqn: double Q-learning target.", unread_by=_PAPER_AND_NAVIGATOR)
    updates_per_step: int = f(1, "dqn: minibatch updates made every train_every env steps; the "
                                 "replay ratio is batch_size x updates_per_step / (train_every "
                                 "x the transitions stored per step).", ge=1, le=1024,
                              omit_default=True, unread_by=_PAPER)
    n_step: int = f(1, "dqn: n-step returns: the target bootstraps after n steps of the same "
                       "world, summing their discounted rewards.", ge=1, le=64,
                    omit_default=True, unread_by=_PAPER)
    explore_decay_steps: int | None = f(
        None, "Exploration by env steps: from explore_start down to explore_min linearly over "
              "this many env steps (all worlds counted); null = per episode (explore_decay).",
        ge=1, le=10**12, omit_default=True)
    lr_decay_steps: int | None = f(
        None, "Step size by env steps: from lr down to lr_min linearly over this many env "
              "steps; null = constant lr.", ge=1, le=10**12, omit_default=True,
        unread_by=_NAVIGATOR)
    lr_min: float = f(0.0, "The step size at the end of lr_decay_steps.", ge=0, le=10,
                      omit_default=True, unread_by=_NAVIGATOR)


@dataclass(frozen=True)
class Train:
    profile: str = f("paper", "The learner: a registered one (navrl.run.learners; built in: "
                              "paper: online single-sample SGD on Eq. 4; dqn: replay, target "
                              "network, minibatches; navigator: the navigator's trainer "
                              "(run/navtrain.py, the navigator section)).",
                     choices=learnernames.names)
    episodes: int = f(400, "Training episodes.", ge=1, le=10_000_000)
    worlds: int = f(1, "Worlds stepped at once (B), all feeding one network.", ge=1, le=65536)
    seed: int = f(0, "Run seed.", ge=0)
    schedule: tuple[ScheduleEntry, ...] = f((), "Which mission runs from which episode; "
                                                "empty = the first mission throughout.")
    checkpoint_every: int = f(50, "Episodes between checkpoints.", ge=1)
    steps: int | None = f(None, "Training budget in env steps (one world stepped once is one "
                                "env step); when set it replaces train.episodes.", ge=1,
                          le=10**12, omit_default=True)
    checkpoint_every_steps: int | None = f(
        None, "Env steps between checkpoints, besides checkpoint_every.", ge=1, le=10**12,
        omit_default=True)
    validate_every: int | None = f(
        None, "Env steps between greedy evaluations on the validation cases (validation.csv; "
              "the best network is kept as best.npz); null = none.", ge=1, le=10**12,
        omit_default=True)
    validate_cases: int = f(100, "Validation cases per mission.", ge=1, le=100000,
                            omit_default=True)
    validate_seed: int = f(100, "Case seed of the validation cases: never a seed reported as "
                                "held out.", ge=0, omit_default=True)


@dataclass(frozen=True)
class Navigator:
    """The navigator (``--profile navigator``): its sensing, shield, world mix, teacher and
    reward. Beyond the paper: docs/paper.md says why each departs from it."""

    rear_deg: tuple[float, ...] = f(tuple(float(a) for a in range(120, 241, 15)),
                                    "Rear rays behind the +-105 deg front fan, relative to the "
                                    "heading [deg]; [] = none.", max_len=64)
    delta: bool = f(True, "Observe each ray's change since the previous step (obstacle motion).")
    prev_action: bool = f(True, "Observe the previous action (one-hot).")
    dist_clip: float = f(5.0, "The waypoint distance is observed as min(d, dist_clip) / "
                              "dist_clip [m].", gt=0, le=1000)
    pf_hint: bool = f(True, "Observe the potential field's action (one-hot), a hand-made "
                            "feature of the same sensed values.")
    hint_dynamic: bool = f(False, "The potential-field hint (and teacher) repels from ray "
                                  "hits off the static map only (with guide: its path keeps "
                                  "clear of the map).", omit_default=True)
    shield: bool = f(True, "Mask actions whose predicted pose comes within d_col + margin of "
                           "a sensed ray endpoint.")
    margin: float = f(0.15, "Shield: clearance beyond d_col for the obstacles' own motion "
                            "during a step [m].", ge=0, le=10)
    prefer: float = f(0.15, "Shield: where some action keeps margin + prefer, only those [m]; "
                            "0 = off.", ge=0, le=10)
    static_margin: float | None = f(
        None, "Shield: with a value, the static map's walls and obstacles are kept at d_col + "
              "static_margin, measured on the map (a wall seen end-on too), and only ray hits "
              "off the map need d_col + margin [m]; null = every hit needs margin.", ge=0,
        le=10, omit_default=True)
    predict: bool = f(False, "Shield: move each off-map hit by its surface's motion over the "
                             "last step (agent/navigator/motion.py) before measuring, once per step "
                             "ahead.", omit_default=True)
    depth: int = f(2, "Shield: 2 also keeps an escape (some second action keeps d_col + 2 "
                      "margin), where one exists.", ge=1, le=2)
    escape_prefer: float = f(0.0, "Shield, depth 2: where some allowed action's best escape "
                                  "keeps d_col + 2 margin + escape_prefer, only those [m]; 0 = "
                                  "off.", ge=0, le=10, omit_default=True)
    escape_prefer_range: float | None = f(
        None, "Shield: escape_prefer only where a hit off the static map (what may move; "
              "without static_margin, any hit) is within this range [m]; null = everywhere. "
              "Among static shapes alone, the preference backs the robot out of every narrow "
              "gap.", ge=0, le=100,
        omit_default=True)
    blind_deg: float = f(20.0, "Shield: an action heading farther than this from every ray "
                               "goes into a blind spot and is refused [deg].", gt=0, le=180)
    slot_worlds: int = f(48, "Worlds per group of the training mix.", ge=1, le=4096)
    slots_own: int = f(2, "Groups on the world being trained on, one mission each in turn.",
                       ge=0, le=64)
    slots_room: int = f(2, "Groups on random tours in the world's own room.", ge=0, le=64)
    slots_generated: int = f(4, "Groups on generated worlds (world/worldgen.py).", ge=0, le=64)
    swap_every: int = f(400, "Batched steps between giving one room or generated group a new "
                             "world.", ge=1, le=10**9)
    legs: int = f(6, "Waypoints of a random or generated tour.", ge=1, le=100)
    doorways: float = f(0.0, "Fraction of generated worlds with partitions across the room "
                             "and 1.3-2.2 m doorways in them.", ge=0, le=1, omit_default=True)
    replay_steps: int = f(1500, "Replay capacity in batched steps (times the worlds).", ge=1,
                          le=10**7)
    tau: float = f(0.005, "Target network: Polyak step toward the online network per "
                          "update.", gt=0, le=1)
    safe_keep: float = f(0.3, "Replay: a Safe-State step is sampled with this probability "
                              "(the rule, not the network, acts there).", ge=0, le=1)
    teacher_start: float = f(0.5, "Probability of taking the potential field's action at the "
                                  "start (falling linearly to 0).", ge=0, le=1)
    teacher_fraction: float = f(0.8, "Fraction of the budget over which the teacher's "
                                     "probability falls to 0.", ge=0, le=1)
    margin_loss: float = f(0.5, "Weight of the DQfD large-margin loss on the teacher's steps.",
                           ge=0, le=100)
    margin_value: float = f(0.8, "The DQfD margin.", ge=0, le=100)
    reward_waypoint: float = f(10.0, "Reward for reaching a waypoint.", ge=-1000, le=1000)
    reward_collision: float = f(-20.0, "Reward for a collision.", ge=-1000, le=1000)
    reward_progress: float = f(1.0, "Reward per metre gained toward the waypoint.", ge=0,
                               le=1000)
    reward_step: float = f(0.02, "Cost of every step.", ge=0, le=100)
    reward_discomfort: float = f(1.0, "Cost at d_col, falling linearly to 0 at "
                                      "discomfort_range.", ge=0, le=1000)
    discomfort_range: float = f(0.8, "Sensed distance below which discomfort costs [m].",
                                gt=0, le=100)
    guide: bool = f(False, "Head for the farthest visible corner of the static map's shortest "
                           "path to the waypoint, where a wall stands in the way "
                           "(agent/navigator/subgoals.py).")
    guide_clearance: float = f(0.3, "Guide: room beyond the robot's radius that the planned "
                                    "path keeps from static shapes [m].", ge=0, le=10)
    validate_from: float = f(0.4, "Fraction of the budget after which train.validate_every "
                                  "validations start (best.npz).", ge=0, le=1)


# --------------------------------------------------------------------------- the whole world
@dataclass(frozen=True)
class World:
    arena: Arena = f(factory=Arena, doc="The arena.")
    walls: tuple[Wall, ...] = f((), "Static wall segments.", max_len=10000)
    obstacles: tuple[Obstacle, ...] = f((), "Static cylinders and boxes (motion must be "
                                            "static).", max_len=10000)
    map: str | None = f(None, "A ROS map_server YAML (image, resolution, origin, negate, "
                              "occupied_thresh, free_thresh), relative to the world file: its "
                              "occupied and unknown cells are static obstacles; the arena "
                              "defaults to the map's extent (docs/usage.md, Maps).",
                        omit_default=True)
    dynamic: Dynamic = f(factory=Dynamic, doc="Moving obstacles.")
    robot: Robot = f(factory=Robot, doc="The robot.")
    sensors: Sensors = f(factory=Sensors, doc="The seven range sensors.")
    thresholds: Thresholds = f(factory=Thresholds, doc="Distance thresholds of the state classes.")
    perception: Perception = f(factory=Perception, doc="State encoding choices.")
    missions: tuple[Mission, ...] = f(REQUIRED, "Named missions (ordered waypoint tours).",
                                      min_len=1, max_len=1000)
    episode: Episode = f(factory=Episode, doc="Episode timing and cap.")
    reward: Reward = f(factory=Reward, doc="Reward options beyond Table 1.")
    agent: Agent = f(factory=Agent, doc="Network and Q-learning settings.")
    train: Train = f(factory=Train, doc="Training run settings.")
    navigator: Navigator = f(factory=Navigator, doc="The navigator's settings (--profile "
                             "navigator).", omit_default=True)
    source: str = field(default="<memory>", compare=False, metadata={"doc": "", "internal": True})
    # the map's occupancy grid (navrl.world.gridmap.OccupancyGrid), read by the loader from
    # ``map``; compared and hashed through ``map``, the map YAML's resolved path
    grid: Any = field(default=None, compare=False, repr=False,
                      metadata={"doc": "", "internal": True})

    def mission(self, name: str | None = None) -> Mission:
        """The named mission, or the first one when ``name`` is None."""
        if name is None:
            return self.missions[0]
        for m in self.missions:
            if m.name == name:
                return m
        raise KeyError(name)

    @property
    def levels(self) -> int:
        """N, the number of distance levels: round(d_bou / q)."""
        return max(1, round(self.sensors.range / self.thresholds.level_width))
