"""ige.train: one training run of the C++ run library, in this process (no child process): the same
config, outputs and numbers as `ige train`, with the GIL released while it trains."""
import os
import tempfile

from . import _ige
from .registry import flag_text


def train(scene="deepsea", out=None, progress=None, on_update=None, resume=None, threads=None,
          force=False, **config):
    """Trains like `ige train --scene SCENE --KEY VALUE ... --out OUT` (keys with `_` for `-`:
    `method="ige"`, `env_steps=200000`, `size=8`, `llm_error_rate=0.1`, `lambda_=0.5` or
    `**{"lambda": 0.5}` ...) and returns summary.json as a dict, with "out" the run folder (a new
    temporary folder when `out` is None; it is kept).

    `progress(row)`: called after each evaluation with metrics.csv's row as a dict (env_steps,
    wall_s, sps, eval_return, eval_success, train_return, ...). `on_update(row)`: after each PPO
    update with updates.csv's row (policy_loss, value_loss, entropy, approx_kl, clip_fraction,
    explained_variance, learning_rate, sps, episodes, episode_return, episode_length).

    Ctrl-C (KeyboardInterrupt), or an exception raised by a callback, stops the run at the end of
    the current update, leaves it resumable (summary.json says "interrupted": true) and is raised
    again; `train(resume=DIR)` or `ige train --resume DIR` finishes it as an unbroken run would.
    `resume=DIR` takes the run's own config (only `threads` may be given beside it).

    An `out` that holds another run raises ValueError (as `ige train --out` exits 2), unless
    `force=True`, which deletes that run first. A bad key or value raises ValueError with the
    command line's one-line message."""
    if resume is not None:
        if config or out is not None:
            raise ValueError("resume: the run's config comes from DIR/config.json; give only "
                             "threads beside it")
        return _ige.train("", {}, "", os.fspath(resume), int(threads or 0), False, progress,
                          on_update)
    keys = {}
    for key, value in config.items():
        name = "lambda" if key == "lambda_" else key
        keys[name] = flag_text(key, value, lists=True)
    if threads is not None:
        keys["threads"] = flag_text("threads", threads)
    if out is None:
        out = tempfile.mkdtemp(prefix="ige-train-")
    return _ige.train(str(scene), keys, os.fspath(out), "", 0, bool(force), progress, on_update)
