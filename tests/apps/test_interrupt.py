"""Nothing a user does loses a run: `ige train` into a folder that holds a run is refused (exit 2)
and leaves it byte-identical, --force overwrites, two default runs get two folders; SIGINT 2.5 s
into a run stops it within 10 s with exit 130, the resume command on stderr and summary.json
"completed": false, rerunning the same command is refused naming --resume, and `--resume` then
gives an unbroken run's metrics.csv (times aside) and policy.json; SIGTERM exits 143; an
interrupted `ige experiment` exits 130 and goes on when run again; a second SIGINT quits at
once; an interrupted `ige robustness` exits 130 and its rerun gives the unbroken grid's CSV.

Usage: test_interrupt.py path/to/ige
"""
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

IGE = os.path.abspath(sys.argv[1])
SCALE = float(os.environ.get("IGE_TEST_TIMEOUT_SCALE") or 1)
failures = []


def check(cond, msg):
    if not cond:
        failures.append(msg)
        print("FAIL:", msg)


def ige(*args, cwd=None):
    return subprocess.run([IGE, *args], capture_output=True, text=True, timeout=600 * SCALE,
                          cwd=cwd)


def tree_digest(d):
    h = {}
    for root, _, files in os.walk(d):
        for f in files:
            p = os.path.join(root, f)
            h[os.path.relpath(p, d)] = hashlib.sha256(open(p, "rb").read()).hexdigest()
    return h


def metrics_without_times(path):
    with open(path) as f:
        return [",".join([r.split(",")[0]] + r.split(",")[3:]) for r in f.read().splitlines()]


def interrupt(args, sig, after):
    """Starts `ige ARGS`, sends `sig` after `after` seconds; (returncode, stderr, seconds to stop)."""
    p = subprocess.Popen([IGE, *args], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    time.sleep(after)
    t0 = time.time()
    p.send_signal(sig)
    try:
        _, err = p.communicate(timeout=60 * SCALE)
    except subprocess.TimeoutExpired:
        p.kill()
        _, err = p.communicate()
    return p.returncode, err, time.time() - t0


tmp = tempfile.mkdtemp(prefix="ige-test-interrupt-")
small = ["train", "--scene", "deepsea", "--size", "6", "--env-steps", "20000", "--quiet"]

# 1. An explicit --out that holds a run is refused and left as it was; --force overwrites.
first = os.path.join(tmp, "first")
check(ige(*small, "--out", first).returncode == 0, "first run")
before = tree_digest(first)
r = ige(*small, "--method", "ige", "--out", first)
check(r.returncode == 2 and "--force" in r.stderr and len(r.stderr.strip().splitlines()) == 1,
      f"training into a finished run: {r.returncode} {r.stderr}")
check(tree_digest(first) == before, "the finished run is byte-identical after the refusal")
r = ige(*small, "--method", "ige", "--out", first, "--force")
check(r.returncode == 0 and json.load(open(os.path.join(first, "config.json")))["train"]
      ["intrinsic"]["method"] == "ige", f"--force overwrites: {r.stderr[-200:]}")

# 2. Two default runs never share a folder.
cwd = os.path.join(tmp, "cwd")
os.makedirs(cwd)
check(ige(*small, cwd=cwd).returncode == 0 and ige(*small, cwd=cwd).returncode == 0, "default runs")
runs = os.listdir(os.path.join(cwd, "runs"))
check(len(runs) == 2 and all(r.startswith("deepsea-rl-seed1-") for r in runs), f"default folders {runs}")

# 3. SIGINT 2.5 s in: stopped within 10 s, resumable, and resumed to the unbroken run's files.
long = ["train", "--scene", "deepsea", "--size", "20", "--method", "ige", "--env-steps", "3000000",
        "--threads", "2"]
broken, whole = os.path.join(tmp, "broken"), os.path.join(tmp, "whole")
rc, err, took = interrupt([*long, "--out", broken], signal.SIGINT, 2.5)
check(rc == 130 and took < 10 * SCALE, f"SIGINT: exit {rc} after {took:.1f} s")
check(f"train --resume {broken}" in err, f"the resume command is printed: {err[-300:]}")
s = json.load(open(os.path.join(broken, "summary.json")))
check(s["completed"] is False and s["interrupted"] is True and s["env_steps"] < 3000000, f"summary {s}")
r = ige(*long, "--out", broken)
check(r.returncode == 2 and "--resume" in r.stderr, f"rerunning the same command: {r.stderr}")
r = ige("train", "--resume", broken, "--quiet")
check(r.returncode == 0, f"--resume: {r.stderr[-300:]}")
check(ige(*long, "--out", whole, "--quiet").returncode == 0, "the unbroken run")
check(metrics_without_times(os.path.join(broken, "metrics.csv")) ==
      metrics_without_times(os.path.join(whole, "metrics.csv")), "resumed metrics.csv")
check(open(os.path.join(broken, "checkpoint", "policy.json"), "rb").read() ==
      open(os.path.join(whole, "checkpoint", "policy.json"), "rb").read(), "resumed policy.json")

# 4. SIGTERM (a cluster's preemption): exit 143, resumable.
term = os.path.join(tmp, "term")
rc, err, took = interrupt([*long, "--out", term, "--quiet"], signal.SIGTERM, 2.0)
check(rc == 143 and os.path.isfile(os.path.join(term, "checkpoint", "resume.bin")),
      f"SIGTERM: exit {rc}, {err[-200:]}")

# 5. ige experiment: SIGINT stops the grid (exit 130, says how to go on); the same command
# again finishes it.
exp = os.path.join(tmp, "exp")
grid = ["experiment", "--scene", "deepsea", "--sizes", "20", "--methods", "ige", "--seeds", "2",
        "--env-steps", "2000000", "--threads", "2", "--out", exp, "--quiet"]
rc, err, took = interrupt(grid, signal.SIGINT, 2.0)
check(rc == 130 and "run the same command again" in err, f"experiment SIGINT: {rc} {err[-300:]}")
r = ige(*grid)
check(r.returncode == 0 and json.loads(r.stdout.strip().splitlines()[-1])["runs"] == 2,
      f"experiment rerun: {r.returncode} {r.stderr[-300:]}")

# 6. --resume extends a finished run given a larger --env-steps, and is refused otherwise.
ext = os.path.join(tmp, "ext")
check(ige(*small, "--evals", "4", "--out", ext).returncode == 0, "a run to extend")
rows_before = open(os.path.join(ext, "metrics.csv")).read().splitlines()
r = ige("train", "--resume", ext, "--quiet")
check(r.returncode == 2 and "--env-steps" in r.stderr, f"--resume of a finished run: {r.stderr}")
r = ige("train", "--resume", ext, "--env-steps", "10000", "--quiet")
check(r.returncode == 2 and "--env-steps" in r.stderr, f"--resume with fewer steps: {r.stderr}")
r = ige("train", "--resume", ext, "--env-steps", "60000", "--quiet")
s = json.load(open(os.path.join(ext, "summary.json")))
rows_after = open(os.path.join(ext, "metrics.csv")).read().splitlines()
cfg = json.load(open(os.path.join(ext, "config.json")))
check(r.returncode == 0 and s["completed"] and s["env_steps"] >= 60000 and
      rows_after[:len(rows_before)] == rows_before and len(rows_after) > len(rows_before) and
      cfg["train"]["env_steps"] == 60000 and cfg["budgets_before"] == [20000],
      f"extended: {r.returncode} {r.stderr[-200:]} {s.get('env_steps')} {cfg.get('budgets_before')}")

# 7. A second Ctrl-C exits at once, mid-update (a ROMAN update of the full arm model takes
# seconds), leaving no summary written by an orderly stop.
twice = os.path.join(tmp, "twice")
p = subprocess.Popen([IGE, "train", "--scene", "roman", "--arm", "dynamic", "--case", "1",
                      "--envs", "4", "--rollout-steps", "64", "--env-steps", "100000", "--threads",
                      "1", "--quiet", "--out", twice],
                     stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
time.sleep(2.5)
p.send_signal(signal.SIGINT)
time.sleep(0.3)
t0 = time.time()
p.send_signal(signal.SIGINT)
try:
    _, err = p.communicate(timeout=30 * SCALE)
except subprocess.TimeoutExpired:
    p.kill()
    _, err = p.communicate()
took = time.time() - t0
check(p.returncode == 130 and took < 2 * SCALE and "again to quit at once" in err,
      f"second SIGINT: exit {p.returncode} after {took:.1f} s: {err[-300:]}")
check(not os.path.exists(os.path.join(twice, "summary.json")),
      "a second SIGINT quits before any orderly stop writes summary.json")

# 8. ige robustness: SIGINT keeps the finished cells (exit 130, says how to go on); the same
# command again computes only the rest and gives the unbroken grid's CSV.
grid = ["robustness", "--runs", "oracle", "random", "--arm", "kinematic", "--cases", "1-3",
        "--noise-cm", "0,1,2", "--episodes", "4", "--threads", "1", "--quiet"]
whole_grid, cut_grid = os.path.join(tmp, "grid-whole"), os.path.join(tmp, "grid-cut")
r = ige(*grid, "--out", whole_grid)
check(r.returncode == 0, f"robustness: {r.stderr[-300:]}")
rc, err, took = interrupt([*grid, "--out", cut_grid], signal.SIGINT, 3.0)
check(rc == 130 and "run the same command again" in err, f"robustness SIGINT: {rc} {err[-300:]}")
r = ige(*grid, "--out", cut_grid)
check(r.returncode == 0 and
      open(os.path.join(whole_grid, "robustness.csv")).read() ==
      open(os.path.join(cut_grid, "robustness.csv")).read(),
      f"robustness rerun after SIGINT: {r.returncode} {r.stderr[-300:]}")

shutil.rmtree(tmp, ignore_errors=True)
if failures:
    print(f"{len(failures)} failure(s)")
    sys.exit(1)
print("ok")
