"""Experience replay: a ring buffer of transitions in preallocated arrays, sampled uniformly."""

from __future__ import annotations

import numpy as np


class ReplayBuffer:
    """Capacity C transitions ``(obs (D,), action, reward, next_obs (D,), terminated)``.

    Rows are written at ``pos`` and wrap around; once full, the oldest row is overwritten.
    """

    def __init__(self, capacity: int, n_inputs: int, dtype: str | np.dtype = np.float64):
        self.capacity = int(capacity)
        dtype = np.dtype(dtype)
        self.obs = np.zeros((self.capacity, n_inputs), dtype=dtype)
        self.next_obs = np.zeros((self.capacity, n_inputs), dtype=dtype)
        self.actions = np.zeros(self.capacity, dtype=np.int64)
        self.rewards = np.zeros(self.capacity, dtype=np.float64)
        self.terminated = np.zeros(self.capacity, dtype=bool)
        self.pos = 0
        self.size = 0

    def __len__(self) -> int:
        return self.size

    def add(self, obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray,
            next_obs: np.ndarray, terminated: np.ndarray) -> None:
        """Append n transitions: ``obs (n,D), actions (n,), rewards (n,), next_obs (n,D),
        terminated (n,)``, in row order (when n > C only the last C are kept)."""
        n = len(actions)
        if n == 0:
            return
        if n > self.capacity:
            obs, actions, rewards = obs[-self.capacity:], actions[-self.capacity:], rewards[-self.capacity:]
            next_obs, terminated = next_obs[-self.capacity:], terminated[-self.capacity:]
            self.pos = (self.pos + n - self.capacity) % self.capacity
            n = self.capacity
        idx = (self.pos + np.arange(n)) % self.capacity
        self.obs[idx] = obs
        self.actions[idx] = actions
        self.rewards[idx] = rewards
        self.next_obs[idx] = next_obs
        self.terminated[idx] = terminated
        self.pos = int((self.pos + n) % self.capacity)
        self.size = min(self.size + n, self.capacity)

    def sample(self, batch_size: int, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
        """Uniform with replacement: ``(obs (n,D), actions (n,), rewards (n,), next_obs (n,D),
        terminated (n,))``."""
        idx = rng.integers(0, self.size, size=batch_size)
        return (self.obs[idx], self.actions[idx], self.rewards[idx], self.next_obs[idx],
                self.terminated[idx])

    def state_dict(self) -> dict[str, np.ndarray]:
        """The filled rows and the write position (rows past ``size`` are never read)."""
        s = self.size
        return {"obs": self.obs[:s].copy(), "actions": self.actions[:s].copy(),
                "rewards": self.rewards[:s].copy(), "next_obs": self.next_obs[:s].copy(),
                "terminated": self.terminated[:s].copy(),
                "pos": np.array(self.pos, dtype=np.int64),
                "size": np.array(self.size, dtype=np.int64)}

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        s = int(state["size"])
        if s > self.capacity:
            raise ValueError(f"replay state holds {s} transitions, capacity is {self.capacity}")
        for name in ("obs", "actions", "rewards", "next_obs", "terminated"):
            getattr(self, name)[:s] = state[name]
        self.size = s
        self.pos = int(state["pos"])
