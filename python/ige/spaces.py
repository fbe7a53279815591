"""Spaces: Gymnasium's when it is installed, else plain classes with the same attributes."""
import numpy as np

try:
    import gymnasium as _gym
except ImportError:
    _gym = None


class Discrete:
    """Plain stand-in for gymnasium.spaces.Discrete (n, dtype, shape, sample, contains)."""

    def __init__(self, n, seed=None):
        self.n = int(n)
        self.shape = ()
        self.dtype = np.dtype(np.int64)
        self._rng = np.random.default_rng(seed)

    def sample(self):
        return np.int64(self._rng.integers(self.n))

    def contains(self, x):
        try:
            return 0 <= int(x) < self.n and int(x) == x
        except (TypeError, ValueError):
            return False

    __contains__ = contains

    def __repr__(self):
        return f"Discrete({self.n})"


class Box:
    """Plain stand-in for gymnasium.spaces.Box (low, high, shape, dtype, sample, contains)."""

    def __init__(self, low, high, shape, dtype=np.float32, seed=None):
        self.shape = tuple(shape)
        self.dtype = np.dtype(dtype)
        self.low = np.broadcast_to(np.asarray(low, dtype=self.dtype), self.shape).copy()
        self.high = np.broadcast_to(np.asarray(high, dtype=self.dtype), self.shape).copy()
        self._rng = np.random.default_rng(seed)

    def sample(self):
        return self._rng.uniform(self.low, self.high).astype(self.dtype)

    def contains(self, x):
        x = np.asarray(x)
        return x.shape == self.shape and bool(np.all(x >= self.low) and np.all(x <= self.high))

    __contains__ = contains

    def __repr__(self):
        return f"Box({self.shape}, {self.dtype})"


def from_dict(d):
    """A space from the engine's description ({kind, shape, n, low, high, labels})."""
    if d["kind"] == "discrete":
        return _gym.spaces.Discrete(d["n"]) if _gym else Discrete(d["n"])
    shape = tuple(d["shape"])
    low = np.asarray(d["low"], dtype=np.float32).reshape(shape)
    high = np.asarray(d["high"], dtype=np.float32).reshape(shape)
    if _gym:
        return _gym.spaces.Box(low=low, high=high, shape=shape, dtype=np.float32)
    return Box(low, high, shape)
