"""ige.train: one `ige train` run of the C++ trainer, in a child process of the built `ige`
executable (the same binary, flags and outputs as the command line), returning its summary."""
import json
import os
import subprocess
import tempfile

from .registry import flag_text


def _ige_binary():
    here = os.path.dirname(os.path.abspath(__file__))
    for cand in (os.environ.get("IGE_BINARY", ""),
                 os.path.join(here, "..", "..", "ige")):  # build/python/ige -> build/ige
        if cand and os.path.isfile(cand) and os.access(cand, os.X_OK):
            return os.path.abspath(cand)
    raise FileNotFoundError("the ige executable was not found next to the module (build/ige); "
                            "set IGE_BINARY to its path")


def train(scene="deepsea", out=None, progress=None, **config):
    """Trains like `ige train --scene SCENE --KEY VALUE ... --out OUT` (keys with `_` for `-`:
    `method="ige"`, `env_steps=200000`, `size=8`, `llm_error_rate=0.1` ...) and returns
    summary.json as a dict, with "out" the run folder (a new temporary folder when `out` is None;
    it is kept). `progress(row)`: called with each evaluation's progress line as a dict of its
    key=value fields. A bad key or value raises ValueError with the command's one-line message."""
    args = [_ige_binary(), "train", "--scene", str(scene)]
    for key, value in config.items():
        args += ["--" + key.replace("_", "-"), flag_text(key, value, lists=True)]
    if out is None:
        out = tempfile.mkdtemp(prefix="ige-train-")
    args += ["--out", str(out)]
    p = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    lines = []
    for line in p.stderr:
        lines.append(line.rstrip("\n"))
        if progress is not None and "steps=" in line:
            row = {}
            for tok in line.split():
                if "=" in tok:
                    k, v = tok.split("=", 1)
                    try:
                        row[k] = float(v) if any(c in v for c in ".en") else int(v)
                    except ValueError:
                        row[k] = v
            progress(row)
    rc = p.wait()
    if rc == 2:
        raise ValueError(lines[-1] if lines else f"ige train: exit {rc}")
    if rc != 0:
        raise RuntimeError(f"ige train: exit {rc}: " + " | ".join(lines[-3:]))
    with open(os.path.join(out, "summary.json")) as f:
        summary = json.load(f)
    summary["out"] = os.path.abspath(out)
    return summary
