"""A standard Gymnasium training script (it never imports ige): random-policy rollouts over a
SyncVectorEnv of gym.make(env_id) envs. Usage: gym_script.py ENV_ID [KEY=VALUE ...]"""
import sys

import gymnasium as gym
import numpy as np

env_id = sys.argv[1]
kwargs = dict(a.split("=", 1) for a in sys.argv[2:])
kwargs = {k: int(v) if v.isdigit() else v for k, v in kwargs.items()}
envs = gym.vector.SyncVectorEnv([lambda: gym.make(env_id, **kwargs) for _ in range(4)])
assert isinstance(envs.single_action_space, gym.spaces.Discrete), "only discrete action space is supported"
obs, _ = envs.reset(seed=1)
rng = np.random.default_rng(0)
episodes, returns = 0, np.zeros(envs.num_envs)
for _ in range(200):
    obs, reward, terminated, truncated, infos = envs.step(rng.integers(envs.single_action_space.n, size=envs.num_envs))
    returns += reward
    for i in np.flatnonzero(terminated | truncated):
        episodes += 1
        returns[i] = 0
envs.close()
print(f"episodes={episodes} obs_shape={obs.shape}")
