#!/usr/bin/env python3
"""scripts/arm_models.py's statistics against known cases: the Wilson interval, the exact
McNemar test, and the paired permutation null of the outcome TV (identical models: TV 0 and
p = 1; models that always differ: TV 1 and the smallest p the swaps allow), then the tables it
writes from an episode journal with --no-run (success, sub-tasks undone, the paired row), so a
wrong count or column fails here; and the model names it takes (ARM@HZ+FLAG=VALUE).

Usage: /usr/bin/python3 tests/scripts/test_arm_models.py
"""
import csv
import json
import math
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
SCRIPT = os.path.join(HERE, "..", "..", "scripts", "arm_models.py")
sys.path.insert(0, os.path.dirname(SCRIPT))
try:
    import arm_models  # noqa: E402
except ImportError as e:  # numpy missing: scripts/setup.sh installs it
    print("skipped: %s" % e)
    sys.exit(77)

failures = []


def check(cond, what):
    if not cond:
        failures.append(what)
        print("FAIL: " + what)


def close(a, b, tol=1e-4):
    return abs(a - b) <= tol


# Wilson: 60 of 60 (the table's 0.940) and 0 of 20 (0.161).
lo, hi = arm_models.wilson(60, 60)
check(close(lo, 0.93983) and close(hi, 1.0), "wilson(60, 60) = [0.9398, 1], got [%g, %g]" % (lo, hi))
lo, hi = arm_models.wilson(0, 20)
check(lo == 0.0 and close(hi, 0.16113), "wilson(0, 20) = [0, 0.1611], got [%g, %g]" % (lo, hi))

# McNemar, exact: 12 / 8 discordant -> 2 P(Bin(20, 1/2) <= 8) = 0.5034; 0 / 6 -> 2 / 64; none -> 1.
check(close(arm_models.mcnemar(12, 8), 0.50344), "mcnemar(12, 8) = 0.5034")
check(close(arm_models.mcnemar(0, 6), 2 / 64), "mcnemar(0, 6) = 0.03125")
check(arm_models.mcnemar(3, 3) == 1.0 and arm_models.mcnemar(0, 0) == 1.0, "mcnemar ties = 1")


def ep(arm, eps, seed, outcome, visits=25, success=False):
    return {"arm": arm, "epsilon": eps, "seed": seed, "decisions": visits, "success": success,
            "truncated": not success, "steps": [["0000000", "Pull", outcome]] * visits}


# The same episodes on both models: observed TV 0, every swap also 0, so p = 1.
done = {}
for s in range(1, 31):
    o = "1000000" if s % 2 else "0000000"
    for arm in ("kinematic", "dynamic"):
        done[(arm, 0.3, s)] = ep(arm, 0.3, s, o)
tv, null_mean, null_95, p = arm_models.paired_null(
    done, ["kinematic", "dynamic"], 0.3, arm_models.paired_seeds(done, ["kinematic", "dynamic"], 0.3))
check(tv == 0.0 and null_mean == 0.0 and p == 1.0, "identical models: TV 0, p 1 (got %g, %g)" % (tv, p))

# Always different (kinematic opens the drawer, dynamic never): TV 1; a swap reaches 1 only if it
# swaps all or none of the 30 seeds, so p = (1 + about 0) / 2001.
for s in range(1, 31):
    done[("kinematic", 0.3, s)] = ep("kinematic", 0.3, s, "1000000")
    done[("dynamic", 0.3, s)] = ep("dynamic", 0.3, s, "0000000")
tv, null_mean, null_95, p = arm_models.paired_null(
    done, ["kinematic", "dynamic"], 0.3, arm_models.paired_seeds(done, ["kinematic", "dynamic"], 0.3))
check(close(tv, 1.0) and p < 0.002 and null_95 < 0.5,
      "models that always differ: TV 1, p < 0.002 (got %g, %g, null 95th %g)" % (tv, p, null_95))

# The tables from a journal: 10 seeds, kinematic succeeds in 1-6, dynamic in 1-3 and 7.
with tempfile.TemporaryDirectory() as out:
    with open(os.path.join(out, "episodes.jsonl"), "w") as f:
        for s in range(1, 11):
            e = ep("kinematic", 0.5, s, "1000000", success=s <= 6)
            if s <= 2:  # two decisions that undo the drawer in each of seeds 1-2
                e["steps"] += [["1000000", "PickInsert", "0000000"]] * 2
            f.write(json.dumps(e) + "\n")
            f.write(json.dumps(ep("dynamic", 0.5, s, "1000000", success=s <= 3 or s == 7)) + "\n")
        f.write('{"arm": "kinematic", "epsi')  # a line cut by a kill: ignored
    r = subprocess.run([sys.executable, SCRIPT, "--out", out, "--epsilons", "0.5", "--no-run"],
                       capture_output=True, text=True)
    check(r.returncode == 0, "arm_models --no-run exits 0: " + r.stderr[-300:])
    rows = {row["arm"]: row for row in csv.DictReader(open(os.path.join(out, "arm_models.csv")))}
    check(rows["kinematic"]["episodes"] == "10" and float(rows["kinematic"]["success"]) == 0.6,
          "kinematic 6 / 10: %s" % rows.get("kinematic"))
    check(float(rows["dynamic"]["success"]) == 0.4, "dynamic 4 / 10: %s" % rows.get("dynamic"))
    check(float(rows["kinematic"]["undone_episode_share"]) == 0.2 and
          rows["kinematic"]["undone_decisions"] == "4" and
          rows["kinematic"]["top_undone"] == "1000000>PickInsert>0000000:4" and
          rows["dynamic"]["undone_decisions"] == "0",
          "undone: 2 of 10 kinematic episodes, 4 decisions, none on dynamic: %s" % rows)
    paired = list(csv.DictReader(open(os.path.join(out, "arm_models_paired.csv"))))
    check(len(paired) == 1 and paired[0]["success_kinematic_only"] == "3" and
          paired[0]["success_dynamic_only"] == "1" and close(float(paired[0]["mcnemar_p"]), 0.625),
          "paired: 3 kinematic only, 1 dynamic only, McNemar p 0.625: %s" % paired)
    md = open(os.path.join(out, "arm_models.md")).read()
    check("| 0.5 | 10 | 3 / 1 | 0.625 |" in md, "arm_models.md has the paired row")

# Model names: an arm, a physics rate, scene flags; anything else refused.
check(arm_models.model_flags("dynamic@2000") == ["--arm", "dynamic", "--physics-hz", "2000"],
      "dynamic@2000: %s" % arm_models.model_flags("dynamic@2000"))
check(arm_models.model_flags("kinematic+kinematic-weld=false") ==
      ["--arm", "kinematic", "--kinematic-weld", "false"], "kinematic+kinematic-weld=false")
for bad in ("dyn", "dynamic@50", "dynamic@fast", "kinematic+weld", "kinematic+arm=dynamic",
            "kinematic+seed=3"):
    check(arm_models.model_flags(bad) is None, "%s refused: %s" % (bad, arm_models.model_flags(bad)))

print("%d failure(s)" % len(failures) if failures else "all arm_models checks passed")
sys.exit(1 if failures else 0)
