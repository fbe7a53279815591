"""Env ids -> scenes, and keyword arguments -> scene flags (checked against the scene's own)."""
from . import _ige

# id -> (scene, fixed flags); a keyword argument overrides a fixed flag of the same name.
ENV_IDS = {
    "DeepSea-v0": ("deepsea", {"variant": "paper"}),
    "DeepSeaBsuite-v0": ("deepsea", {"variant": "bsuite"}),
    "Roman-v0": ("roman", {}),
}


def scene_flags(scene):
    """A scene's flags: {name: (help, default)}, names as on the command line (with dashes)."""
    return _ige.scene_flags(scene)


def flag_text(key, value, lists=False):
    """A keyword argument's value as command-line text; `lists`: a list or tuple becomes
    comma-separated text (the trainer's list flags)."""
    if lists and isinstance(value, (list, tuple)):
        return ",".join(flag_text(key, v) for v in value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float, str)):
        return str(value)
    try:  # numpy scalars
        import numpy as np
        if isinstance(value, np.generic):
            return str(value.item())
    except ImportError:
        pass
    raise TypeError(f"{key}: expected a number, a bool or a string" + (", or a list" if lists else "")
                    + f", got {type(value).__name__}")


def resolve(env_id):
    """(scene, fixed flags) of an env id, "ige:" prefix allowed."""
    if not isinstance(env_id, str):
        raise TypeError(f"env_id: expected a string such as 'ige:DeepSea-v0', got {type(env_id).__name__}")
    name = env_id[4:] if env_id.startswith("ige:") else env_id
    if name not in ENV_IDS:
        raise ValueError(f"env_id {env_id!r} is not an ige env; allowed: " +
                         ", ".join("ige:" + k for k in ENV_IDS))
    return ENV_IDS[name]


def make_handle(env_id, num_envs, threads, **kwargs):
    """The C++ vector env of `env_id` with the keyword arguments as scene flags."""
    scene, fixed = resolve(env_id)
    allowed = scene_flags(scene)
    flags = dict(fixed)
    for key, value in kwargs.items():
        flag = key.replace("_", "-")
        if flag not in allowed:
            raise ValueError(f"{key}: not a flag of {env_id}; allowed: " +
                             ", ".join(sorted(k.replace("-", "_") for k in allowed)))
        flags[flag] = flag_text(key, value)
    for name, value in (("num_envs", num_envs), ("threads", threads)):
        if isinstance(value, bool) or not isinstance(value, int):
            raise TypeError(f"{name}: expected an int, got {type(value).__name__}")
        if value < 1:
            raise ValueError(f"{name}: must be at least 1, got {value}")
    return _ige.VecEnvHandle(scene, flags, num_envs, threads)
