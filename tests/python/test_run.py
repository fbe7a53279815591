"""The run library's Python face: ige.train runs in this process (no child process: a test
replaces subprocess.Popen and os.fork with functions that raise), Ctrl-C (KeyboardInterrupt) stops
a run within seconds leaving it resumable and `ige train --resume` finishes it as an unbroken run
would, ige.Policy acts as `ige eval --greedy` does, policy.npz gives the C++ policy's numbers in
plain NumPy, and ige.__version__ is `ige --version`'s.

Usage: test_run.py BUILD_PYTHON_DIR IGE_BINARY
"""
import _thread
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time

PYDIR, IGE = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
sys.path.insert(0, PYDIR)
import numpy as np  # noqa: E402

import ige  # noqa: E402

SCALE = float(os.environ.get("IGE_TEST_TIMEOUT_SCALE") or 1)
failures = []


def check(cond, msg):
    if not cond:
        failures.append(msg)
        print("FAIL:", msg)


def cli(*args):
    return subprocess.run([IGE, *args], capture_output=True, text=True, timeout=600 * SCALE)


def metrics_without_times(path):
    with open(path) as f:  # env_steps, then everything after wall_s and sps
        return [",".join([r.split(",")[0]] + r.split(",")[3:]) for r in f.read().splitlines()]


def updates_without_sps(path):
    with open(path) as f:
        rows = [r.split(",") for r in f.read().splitlines()]
    col = rows[0].index("sps")
    return [r[:col] + r[col + 1:] for r in rows]


# 1. No process: ige.train trains with subprocess.Popen and os.fork raising.
real_popen, real_fork = subprocess.Popen, os.fork


def no_process(*a, **k):
    raise AssertionError("python/ige started a process")


subprocess.Popen, os.fork = no_process, no_process
tmp = tempfile.mkdtemp(prefix="ige-test-run-")
run8 = os.path.join(tmp, "deepsea8")
rows, updates = [], []
try:
    s = ige.train(scene="deepsea", size=8, method="rl", env_steps=200000, out=run8,
                  progress=rows.append, on_update=updates.append, threads=2)
except AssertionError as e:
    s = {}
    check(False, str(e))
finally:
    subprocess.Popen, os.fork = real_popen, real_fork
check(s.get("completed") is True and s.get("out") == run8, f"ige.train summary: {s}")
check(rows and rows[-1]["env_steps"] >= 200000 and "eval_success" in rows[-1],
      f"progress rows (metrics.csv's names): {rows[-1:]}")
names = ["policy_loss", "value_loss", "entropy", "approx_kl", "clip_fraction",
         "explained_variance", "learning_rate", "sps", "episode_return", "episode_length"]
check(updates and all(k in updates[-1] for k in names) and updates[-1]["update"] == len(updates),
      f"on_update rows: {updates[-1:]}")
with open(os.path.join(run8, "updates.csv")) as f:
    head = f.readline().strip().split(",")
    check(all(k in head for k in names) and len(f.read().splitlines()) == len(updates),
          f"updates.csv: {head}")

# 2. ige.Policy: solves DeepSea 8 greedily, as `ige eval --greedy` says.
policy = ige.Policy.load(run8)
env = ige.make("DeepSea-v0", size=8)
solved = 0
for seed in range(4):
    obs, _ = env.reset(seed=seed)
    done, ret = False, 0.0
    while not done:
        a = policy.predict(obs, deterministic=True)
        check(isinstance(a, int), f"predict on one observation gives an int, got {type(a)}")
        obs, r, term, trunc, _ = env.step(a)
        ret, done = ret + r, term or trunc
    solved += ret > 0.9
ev = cli("eval", "--scene", "deepsea", "--size", "8", "--policy", "checkpoint", "--checkpoint",
         run8, "--greedy", "--episodes", "4", "--json")
row = json.loads(ev.stdout.strip().splitlines()[-1]) if ev.returncode == 0 else {}
check(solved == 4 and row.get("success_rate") == 1.0,
      f"Policy.predict solved {solved}/4; ige eval --greedy: {row or ev.stderr}")
batch = np.random.default_rng(0).random((16, policy.obs_dim)).astype(np.float32)
p = policy.probabilities(batch)
check(p.shape == (16, policy.num_actions) and np.allclose(p.sum(axis=1), 1, atol=1e-5),
      f"probabilities shape {p.shape}")
check(np.array_equal(policy.predict(batch), np.argmax(p, axis=1)), "predict(batch) = argmax")
npz = os.path.join(run8, "checkpoint", "policy.npz")
q = ige.npz_probabilities(npz, batch)
check(np.abs(p - q).max() < 1e-5, f"policy.npz in NumPy vs C++: {np.abs(p - q).max()}")
sampled = ige.Policy.load(run8, seed=3).predict(batch, deterministic=False)
check(sampled.shape == (16,) and ((0 <= sampled) & (sampled < policy.num_actions)).all(),
      "predict(deterministic=False)")
try:
    policy.predict(np.zeros(policy.obs_dim + 1))
    check(False, "a wrong observation size is refused")
except ValueError as e:
    check("expected shape" in str(e), f"wrong observation size: {e}")
try:
    ige.Policy.load(tmp)
    check(False, "a folder without a checkpoint is refused")
except ValueError as e:
    check("no checkpoint" in str(e), f"no checkpoint: {e}")

# 3. Ctrl-C: a KeyboardInterrupt 1.5 s into a long run stops it within 15 s, resumable; `ige train
# --resume` finishes it with an unbroken run's metrics.csv (times aside), updates.csv (SPS aside)
# and policy.json.
cfg = dict(scene="deepsea", size=20, method="ige", env_steps=1500000, threads=2)
broken, whole = os.path.join(tmp, "broken"), os.path.join(tmp, "whole")
timer = threading.Timer(1.5, _thread.interrupt_main)
start = time.time()
timer.start()
interrupted = False
try:
    ige.train(out=broken, **cfg)
except KeyboardInterrupt:
    interrupted = True
stopped = time.time() - start
timer.cancel()
summary = json.load(open(os.path.join(broken, "summary.json")))
check(interrupted and stopped < 15 * SCALE, f"KeyboardInterrupt stopped the run in {stopped:.1f} s")
check(summary.get("completed") is False and summary.get("interrupted") is True and
      summary.get("resume") == "ige train --resume " + broken, f"interrupted summary: {summary}")
r = cli("train", "--resume", broken, "--quiet")
check(r.returncode == 0, f"ige train --resume: {r.returncode} {r.stderr[-300:]}")
ige.train(out=whole, **cfg)
check(metrics_without_times(os.path.join(broken, "metrics.csv")) ==
      metrics_without_times(os.path.join(whole, "metrics.csv")), "resumed metrics.csv")
check(updates_without_sps(os.path.join(broken, "updates.csv")) ==
      updates_without_sps(os.path.join(whole, "updates.csv")), "resumed updates.csv")
check(open(os.path.join(broken, "checkpoint", "policy.json"), "rb").read() ==
      open(os.path.join(whole, "checkpoint", "policy.json"), "rb").read(), "resumed policy.json")

# 4. Provenance: ige.__version__ and the commit are `ige --version`'s and config.json's.
v = cli("--version").stdout.strip()
check(v == f"ige {ige.__version__} (commit {ige.git_commit})", f"--version {v!r} vs the module")
cfg_json = json.load(open(os.path.join(run8, "config.json")))
check(cfg_json.get("ige", {}).get("git_commit") == ige.git_commit, f"config.json: {cfg_json.get('ige')}")

# 5. Bad input: ValueError naming the key.
for bad, word in ((dict(metod="rl"), "--metod"), (dict(env_steps="x"), "--env-steps"),
                  (dict(resume=tmp, size=8), "resume")):
    try:
        ige.train(scene="deepsea", **bad)
        check(False, f"{bad} is refused")
    except ValueError as e:
        check(word in str(e), f"{bad}: {e}")

shutil.rmtree(tmp, ignore_errors=True)
if failures:
    print(f"{len(failures)} failure(s)")
    sys.exit(1)
print("ok")
