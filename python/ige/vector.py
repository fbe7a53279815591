"""ige.vector.make: a whole batch of one scene as a Gymnasium 0.29 VectorEnv, stepped in one C++
call with the GIL released.

The arrays that reset and step return (observations, rewards, terminated, truncated) are
read-only numpy views of the engine's own buffers: the same memory every step, overwritten by
the next step (copy what you keep). Rewards are float32. Finished envs reset in the same step, as
Gymnasium 0.29's SyncVectorEnv does: the returned observation is the new episode's first one,
and `info` then has `final_observation` and `final_info` (object arrays, the finished envs'
last observation and {"is_success": bool}) with their `_final_observation` / `_final_info`
masks. reset(seed=s) seeds env i with s + i, like SyncVectorEnv over single envs.

Unlike SyncVectorEnv's fresh objects, a `final_observation` entry is a read-only view of env i's
row in a buffer of this env's own, overwritten when env i's next episode ends (copy what you
keep), and a `final_info` entry is one of two shared read-only dicts (dict(d) for a mutable
copy): so the info of thousands of episodes ending at once costs a few array operations, not a
Python object per episode.
"""
import secrets

import numpy as np

from . import spaces
from .registry import make_handle

try:
    import gymnasium as _gym
    from gymnasium.vector.utils import batch_space as _batch_space
    _Base = _gym.vector.VectorEnv
except ImportError:
    _gym = None
    _Base = object


class _FinalInfo(dict):
    """A `final_info` entry: read-only, since one object serves every env with the same value."""
    __slots__ = ()

    def _read_only(self, *args, **kwargs):
        raise TypeError("final_info entries are shared and read-only; take dict(entry) to change one")

    __setitem__ = __delitem__ = update = pop = popitem = clear = setdefault = _read_only
    __ior__ = _read_only

    def __reduce__(self):  # copy / pickle as the plain dict it holds
        return (dict, (dict(self),))


_INFO = {False: _FinalInfo(is_success=False), True: _FinalInfo(is_success=True)}


class IgeVectorEnv(_Base):
    def __init__(self, env_id, num_envs=1, threads=1, seed=None, final_info=True, **kwargs):
        self._h = make_handle(env_id, num_envs, threads, **kwargs)
        single_obs = spaces.from_dict(self._h.observation_space)
        single_act = spaces.from_dict(self._h.action_space)
        if _gym is not None:
            super().__init__(num_envs, single_obs, single_act)
        else:
            self.num_envs = num_envs
            self.single_observation_space = single_obs
            self.single_action_space = single_act
            self.observation_space = single_obs  # plain spaces: no batched form
            self.action_space = single_act
            self.closed = False
        self.env_id = env_id
        self.threads = threads
        self.action_names = list(self._h.action_space["labels"])
        self._seed = seed
        self._started = False
        self._actions = None
        # The engine's buffers, viewed once: their data pointers never change.
        self._obs = self._h.observations()
        self._final_obs = self._h.final_observations()
        self._rew = self._h.rewards()
        self._term = self._h.terminated()
        self._trunc = self._h.truncated()
        self._success = self._h.successes()
        self._final_info = bool(final_info)
        # final_* entries: one row view per env of our own copy of the final rows, made once; the
        # two shared info dicts.
        self._final_copy = np.zeros(self._final_obs.shape, dtype=self._final_obs.dtype)
        self._final_rows = np.empty(num_envs, dtype=object)
        for i in range(num_envs):
            row = self._final_copy[i]
            row.flags.writeable = False
            self._final_rows[i] = row
        self._row_shape = (num_envs,) + (1,) * (self._final_obs.ndim - 1)
        self._info_false = np.full(num_envs, _INFO[False], dtype=object)
        self._info_true = np.full(num_envs, _INFO[True], dtype=object)

    # Gymnasium 0.29's VectorEnv API ------------------------------------------------------------
    def reset(self, *, seed=None, options=None):
        self.reset_async(seed=seed, options=options)
        return self.reset_wait(seed=seed, options=options)

    def reset_async(self, seed=None, options=None):
        if options:
            raise ValueError(f"reset: options {sorted(options)} are not supported; allowed: none")
        if seed is None and not self._started and self._seed is not None:
            seed = self._seed
        if seed is None:
            if self._started:
                for i in range(self.num_envs):
                    self._h.reset_next(i)
            else:
                base = secrets.randbits(62)
                self._h.reset([base + i for i in range(self.num_envs)])
        else:
            if isinstance(seed, (list, tuple)):
                if len(seed) != self.num_envs:
                    raise ValueError(f"reset: {len(seed)} seeds for {self.num_envs} envs")
                seeds = [int(s) for s in seed]
            else:
                seeds = [int(seed) + i for i in range(self.num_envs)]
            self._h.reset(seeds)
        self._started = True

    def reset_wait(self, seed=None, options=None):
        return self._obs, {}

    def step_async(self, actions):
        if not self._started:
            raise RuntimeError("step before reset: call reset() first")
        if not isinstance(actions, np.ndarray):
            actions = np.asarray(actions)
        if actions.dtype.kind not in "iub":
            raise TypeError(f"step: actions must be integers, got dtype {actions.dtype}")
        if actions.shape != (self.num_envs,):
            raise ValueError(f"step: actions of shape {actions.shape}; expected ({self.num_envs},)")
        self._actions = actions

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait without step_async")
        actions, self._actions = self._actions, None
        info = {}
        if self._h.step(actions) and self._final_info:
            # Episodes ended: Gymnasium 0.29's final_* entries, from whole-array operations.
            done = self._term | self._trunc
            np.copyto(self._final_copy, self._final_obs, where=done.reshape(self._row_shape))
            final_obs = np.where(done, self._final_rows, None)
            final_info = np.where(done, np.where(self._success, self._info_true, self._info_false),
                                  None)
            info = {"final_observation": final_obs, "_final_observation": done,
                    "final_info": final_info, "_final_info": done.copy()}
        return self._obs, self._rew, self._term, self._trunc, info

    def step(self, actions):
        self.step_async(actions)
        return self.step_wait()

    def close_extras(self, **kwargs):
        pass

    def close(self, **kwargs):
        self.closed = True

    # ige's own --------------------------------------------------------------------------------
    def state_text(self, i):
        """phi(s) of env i: its current state as the LLM rater reads it."""
        return self._h.state_text(i)

    @property
    def final_observations(self):
        """Read-only view: the last observation of each env whose episode ended in the last step."""
        return self._final_obs

    @property
    def successes(self):
        """Read-only view: whether the episode that ended in the last step reached the goal."""
        return self._success

    def state_hash(self):
        return self._h.state_hash()


def make(env_id, num_envs=1, threads=1, seed=None, final_info=True, **kwargs):
    """`num_envs` instances of `env_id` (e.g. "ige:DeepSea-v0") on `threads` threads; keyword
    arguments are the scene's flags (`size=64`, `case=7`, `noise_cm=0.5` ...). `seed` seeds the
    first seedless reset. `final_info=False`: no final_* entries in `info`; read the finished
    envs' rows from `final_observations` and `successes` (views, valid where terminated |
    truncated) instead."""
    return IgeVectorEnv(env_id, num_envs=num_envs, threads=threads, seed=seed,
                        final_info=final_info, **kwargs)
