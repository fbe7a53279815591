"""Videos of a single env's episodes from Python: the encoder `ige render --video` uses (H.264
MP4 through libavcodec, GIF through giflib), fed the env's `render()` frames.

    import ige
    env = ige.make("DeepSea-v0", size=8, render_mode="rgb_array")
    ige.record(env, "deepsea.gif", episodes=2, fps=4)                  # uniform random actions
    ige.record(env, "trained.mp4", policy=ige.Policy.load("runs/x"))   # a trained run's model

The file appears under its name only once whole (written to a temporary name, renamed at the
end). For the HUD, camera presets and `--every` inside ROMAN decisions, use `ige render --video`.
"""
import numpy as np

from . import _ige


def record(env, path, policy=None, episodes=1, fps=None, seed=0, max_steps=None):
    """Plays `episodes` episodes of `env` (an ige.make(..., render_mode="rgb_array") env) and
    writes every frame, the reset state included, to `path` (.mp4 or .gif). `policy`: None
    (uniform random actions, seeded), a callable obs -> action, or an ige.Policy (its greedy
    action). `fps`: default the env's metadata["render_fps"]. Returns a dict with the path,
    frames, episodes, successes and the encoder."""
    if getattr(env, "render_mode", None) != "rgb_array":
        raise ValueError("record: the env must be made with render_mode='rgb_array'")
    if episodes < 1:
        raise ValueError("record: episodes must be at least 1, got %r" % (episodes,))
    fps = float(fps if fps is not None else env.metadata.get("render_fps", 4))
    rng = np.random.default_rng(seed)
    if policy is None:
        act = lambda obs: int(rng.integers(env.action_space.n))
    elif hasattr(policy, "predict"):
        act = lambda obs: int(policy.predict(obs, deterministic=True))
    else:
        act = policy
    writer, successes = None, 0
    for e in range(episodes):
        obs, _ = env.reset(seed=seed + e)
        done, steps = False, 0
        while True:
            frame = env.render()
            if writer is None:
                writer = _ige.VideoWriter(str(path), frame.shape[1], frame.shape[0], fps)
            writer.add(frame)
            if done or (max_steps is not None and steps >= max_steps):
                break
            obs, _, term, trunc, info = env.step(act(obs))
            steps += 1
            done = term or trunc
            if done:
                successes += int(bool(info.get("is_success", False)))
    writer.finish()
    return {"path": str(path), "frames": writer.frames, "episodes": episodes,
            "successes": successes, "encoder": writer.encoder}
