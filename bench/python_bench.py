"""The Python vector env against the C++ bench of the same env, in one process (issue "Python").

Steps `ige.vector.make("ige:DeepSea-v0", ...)` with pre-drawn random numpy actions (the
Gymnasium VectorEnv step with its final_* info, the same with `final_info=False`, and the raw
handle without the Gymnasium layer), then the same env in a C++ loop over the same actions in
this process (`cpp_loop`: VecEnv::step and nothing else, the GIL released, as `ige bench deepsea`
times it), and prints one JSON row with `ratio` = Python env-steps/s / C++ env-steps/s (the
median over --rounds rounds, each measuring every side in turn). In one process both sides run
on the same core and memory: this 2-core VM's cores differ by 30 % in speed, so a subprocess
could land on the other one. `ige bench deepsea` in a subprocess is reported beside it
(`cpp_subprocess_steps_per_s`) as a cross-check. Target: ratio >= 0.5 at --size 64 --envs 4096
--threads 2.

Usage: /usr/bin/python3 bench/python_bench.py [--ige build/ige] [--pydir build/python]
       [--size 64] [--envs 4096] [--threads 2] [--seconds 3] [--rounds 3]
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import time

ap = argparse.ArgumentParser()
ap.add_argument("--ige", default="build/ige")
ap.add_argument("--pydir", default="build/python")
ap.add_argument("--size", type=int, default=64)
ap.add_argument("--envs", type=int, default=4096)
ap.add_argument("--threads", type=int, default=2)
ap.add_argument("--seconds", type=float, default=3.0, help="time per Python measurement")
ap.add_argument("--repeats", type=int, default=3, help="best of, per Python measurement")
ap.add_argument("--rounds", type=int, default=3, help="rounds of Python and C++ measurements")
a = ap.parse_args()
sys.path.insert(0, os.path.abspath(a.pydir))
import numpy as np  # noqa: E402
import ige  # noqa: E402

v = ige.vector.make("ige:DeepSea-v0", num_envs=a.envs, threads=a.threads, size=a.size,
                    variant="paper")
v_lean = ige.vector.make("ige:DeepSea-v0", num_envs=a.envs, threads=a.threads, size=a.size,
                         variant="paper", final_info=False)
rng = np.random.default_rng(0)
batches = [rng.integers(2, size=a.envs) for _ in range(64)]


def measure(step, env=v):
    best = 0.0
    for _ in range(a.repeats):
        env.reset(seed=0)
        n, t0 = 0, time.perf_counter()
        while True:
            for b in batches:
                step(b)
            n += len(batches)
            dt = time.perf_counter() - t0
            if dt >= a.seconds:
                break
        best = max(best, n * a.envs / dt)
    return best


pool = np.stack(batches).astype(np.int32)


def cpp_loop(env=v):
    best = 0.0
    steps = len(batches)
    for _ in range(a.repeats):
        env.reset(seed=0)
        n, dt = 0, 0.0
        while dt < a.seconds:
            dt += env._h.cpp_loop(pool, steps)
            n += steps
            steps = min(steps * 2, 1 << 16)
        best = max(best, n * a.envs / dt)
    env.reset(seed=0)  # cpp_loop keeps no episode returns
    return best


def cpp_subprocess():
    return json.loads(subprocess.run(
        [a.ige, "bench", "deepsea", "--variant", "paper", "--size", str(a.size), "--envs",
         str(a.envs), "--threads", str(a.threads), "--json"], capture_output=True, text=True,
        check=True).stdout.splitlines()[-1])["env_steps_per_s"]


# Rounds alternate the Python loops and the C++ bench, so a machine whose speed drifts (a shared
# one) slows both sides alike; the row has each round's ratio and the median ones.
rounds = []
for _ in range(a.rounds):
    py_sps = measure(v.step)
    lean_sps = measure(v_lean.step, v_lean)
    raw_sps = measure(v._h.step)
    cpp_sps = cpp_loop()
    sub_sps = cpp_subprocess()
    rounds.append({"python": py_sps, "no_final_info": lean_sps, "raw": raw_sps, "cpp": cpp_sps,
                   "cpp_subprocess": sub_sps, "ratio": py_sps / cpp_sps})


def median(key):
    return statistics.median(r[key] for r in rounds)


print(json.dumps({
    "bench": "python", "env": "ige:DeepSea-v0", "size": a.size, "envs": a.envs,
    "threads": a.threads, "rounds": rounds, "python_steps_per_s": median("python"),
    "python_no_final_info_steps_per_s": median("no_final_info"),
    "python_raw_handle_steps_per_s": median("raw"), "cpp_steps_per_s": median("cpp"),
    "cpp_subprocess_steps_per_s": median("cpp_subprocess"),
    "ratio": median("ratio"),
    "no_final_info_ratio": statistics.median(r["no_final_info"] / r["cpp"] for r in rounds),
    "raw_ratio": statistics.median(r["raw"] / r["cpp"] for r in rounds), "target_ratio": 0.5}))
