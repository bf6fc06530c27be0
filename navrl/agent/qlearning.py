"""Q-learning on the MLP: Eq. 4 targets, exploration, the hybrid rule, paper and dqn learners.

Arrays in, arrays out: N transitions (rows, e.g. one per world), D inputs, A actions.
"""

from __future__ import annotations

import json
import math

import numpy as np

from navrl.agent import mlp
from navrl.agent.replay import NStepWindow, ReplayBuffer
from navrl.errors import TrainingDiverged
from navrl.spaces import GOAL, NUM_ACTIONS, SS


# --------------------------------------------------------------------------- Eq. 4
def eq4_targets(q_sa, rewards, q_next_max, terminated, alpha: float, gamma: float):
    """Eq. 4: ``y = Q(s,a) + alpha [r + gamma (1 - terminated) max_a' Q(s',a') - Q(s,a)]``.

    All arguments ``(N,)`` (or scalars); ``gamma`` may be ``(N,)`` too (``gamma ** horizon`` for
    n-step returns). Only termination (collision, last waypoint) stops the bootstrap; a
    truncated episode (step cap) is not terminated and bootstraps.
    """
    if np.ndim(terminated) == 0:  # one transition (the online loop): stay in Python floats
        bootstrap = 0.0 if terminated else q_next_max
    else:
        bootstrap = np.where(terminated, 0.0, q_next_max)
    return q_sa + alpha * (rewards + gamma * bootstrap - q_sa)


# --------------------------------------------------------------------------- exploration
def boltzmann(q: np.ndarray, temperature: float, rng: np.random.Generator) -> np.ndarray:
    """Sample ``actions (N,)`` with P(a) = softmax(q / temperature) per row of ``q (N,A)``.

    Stable (the row maximum is subtracted first). ``temperature <= 0`` is greedy (argmax);
    one uniform number per row is drawn whatever the temperature, so the random stream does
    not depend on it.
    """
    q = np.asarray(q)
    u = rng.random(q.shape[0])
    if temperature <= 0:
        return q.argmax(axis=1)
    p = q - q.max(axis=1, keepdims=True)
    p /= temperature
    np.exp(p, out=p)
    c = np.cumsum(p, axis=1)
    # inverse CDF: action k when c[k-1] <= u * total < c[k]
    a = (c <= (u * c[:, -1])[:, None]).sum(axis=1)
    return np.minimum(a, q.shape[1] - 1)


def epsilon_greedy(q: np.ndarray, epsilon: float, rng: np.random.Generator) -> np.ndarray:
    """``actions (N,)``: uniform at random with probability ``epsilon``, else argmax of ``q``."""
    q = np.asarray(q)
    n, n_actions = q.shape
    explore = rng.random(n) < epsilon
    random_actions = rng.integers(0, n_actions, size=n)
    return np.where(explore, random_actions, q.argmax(axis=1))


def exploration_value(episode_index: int, start: float, decay: float, min_value: float) -> float:
    """Temperature or epsilon of an episode: ``max(min, start * decay**episode_index)``.

    ``episode_index`` counts from 0 (the first episode gets ``start``).
    """
    return max(min_value, start * decay ** episode_index)


def linear_schedule(step: int, start: float, end: float, steps: int) -> float:
    """``start`` at step 0, moving linearly to ``end`` at ``steps``, then ``end``."""
    if step >= steps:
        return end
    return start + (end - start) * (step / steps)


def hybrid_actions(net_actions: np.ndarray, classes: np.ndarray, hybrid: bool) -> np.ndarray:
    """The paper's Safe-State rule: where ``classes == SS`` (and ``hybrid``) the action is GOAL,
    "turn straight to the waypoint, move one step"; elsewhere the network's action."""
    if not hybrid:
        return np.asarray(net_actions)
    return np.where(np.asarray(classes) == SS, GOAL, net_actions)


# --------------------------------------------------------------------------- learners
CHECK_EVERY = 64  # the paper learner scans its weights for NaN/inf at least this often


def check_finite(params: mlp.Params, what: str, when: str = "after an update") -> None:
    """Raise TrainingDiverged naming the first weight array with a NaN or inf."""
    for k, p in params.items():
        if not np.isfinite(p).all():
            raise TrainingDiverged(f"{what}: non-finite values in network weights {k} {when}; "
                                   "lower agent.lr or agent.alpha, or try agent.loss=huber / "
                                   "agent.grad_clip")


def _diverged_target(y, update: int) -> TrainingDiverged:
    return TrainingDiverged(f"Q-learning target is {y} at update {update}: the network "
                            "diverged; lower agent.lr or agent.alpha, or try agent.loss=huber "
                            "/ agent.grad_clip")


def _not_an_output(action: int) -> ValueError:
    return ValueError(f"observe: a learned row has action {action}, which is not a network "
                      "output (GOAL?); exclude Safe-State rows with learn_mask")


class _Learner:
    """What both learners share: the network, acting, and the optimiser's state."""

    def __init__(self, agent_cfg, n_inputs: int, rng: np.random.Generator,
                 n_actions: int = NUM_ACTIONS):
        self.cfg = agent_cfg
        self.n_inputs = int(n_inputs)
        self.n_actions = int(n_actions)
        self.activation = agent_cfg.activation
        self.params = mlp.init_params(n_inputs, agent_cfg.hidden, n_actions,
                                      agent_cfg.activation, rng, agent_cfg.dtype)
        self.optimizer = mlp.make_optimizer(agent_cfg.optimizer, agent_cfg.lr,
                                            agent_cfg.momentum)
        self.n_updates = 0

    @property
    def lr(self) -> float:
        """The step size the next update takes (a schedule may move it)."""
        return self.optimizer.lr

    @lr.setter
    def lr(self, value: float) -> None:
        self.optimizer.lr = value

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """``obs (N,D) -> (N,A)``."""
        return mlp.forward(self.params, obs, self.activation)[0]

    def act(self, obs: np.ndarray, classes: np.ndarray, rng: np.random.Generator,
            explore_value: float = 0.0, greedy: bool = False) -> np.ndarray:
        """``obs (N,D), classes (N,) -> actions (N,)`` in 0..A-1, or GOAL in the Safe State.

        One batched forward; greedy, or Boltzmann (temperature = ``explore_value``) or
        epsilon-greedy as configured; then the hybrid rule. Random numbers are drawn for
        every row, Safe State or not, so the stream does not depend on the classes.
        """
        q = self.q_values(obs)
        if greedy:
            actions = q.argmax(axis=1)
        elif self.cfg.exploration == "boltzmann":
            actions = boltzmann(q, explore_value, rng)
        else:
            actions = epsilon_greedy(q, explore_value, rng)
        return hybrid_actions(actions, classes, self.cfg.hybrid)

    def _base_state(self) -> dict:
        d: dict = {f"params.{k}": v.copy() for k, v in self.params.items()}
        d.update({f"opt.{k}": v for k, v in self.optimizer.state_dict().items()})
        d["n_updates"] = np.array(self.n_updates, dtype=np.int64)
        return d

    def _load_base_state(self, d: dict) -> None:
        for k, p in self.params.items():
            src = np.asarray(d[f"params.{k}"])
            if src.shape != p.shape:
                raise ValueError(f"params.{k}: shape {src.shape}, this network has {p.shape}")
            p[...] = src
        self.optimizer.load_state_dict({k[4:]: v for k, v in d.items() if k.startswith("opt.")})
        self.n_updates = int(d["n_updates"])

    @staticmethod
    def _rows(learn_mask, n: int) -> np.ndarray:
        if learn_mask is None:
            return np.arange(n)
        return np.flatnonzero(learn_mask)


class PaperLearner(_Learner):
    """The paper's learner: online SGD on Eq. 4, one update per transition, no replay, no
    target network.

    With N > 1 rows (several worlds feeding one network) the N single-sample updates are
    applied one after the other in row order, each target computed with the network as the
    previous update left it: the exact generalisation of online SGD (N = 1 is the paper).
    With ``optimizer: sgd`` and no ``grad_clip`` this uses the single-action fast path;
    otherwise each sample goes through the general backward pass and the chosen optimiser.
    """

    def observe(self, obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray,
                next_obs: np.ndarray, terminated: np.ndarray,
                learn_mask: np.ndarray | None = None, ended: np.ndarray | None = None
                ) -> tuple[int, float]:
        """Learn from ``obs (N,D), actions (N,), rewards (N,), next_obs (N,D), terminated (N,)``
        on the rows where ``learn_mask (N,)`` (the network chose the action); returns
        ``(n_updates, loss_sum)``. The bootstrap is max_a' Q(s',a') of the current network,
        also when s' is a Safe State. ``ended`` (episode ends) is not needed: one-step
        targets."""
        cfg = self.cfg
        params, act = self.params, self.activation
        rows = self._rows(learn_mask, len(actions))
        fast = cfg.optimizer == "sgd" and cfg.grad_clip is None
        pair = np.empty((2, self.n_inputs), dtype=params["W1"].dtype)
        loss_sum = 0.0
        for i in rows:
            a = int(actions[i])
            if a >= self.n_actions:
                raise _not_an_output(a)
            pair[0] = obs[i]
            pair[1] = next_obs[i]
            q, cache = mlp.forward(params, pair, act)  # s and s' in one product
            q_sa = float(q[0, a])
            y = eq4_targets(q_sa, float(rewards[i]), float(q[1].max()), bool(terminated[i]),
                            cfg.alpha, cfg.gamma)
            if not math.isfinite(y):
                raise _diverged_target(y, self.n_updates)
            if fast:
                _, loss = mlp.sgd_update_single(params, pair[0], a, y, self.lr, act, cfg.loss,
                                                hidden=cache["h"][0])
            else:
                loss = self._general_step(cache, q_sa, a, y)
            loss_sum += loss
            self.n_updates += 1
        # Divergence shows in the targets first; the weights are scanned every
        # CHECK_EVERY updates (a full scan per single-sample update would cost a third of it).
        if self.n_updates // CHECK_EVERY != (self.n_updates - rows.size) // CHECK_EVERY:
            check_finite(params, "paper learner")
        return int(rows.size), loss_sum

    def _general_step(self, cache: dict, q_sa: float, a: int, y: float) -> float:
        loss, g = mlp.loss_and_grad(q_sa, y, self.cfg.loss)
        one = {"x": cache["x"][:1], "h": cache["h"][:1], "activation": cache["activation"]}
        dq = np.zeros((1, self.n_actions), dtype=one["h"].dtype)
        dq[0, a] = g
        grads = mlp.backward(self.params, one, dq)
        if self.cfg.grad_clip is not None:
            mlp.clip_grad_norm(grads, self.cfg.grad_clip)
        self.optimizer.step(self.params, grads)
        return float(loss)

    def state_dict(self) -> dict:
        """Everything needed to resume bit-exactly: params, optimiser state, update count."""
        return self._base_state()

    def load_state_dict(self, d: dict) -> None:
        self._load_base_state(d)


class DQNLearner(_Learner):
    """Beyond the paper: experience replay, a target network, minibatches, optional double-Q
    and n-step returns.

    Each ``observe`` call is one environment step of every world: the transitions of the rows
    the network chose go into the replay ring (through an n-step window when ``n_step > 1``);
    once ``learning_starts`` transitions are stored, every ``train_every``-th call makes
    ``updates_per_step`` minibatch updates of mean loss with the configured optimiser (and
    gradient clipping). The target network is copied from the online one every
    ``target_update`` updates. Targets are Eq. 4 with Q(s,a) from the online network and the
    bootstrap from the target network (double-Q: evaluated at the online network's argmax),
    discounted by gamma ** horizon; ``alpha = 1`` is the textbook DQN.
    """

    def __init__(self, agent_cfg, n_inputs: int, rng: np.random.Generator,
                 n_actions: int = NUM_ACTIONS, num_worlds: int = 1):
        super().__init__(agent_cfg, n_inputs, rng, n_actions)
        self.target = mlp.copy_params(self.params)
        self.replay = ReplayBuffer(agent_cfg.replay_size, n_inputs, agent_cfg.dtype)
        self.window = (NStepWindow(agent_cfg.n_step, num_worlds, n_inputs, agent_cfg.gamma,
                                   agent_cfg.dtype) if agent_cfg.n_step > 1 else None)
        self.sample_rng = rng.spawn(1)[0]
        self.env_steps = 0
        self.samples = 0  # transitions drawn into minibatches (for the replay ratio)

    @property
    def replay_ratio(self) -> float:
        """Samples drawn per transition stored, so far."""
        return self.samples / max(self.replay.added, 1)

    def observe(self, obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray,
                next_obs: np.ndarray, terminated: np.ndarray,
                learn_mask: np.ndarray | None = None, ended: np.ndarray | None = None
                ) -> tuple[int, float]:
        """Store the learned rows, maybe train; returns ``(n_updates, loss_sum)`` where each
        update contributes its minibatch mean loss. ``ended (N,)`` marks rows whose episode
        ended this step (terminated or truncated): the n-step window closes there."""
        cfg = self.cfg
        rows = self._rows(learn_mask, len(actions))
        actions = np.asarray(actions)
        if rows.size and int(actions[rows].max()) >= self.n_actions:
            raise _not_an_output(int(actions[rows].max()))
        if self.window is None:
            self.replay.add(np.asarray(obs)[rows], actions[rows], np.asarray(rewards)[rows],
                            np.asarray(next_obs)[rows], np.asarray(terminated)[rows])
        else:
            learn = np.zeros(len(actions), bool)
            learn[rows] = True
            ended = np.asarray(terminated) if ended is None else np.asarray(ended)
            closed = self.window.push(obs, actions, rewards, next_obs,
                                      np.asarray(terminated), ended, learn)
            if closed:
                self.replay.add(*closed)
        self.env_steps += 1
        starts = max(1, min(cfg.learning_starts, self.replay.capacity))
        if len(self.replay) < starts or self.env_steps % cfg.train_every:
            return 0, 0.0
        loss = 0.0
        for _ in range(cfg.updates_per_step):
            loss += self.update(*self.replay.sample(cfg.batch_size, self.sample_rng))
        return cfg.updates_per_step, loss

    def update(self, obs, actions, rewards, next_obs, terminated, horizon=None) -> float:
        """One minibatch step on ``(B,...)`` arrays; returns the mean loss."""
        cfg, act = self.cfg, self.activation
        n = len(actions)
        rows = np.arange(n)
        actions = actions.astype(np.intp)
        q_next_target = mlp.forward(self.target, next_obs, act)[0]
        if cfg.double_q:  # the online net picks a' (one product for s and s'), the target rates it
            q_both, cache = mlp.forward(self.params, np.concatenate((obs, next_obs)), act)
            q = q_both[:n]
            q_next = q_next_target[rows, q_both[n:].argmax(axis=1)]
        else:
            q, cache = mlp.forward(self.params, obs, act)
            q_next = q_next_target.max(axis=1)
        q_sa = q[rows, actions]
        gamma = cfg.gamma if horizon is None or cfg.n_step == 1 else cfg.gamma ** horizon
        y = eq4_targets(q_sa, rewards, q_next, terminated, cfg.alpha, gamma)
        if not np.isfinite(y).all():
            raise _diverged_target(y[~np.isfinite(y)][0], self.n_updates)
        losses, g = mlp.loss_and_grad(q_sa, y, cfg.loss)
        dq = np.zeros_like(q)
        dq[rows, actions] = g / n
        grads = mlp.backward(self.params, {"x": cache["x"][:n], "h": cache["h"][:n],
                                           "activation": act}, dq)
        if cfg.grad_clip is not None:
            mlp.clip_grad_norm(grads, cfg.grad_clip)
        self.optimizer.step(self.params, grads)
        self.n_updates += 1
        self.samples += n
        if self.n_updates % cfg.target_update == 0:
            for k, p in self.params.items():
                self.target[k][...] = p
        if self.n_updates % CHECK_EVERY == 0:
            check_finite(self.params, "dqn learner")
        return float(np.mean(losses))

    def state_dict(self) -> dict:
        """Params, optimiser, target net, replay contents and position, the n-step window,
        counters, and the replay sampler's RNG state (a JSON string)."""
        d = self._base_state()
        d.update({f"target.{k}": v.copy() for k, v in self.target.items()})
        d.update({f"replay.{k}": v for k, v in self.replay.state_dict().items()})
        if self.window is not None:
            d.update({f"window.{k}": v for k, v in self.window.state_dict().items()})
        d["env_steps"] = np.array(self.env_steps, dtype=np.int64)
        d["samples"] = np.array(self.samples, dtype=np.int64)
        d["sample_rng"] = np.array(json.dumps(self.sample_rng.bit_generator.state))
        return d

    def load_state_dict(self, d: dict) -> None:
        self._load_base_state(d)
        for k, p in self.target.items():
            p[...] = d[f"target.{k}"]
        self.replay.load_state_dict({k[7:]: v for k, v in d.items() if k.startswith("replay.")})
        if self.window is not None:
            self.window.load_state_dict({k[7:]: v for k, v in d.items()
                                         if k.startswith("window.")})
        self.env_steps = int(d["env_steps"])
        self.samples = int(d["samples"])
        self.sample_rng.bit_generator.state = json.loads(str(d["sample_rng"]))
