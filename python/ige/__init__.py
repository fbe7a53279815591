"""ige: the engine's scenes as Gymnasium 0.29 envs and vector envs, over the engine's own buffers.

    import ige
    envs = ige.vector.make("ige:DeepSea-v0", num_envs=4096, threads=2, seed=0, size=64)
    obs, info = envs.reset(seed=0)          # numpy views of the engine's buffers (no copy)
    obs, rew, term, trunc, info = envs.step(actions)   # one C++ call, the GIL released
    summary = ige.train(scene="deepsea", size=8, method="ige", env_steps=200000, out="runs/x")
    policy = ige.Policy.load("runs/x"); policy.predict(obs[0], deterministic=True)

`gymnasium.make("ige:DeepSea-v0", size=64)`, `"ige:DeepSeaBsuite-v0"` and `"ige:Roman-v0"` (case,
noise_cm, arm, ...) work when Gymnasium is installed; without it the same classes work with plain
spaces (ige.spaces). Keyword arguments are the scene's flags with `_` for `-` (`ige train --scene
S --help` lists them); an unknown one raises ValueError naming the allowed ones.
"""
from . import _ige
from .registry import ENV_IDS, make_handle, scene_flags
from . import spaces
from . import envs as _envs
from . import vector
from .training import train
from .policy import Policy, npz_probabilities
from . import llm
from .video import record

__version__ = _ige.version()
git_commit = _ige.git_commit()

IgeEnv = _envs.IgeEnv
__all__ = ["ENV_IDS", "IgeEnv", "make", "vector", "spaces", "scene_flags", "train", "Policy",
           "npz_probabilities", "llm", "record", "__version__", "git_commit"]


def make(env_id, **kwargs):
    """A single env (what `gymnasium.make("ige:" + env_id)` builds, without Gymnasium's wrappers)."""
    return IgeEnv(env_id=env_id, **kwargs)


def _register():
    try:
        import gymnasium
    except ImportError:
        return
    for env_id in ENV_IDS:
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point="ige.envs:IgeEnv",
                               kwargs={"env_id": env_id})


_register()
