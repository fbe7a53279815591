"""ige.Policy: a trained policy (an `ige train` run's checkpoint) acting on observations, through the
same C++ code as `ige eval --policy checkpoint` (so the same numbers), and `npz_probabilities`, the
same policy in plain NumPy from DIR/checkpoint/policy.npz (no ige needed: the format's reference)."""
import os

import numpy as np

from . import _ige


class Policy:
    """`Policy.load(run_dir)`: the actor of DIR/checkpoint/policy.json over its observation
    normaliser. Observations are raw, as the env gives them: one (shape (obs_dim,)) or a batch
    (shape (N, obs_dim))."""

    def __init__(self, handle, path, seed=None):
        self._p = handle
        self.path = path
        self._rng = np.random.default_rng(seed)

    @classmethod
    def load(cls, run_dir, seed=None):
        """The policy of a run folder (or its checkpoint/ folder, or the policy.json file).
        `seed` seeds the generator predict(deterministic=False) samples with. A folder without a
        checkpoint raises ValueError naming it."""
        return cls(_ige.CheckpointPolicy.load(os.fspath(run_dir)), os.fspath(run_dir), seed)

    @property
    def obs_dim(self):
        return self._p.obs_dim

    @property
    def num_actions(self):
        return self._p.num_actions

    @property
    def info(self):
        """{"scene", "variant", "method", "action_names", "env_steps"} of the checkpoint."""
        return self._p.info

    def probabilities(self, obs):
        """softmax(logits): shape (num_actions,) for one observation, (N, num_actions) for N."""
        obs = np.asarray(obs, dtype=np.float32)
        p = self._p.probabilities(obs)
        return p[0] if obs.ndim == 1 else p

    def predict(self, obs, deterministic=True):
        """The action for one observation (an int), or an int array for a batch: the argmax (first
        maximum on ties, as `ige eval --greedy`) when `deterministic`, else a draw from
        probabilities() with this policy's generator."""
        obs = np.asarray(obs, dtype=np.float32)
        if deterministic:
            a = self._p.act(obs)
        else:
            p = np.atleast_2d(self._p.probabilities(obs)).astype(np.float64)
            u = self._rng.random(p.shape[0])
            a = np.minimum((np.cumsum(p, axis=1) < (u * p.sum(axis=1))[:, None]).sum(axis=1),
                           p.shape[1] - 1).astype(np.int32)
        return int(a[0]) if obs.ndim == 1 else a

    def __repr__(self):
        i = self.info
        return (f"Policy({self.path!r}: {i['scene']} {i['variant']}, {i['method']}, "
                f"{i['env_steps']} env steps)")


def npz_probabilities(npz_path, obs):
    """The action probabilities of the policy in a policy.npz (what `ige train` writes beside
    policy.json), computed in NumPy alone: z = clip((obs - obs_mean) / sqrt(obs_var + 1e-8),
    -obs_clip, obs_clip) when norm_obs, then tanh layers and a linear last layer, softmax."""
    z = np.load(npz_path)
    x = np.atleast_2d(np.asarray(obs, dtype=np.float64))
    if bool(z["norm_obs"]):
        c = float(z["obs_clip"])
        x = np.clip((x - z["obs_mean"]) / np.sqrt(z["obs_var"] + 1e-8), -c, c)
    layers = sum(1 for k in z.files if k.startswith("actor_w"))
    h = x.astype(np.float32)
    for i in range(layers):
        h = h @ z[f"actor_w{i}"] + z[f"actor_b{i}"]
        if i + 1 < layers:
            h = np.tanh(h)
    h = h - h.max(axis=1, keepdims=True)
    p = np.exp(h)
    p /= p.sum(axis=1, keepdims=True)
    return p[0] if np.ndim(obs) == 1 else p
