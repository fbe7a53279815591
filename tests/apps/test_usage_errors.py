"""The exit-2 promise: bad input gets one line that says what to change and exit code 2, before
anything is written: --config naming a folder, a --dictionary that is not one or holds another
scene's ratings, `experiment --python` that does not exist, --lambda below 0, a mistyped command
or flag (the nearest one suggested), `eval --envs 0` and `--threads 999`; and a run's config.json
given as --config trains the run it describes (its scene flags too).

Usage: test_usage_errors.py path/to/ige
"""
import json
import os
import shutil
import sqlite3
import subprocess
import sys
import tempfile

IGE = os.path.abspath(sys.argv[1])
failures = []


def check(cond, msg):
    if not cond:
        failures.append(msg)
        print("FAIL:", msg)


def ige(*args):
    return subprocess.run([IGE, *args], capture_output=True, text=True, timeout=300)


def usage_error(args, words, nothing_in=None):
    r = ige(*args)
    lines = r.stderr.strip().splitlines()
    check(r.returncode == 2 and len(lines) == 1 and all(w in r.stderr for w in words),
          f"{args}: exit {r.returncode}, {r.stderr.strip()!r} (want {words})")
    if nothing_in:
        check(not os.path.exists(nothing_in) or not os.listdir(nothing_in),
              f"{args}: wrote {nothing_in}")


tmp = tempfile.mkdtemp(prefix="ige-test-usage-")
train = ["train", "--scene", "deepsea", "--size", "6", "--env-steps", "20000", "--quiet"]

usage_error([*train, "--config", tmp, "--out", os.path.join(tmp, "a")], ["--config", "folder"],
            os.path.join(tmp, "a"))
junk = os.path.join(tmp, "junk.sqlite")
open(junk, "w").write("not a database")
usage_error([*train, "--method", "ige", "--dictionary", junk, "--out", os.path.join(tmp, "b")],
            ["--dictionary", "not a rating dictionary"])
check(open(junk).read() == "not a database", "the junk file is left untouched")
usage_error(["experiment", "--scene", "deepsea", "--sizes", "6", "--methods", "rl", "--seeds", "1",
             "--env-steps", "20000", "--python", "/nonexistent/python3", "--out",
             os.path.join(tmp, "exp")], ["--python"], os.path.join(tmp, "exp"))
usage_error([*train, "--method", "rl", "--lambda", "-1", "--out", os.path.join(tmp, "c")],
            ["--lambda:"])
usage_error(["trian"], ["'trian'", "did you mean 'train'"])
usage_error([*train, "--metod", "rl"], ["--metod", "did you mean --method"])
usage_error(["eval", "--scene", "deepsea", "--envs", "0", "--episodes", "2"], ["--envs"])
usage_error(["eval", "--scene", "deepsea", "--threads", "999", "--episodes", "2"], ["--threads"])

# A dictionary holds one scene's ratings: another scene's file is refused, not mixed.
first = os.path.join(tmp, "first")
r = ige(*train, "--method", "ige", "--out", first)
check(r.returncode == 0, f"an ige run: {r.stderr[-200:]}")
other = os.path.join(tmp, "roman.sqlite")
shutil.copy(os.path.join(first, "dictionary.sqlite"), other)
with sqlite3.connect(other) as db:
    db.execute("UPDATE ratings SET scene = 'roman/case7'")
usage_error([*train, "--method", "ige", "--dictionary", other, "--out", os.path.join(tmp, "d")],
            ["--dictionary", "roman/case7", "--scene deepsea"])

# A run's config.json as --config: the run it describes, scene flags included.
again = os.path.join(tmp, "again")
r = ige("train", "--config", os.path.join(first, "config.json"), "--quiet", "--out", again)
check(r.returncode == 0, f"--config config.json: {r.stderr[-200:]}")
if r.returncode == 0:
    cfg = json.load(open(os.path.join(again, "config.json")))
    check(cfg["scene_args"].get("size") == "6", f"the run's --size came with it: {cfg['scene_args']}")
    strip = lambda p: [l.split(",")[3:] for l in open(p).read().splitlines()]
    check(strip(os.path.join(again, "metrics.csv")) == strip(os.path.join(first, "metrics.csv")),
          "the same run's metrics")
usage_error(["train", "--scene", "roman", "--config", os.path.join(first, "config.json"), "--out",
             os.path.join(tmp, "e")], ["--config", "--scene deepsea"])

shutil.rmtree(tmp, ignore_errors=True)
if failures:
    print(f"{len(failures)} failure(s)")
    sys.exit(1)
print("ok")
