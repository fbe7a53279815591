"""IgeEnv: one instance of an engine scene as a Gymnasium 0.29 Env (observations copied, so a
kept observation stays valid; the vector env in ige.vector is the zero-copy one)."""
import numpy as np

from . import spaces
from .registry import make_handle

try:
    import gymnasium as _gym
    _Base = _gym.Env
except ImportError:
    _gym = None
    _Base = object


class IgeEnv(_Base):
    """`env_id` one of ige.ENV_IDS; keyword arguments are the scene's flags (`_` for `-`).

    reset(seed=s) starts the episode a vector env's env i starts with reset(seed=s - i); a
    seedless reset after an episode's end continues the env's own stream as the vector env's
    automatic reset does, so a SyncVectorEnv of these equals ige.vector.make step for step.
    The final step's info has `is_success` (judged on the task state the episode ended in).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, env_id="DeepSea-v0", render_mode=None, width=320, height=240, **kwargs):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode {render_mode!r}: allowed: None, 'rgb_array'")
        self.render_mode = render_mode
        self._size = (int(width), int(height))
        self._h = make_handle(env_id, 1, 1, **kwargs)
        self.env_id = env_id
        self.observation_space = spaces.from_dict(self._h.observation_space)
        self.action_space = spaces.from_dict(self._h.action_space)
        self.action_names = list(self._h.action_space["labels"])
        self._act = np.zeros(1, dtype=np.int64)
        self._started = False
        self._pending = False  # an episode ended and the engine already started the next one
        self._ret = 0.0
        if _gym is None:
            self._np_random = None

    @property
    def unwrapped(self):
        return self

    def reset(self, *, seed=None, options=None):
        if _gym is not None:
            super().reset(seed=seed)
        if options:
            raise ValueError(f"reset: options {sorted(options)} are not supported; allowed: none")
        if seed is not None:
            self._h.reset([int(seed)])
        elif not self._started:
            if _gym is not None:
                first = int(self.np_random.integers(0, 2**63 - 1))
            else:
                first = int(np.random.default_rng().integers(0, 2**63 - 1))
            self._h.reset([first])
        elif not self._pending:
            self._h.reset_next(0)
        self._started = True
        self._pending = False
        self._ret = 0.0
        return self._h.observations()[0].copy(), {}

    def step(self, action):
        if not self._started:
            raise RuntimeError("step before reset: call reset() first")
        if self._pending:
            raise RuntimeError("step after the episode ended: call reset() first")
        self._act[0] = int(action)
        self._h.step(self._act)
        reward = float(self._h.rewards()[0])
        terminated = bool(self._h.terminated()[0])
        truncated = bool(self._h.truncated()[0])
        self._ret += reward
        info = {}
        if terminated or truncated:
            self._pending = True
            info["is_success"] = bool(self._h.is_success(0, self._ret))
            obs = self._h.final_observations()[0].copy()
        else:
            obs = self._h.observations()[0].copy()
        return obs, reward, terminated, truncated, info

    def state_text(self):
        """phi(s): the current state as the LLM rater reads it."""
        return self._h.state_text(0)

    def render(self):
        """rgb_array: the current state as an RGB frame (OSMesa, the scene's default view),
        height x width x 3 uint8; None without render_mode."""
        if self.render_mode != "rgb_array":
            return None
        return self._h.render(0, *self._size)

    def close(self):
        pass
