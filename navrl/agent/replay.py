"""Experience replay: a ring buffer of transitions in preallocated arrays, and n-step returns.

Every call moves whole arrays: B worlds' transitions go in with one fancy-indexed write per
field, a minibatch comes out with one gather per field. Nothing loops over transitions.
"""

from __future__ import annotations

import numpy as np


def transition_bytes(n_inputs: int, obs_dtype: str | np.dtype) -> int:
    """Bytes one stored transition takes: obs and next_obs, action (uint8), reward (float32
    beside float32 observations, else float64), terminated (bool) and horizon (uint8)."""
    reward = np.dtype(np.float32 if np.dtype(obs_dtype) == np.float32 else np.float64)
    return 2 * n_inputs * np.dtype(obs_dtype).itemsize + 1 + reward.itemsize + 1 + 1


class ReplayBuffer:
    """Capacity C transitions ``(obs (D,), action, reward, next_obs (D,), terminated, horizon)``.

    Rows are written at ``pos`` and wrap around; once full, the oldest row is overwritten.
    ``horizon`` is the number of steps the reward sums (1 unless n-step returns are on): the
    bootstrap is discounted by gamma ** horizon.

    Observations are stored in ``obs_dtype``: the network's float type, so that storing them
    loses nothing the network would have kept (a float32 network casts its inputs to float32
    anyway). Rewards are float32 beside float32 observations, else float64.
    """

    def __init__(self, capacity: int, n_inputs: int, obs_dtype: str | np.dtype = np.float64):
        self.capacity = int(capacity)
        obs_dtype = np.dtype(obs_dtype)
        reward_dtype = np.float32 if obs_dtype == np.float32 else np.float64
        self.obs = np.zeros((self.capacity, n_inputs), dtype=obs_dtype)
        self.next_obs = np.zeros((self.capacity, n_inputs), dtype=obs_dtype)
        self.actions = np.zeros(self.capacity, dtype=np.uint8)
        self.rewards = np.zeros(self.capacity, dtype=reward_dtype)
        self.terminated = np.zeros(self.capacity, dtype=bool)
        self.horizon = np.ones(self.capacity, dtype=np.uint8)
        self.pos = 0
        self.size = 0
        self.added = 0  # transitions ever added (for the replay ratio)

    def __len__(self) -> int:
        return self.size

    @property
    def nbytes(self) -> int:
        return sum(getattr(self, k).nbytes for k in self._FIELDS)

    _FIELDS = ("obs", "actions", "rewards", "next_obs", "terminated", "horizon")

    def add(self, obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray,
            next_obs: np.ndarray, terminated: np.ndarray, horizon: np.ndarray | None = None
            ) -> None:
        """Append n transitions: ``obs (n,D), actions (n,), rewards (n,), next_obs (n,D),
        terminated (n,)``, optional ``horizon (n,)``, in row order (when n > C only the last C
        are kept)."""
        n = len(actions)
        if n == 0:
            return
        self.added += n
        fields = [obs, actions, rewards, next_obs, terminated,
                  np.ones(n, np.uint8) if horizon is None else horizon]
        if n > self.capacity:
            fields = [x[-self.capacity:] for x in fields]
            self.pos = (self.pos + n - self.capacity) % self.capacity
            n = self.capacity
        end = self.pos + n
        if end <= self.capacity:  # one contiguous block: slices, no index array
            where = slice(self.pos, end)
            for name, x in zip(self._FIELDS, fields):
                getattr(self, name)[where] = x
        else:
            idx = (self.pos + np.arange(n)) % self.capacity
            for name, x in zip(self._FIELDS, fields):
                getattr(self, name)[idx] = x
        self.pos = int(end % self.capacity)
        self.size = min(self.size + n, self.capacity)

    def sample(self, batch_size: int, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
        """Uniform with replacement: ``(obs (n,D), actions (n,), rewards (n,), next_obs (n,D),
        terminated (n,), horizon (n,))``."""
        idx = rng.integers(0, self.size, size=batch_size)
        return tuple(getattr(self, name)[idx] for name in self._FIELDS)

    def state_dict(self) -> dict[str, np.ndarray]:
        """The filled rows and the write position (rows past ``size`` are never read)."""
        s = self.size
        d = {name: getattr(self, name)[:s].copy() for name in self._FIELDS}
        d.update(pos=np.array(self.pos, dtype=np.int64), size=np.array(s, dtype=np.int64),
                 added=np.array(self.added, dtype=np.int64))
        return d

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        s = int(state["size"])
        if s > self.capacity:
            raise ValueError(f"replay state holds {s} transitions, capacity is {self.capacity}")
        for name in self._FIELDS:
            getattr(self, name)[:s] = state[name]
        self.size = s
        self.pos = int(state["pos"])
        self.added = int(state["added"])


class NStepWindow:
    """Turns B worlds' one-step transitions into n-step ones, all worlds at once.

    Each world keeps up to n open windows, one per recent step where it learned (the network
    chose the action). Every step adds ``gamma**age * reward`` to each open window of that
    world; a window closes after n steps, or at the world's episode end (shorter: its horizon
    is the steps it saw). A closed window is the transition ``(obs where it opened, its action,
    the discounted sum, the observation reached, terminated, horizon)``; n = 1 gives the
    one-step transitions unchanged.
    """

    def __init__(self, n: int, num_worlds: int, n_inputs: int, gamma: float,
                 obs_dtype: str | np.dtype = np.float64):
        self.n, self.gamma = int(n), float(gamma)
        b = int(num_worlds)
        reward_dtype = np.float32 if np.dtype(obs_dtype) == np.float32 else np.float64
        self.obs = np.zeros((self.n, b, n_inputs), dtype=obs_dtype)
        self.actions = np.zeros((self.n, b), dtype=np.uint8)
        self.ret = np.zeros((self.n, b), dtype=reward_dtype)
        self.age = np.zeros((self.n, b), dtype=np.int64)
        self.open = np.zeros((self.n, b), dtype=bool)
        self.slot = 0

    def push(self, obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray,
             next_obs: np.ndarray, terminated: np.ndarray, ended: np.ndarray,
             learn: np.ndarray) -> tuple[np.ndarray, ...]:
        """One step of every world: ``obs (B,D)`` acted on with ``actions (B,)``, giving
        ``rewards (B,)`` and ``next_obs (B,D)``; ``terminated (B,)``, ``ended (B,)`` (the
        episode ended: terminated or truncated), ``learn (B,)`` (open a window here).
        Returns the closed windows as ``(obs, actions, rewards, next_obs, terminated,
        horizon)`` arrays, oldest window first, worlds in row order within a window age."""
        s = self.slot
        self.obs[s] = obs
        self.actions[s] = np.where(learn, actions, 0)
        self.ret[s] = 0.0
        self.age[s] = 0
        self.open[s] = learn
        # every open window takes this step's reward, discounted by its age
        self.ret += np.where(self.open, self.gamma ** self.age, 0.0) * rewards
        self.age += self.open
        close = self.open & ((self.age >= self.n) | ended)
        self.slot = (s + 1) % self.n
        if not close.any():
            return ()
        # oldest first: slots in the order they were opened, starting after this one
        order = (self.slot + np.arange(self.n)) % self.n
        k, w = np.nonzero(close[order])
        k = order[k]
        self.open[k, w] = False
        return (self.obs[k, w], self.actions[k, w], self.ret[k, w], next_obs[w],
                terminated[w], self.age[k, w].astype(np.uint8))

    def state_dict(self) -> dict[str, np.ndarray]:
        return {"obs": self.obs.copy(), "actions": self.actions.copy(), "ret": self.ret.copy(),
                "age": self.age.copy(), "open": self.open.copy(),
                "slot": np.array(self.slot, np.int64)}

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        for name in ("obs", "actions", "ret", "age", "open"):
            getattr(self, name)[...] = state[name]
        self.slot = int(state["slot"])
