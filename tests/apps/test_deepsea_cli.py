"""`ige rollout` against a reference model of bsuite's DeepSea, and the CLI's bad-input errors.

bsuite itself cannot be installed here (no PyPI), so `BsuiteDeepSea` below re-states the
semantics of bsuite/environments/deep_sea.py (deterministic version) from its source, and the
action mapping is drawn with numpy's own RandomState exactly as bsuite draws it.
Usage: test_deepsea_cli.py PATH_TO_IGE
"""
import json
import random
import subprocess
import sys

import numpy as np

IGE = sys.argv[1]
failures = []


def check(cond, msg):
    if not cond:
        failures.append(msg)
        print("FAIL:", msg)


class BsuiteDeepSea:
    """bsuite's DeepSea, deterministic, restated: reward, clamp, bad flag, N-step episodes."""

    def __init__(self, size, randomize_actions, mapping_seed=None):
        self.size = size
        if randomize_actions:
            self.mapping = np.random.RandomState(mapping_seed).binomial(1, 0.5, [size, size])
        else:
            self.mapping = np.ones([size, size])
        self.move_cost = 0.01
        self.reset()

    def reset(self):
        self.row, self.col, self.bad = 0, 0, False

    def step(self, action):
        right = action == self.mapping[self.row, self.col]
        reward = 0.0
        if self.col == self.size - 1 and right:
            reward += 1.0
        if right:
            self.col = min(self.col + 1, self.size - 1)
            reward -= self.move_cost / self.size
        else:
            if self.row == self.col:
                self.bad = True
            self.col = max(self.col - 1, 0)
        self.row += 1
        return reward, self.row == self.size


def rollout(args):
    p = subprocess.run([IGE, "rollout", "--scene", "deepsea", *args, "--json"],
                       capture_output=True, text=True, timeout=60)
    return p


def compare(size, randomize, seed, actions):
    flags = ["--variant", "bsuite", "--size", str(size),
             "--randomize-actions", "true" if randomize else "false"]
    if randomize:
        flags += ["--mapping-seed", str(seed)]
    p = rollout(flags + ["--actions", ",".join(map(str, actions))])
    check(p.returncode == 0, f"rollout failed: {p.stderr}")
    rows = [json.loads(line) for line in p.stdout.splitlines()]
    check(len(rows) == len(actions), f"size {size}: {len(rows)} rows for {len(actions)} actions")
    ref = BsuiteDeepSea(size, randomize, seed)
    for t, (a, row) in enumerate(zip(actions, rows)):
        reward, done = ref.step(a)
        where = f"size {size} seed {seed} step {t}"
        check(abs(row["reward"] - reward) <= 1e-6, f"{where}: reward {row['reward']} != {reward}")
        check(row["terminated"] == done, f"{where}: terminated {row['terminated']} != {done}")
        check(row["truncated"] is False, f"{where}: truncated")
        check(row["row"] == ref.row and row["col"] == ref.col,
              f"{where}: ({row['row']},{row['col']}) != ({ref.row},{ref.col})")
        check(row["bad_episode"] == ref.bad, f"{where}: bad {row['bad_episode']} != {ref.bad}")
        if done:
            ref.reset()


rng = random.Random(2024)
for size in range(1, 34):
    for trial in range(3):
        # Random sequences of 1 to 2.5 episodes, with a bias that sometimes reaches the goal.
        p_right = rng.choice([0.5, 0.9, 1.0])
        n = rng.randint(1, max(1, int(2.5 * size)))
        actions = [1 if rng.random() < p_right else 0 for _ in range(n)]
        compare(size, False, None, actions)
    # With bsuite's random mapping from a mapping seed (drawn by numpy as bsuite does).
    seed = rng.randint(0, 2**31)
    actions = [rng.randint(0, 1) for _ in range(2 * size)]
    compare(size, True, seed, actions)

# The paper variant: +1 for seven down-rights at size 8, -1 for anything else, in seven steps.
p = rollout(["--variant", "paper", "--size", "8", "--actions", "1,1,1,1,1,1,1"])
rows = [json.loads(line) for line in p.stdout.splitlines()]
check(len(rows) == 7 and rows[-1]["terminated"] and rows[-1]["reward"] == 1.0,
      "paper: seven down-rights give +1 at step 7")
check(all(not r["terminated"] and r["reward"] == 0 for r in rows[:-1]), "paper: no early end")
for trial in range(20):
    acts = [rng.randint(0, 1) for _ in range(7)]
    if all(acts):
        continue
    p = rollout(["--variant", "paper", "--size", "8", "--actions", ",".join(map(str, acts))])
    rows = [json.loads(line) for line in p.stdout.splitlines()]
    check(len(rows) == 7 and rows[-1]["terminated"] and rows[-1]["reward"] == -1.0
          and not any(r["terminated"] for r in rows[:-1]), f"paper: {acts} gives -1 at step 7")

# Bad input: one line on stderr naming the flag, exit 2, nothing on stdout.
bad = {
    "--size": ["--size", "0", "--actions", "1"],
    "--size ": ["--size", "-4", "--actions", "1"],
    "--variant": ["--variant", "nope", "--actions", "1"],
    "--scene": ["--scene", "mars", "--actions", "1"],
    "--actions": ["--size", "4", "--actions", "1,2"],
    "--actions ": ["--size", "4", "--actions", "1,,0"],
    "--actions  ": ["--size", "4", "--actions", "one"],
    "--mapping-seed": ["--variant", "bsuite", "--mapping-seed", "x", "--actions", "1"],
    # Another scene's flag is refused, not ignored (scenes/registry.cpp).
    "--case": ["--size", "4", "--case", "3", "--actions", "1"],
    "--noise-cm": ["--size", "4", "--noise-cm", "0.5", "--actions", "1"],
}
for flag, args in bad.items():
    p = subprocess.run([IGE, "rollout", *(["--scene", "deepsea"] if "--scene" not in args else []),
                        *args], capture_output=True, text=True, timeout=60)
    check(p.returncode == 2, f"{args}: exit {p.returncode}, want 2")
    check(p.stdout == "", f"{args}: printed on stdout: {p.stdout!r}")
    lines = p.stderr.strip().splitlines()
    check(len(lines) == 1 and flag.strip() in lines[0], f"{args}: stderr {p.stderr!r}")

# Help shows the defaults of the scene it is asked about (the scene's registry entry).
for scene, want in (("deepsea", {"--rollout-steps INT=16", "--envs INT=1024", "--lr FLOAT=0.001",
                                 "--size INT", "(default 8)"}),
                    ("roman", {"--rollout-steps INT=8", "--epochs INT=8", "--envs INT=64",
                               "--eval-envs INT=16", "(default 7)", "--gamma FLOAT=0.99",
                               "--intrinsic-head BOOL=true", "--gamma-intrinsic FLOAT=0.9"})):
    p = subprocess.run([IGE, "train", "--scene", scene, "--help"], capture_output=True, text=True,
                       timeout=60)
    missing = [w for w in want if w not in p.stdout]
    check(p.returncode == 0 and not missing, f"train --scene {scene} --help lacks {missing}")
    check(f"Scene flags (--scene {scene})" in p.stdout, f"train --scene {scene} --help: group")

# DeepSea's oracle, from its registry entry: optimal in both variants.
for variant, ret in (("paper", 1.0), ("bsuite", 0.99)):
    p = subprocess.run([IGE, "eval", "--scene", "deepsea", "--variant", variant, "--size", "12",
                        "--policy", "oracle", "--episodes", "3", "--json"], capture_output=True,
                       text=True, timeout=60)
    row = json.loads(p.stdout) if p.returncode == 0 else {}
    check(row.get("success_rate") == 1.0 and abs(row.get("mean_return", 0) - ret) < 1e-6,
          f"eval deepsea {variant} oracle: {p.stdout!r} {p.stderr!r}")

for cmd in (["--help"], ["rollout", "--help"], ["bench", "deepsea", "--help"]):
    p = subprocess.run([IGE, *cmd], capture_output=True, text=True, timeout=60)
    check(p.returncode == 0 and "Usage" in p.stdout, f"ige {' '.join(cmd)} prints help")

print(f"{len(failures)} failed" if failures else "deepsea CLI checks passed")
sys.exit(1 if failures else 0)
