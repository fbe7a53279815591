#!/usr/bin/env python3
"""Per-seed rows and a summary table from the run folders of an `ige experiment` grid, finished
or not (a grid still running, or stopped, has no summary.csv yet): for every run folder with a
summary.json that says "completed": true, its final evaluation (greedy return, success, progress
when recorded) and whether it solved the task (evaluation success >= 0.9 from an evaluation to
the end, the experiment's rule); per method the seeds finished, solved seeds, mean +- population
std of the final success and return, and a 95 % percentile bootstrap interval of the mean final
success over seeds (10,000 resamples, seed 0). `--final100 PATTERN` adds a column from
`ige eval --json` files (PATTERN with {seed}, e.g. DIR/final100-seed{seed}.json).

Writes OUT/per_seed.csv and prints the summary as a markdown table.

Usage: /usr/bin/python3 scripts/runs_table.py GRID_DIR --out DIR [--final100 PATTERN]
       [--rater TEXT]
"""
import argparse
import csv
import glob
import json
import os
import random
import statistics


def bootstrap(xs, reps=10000, seed=0):
    if not xs:
        return float("nan"), float("nan")
    r = random.Random(seed)
    means = sorted(sum(r.choice(xs) for _ in xs) / len(xs) for _ in range(reps))
    return means[int(0.025 * reps)], means[int(0.975 * reps) - 1]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("grid")
    ap.add_argument("--out", required=True)
    ap.add_argument("--final100", default="")
    ap.add_argument("--rater", default="none")
    a = ap.parse_args()
    rows = []
    for s in sorted(glob.glob(os.path.join(a.grid, "**", "summary.json"), recursive=True)):
        d = os.path.dirname(s)
        summ = json.load(open(s))
        if not summ.get("completed"):
            continue
        m = list(csv.DictReader(open(os.path.join(d, "metrics.csv"))))
        succ = [float(x["eval_success"]) for x in m]
        solved_at = next((int(m[i]["env_steps"]) for i in range(len(m))
                          if all(v >= 0.9 for v in succ[i:])), None)
        cfg = json.load(open(os.path.join(d, "config.json")))
        seed = cfg["train"]["seed"]
        row = {"run": os.path.relpath(d, a.grid), "method": summ.get("method"), "seed": seed,
               "evals": len(m), "env_steps": int(m[-1]["env_steps"]),
               "final_return": float(m[-1]["eval_return"]), "final_success": succ[-1],
               "final_progress": m[-1].get("eval_progress", ""),
               "solved": solved_at is not None, "steps_to_solve": solved_at or "",
               "wall_s": round(summ.get("wall_s", 0))}
        if a.final100:
            f = a.final100.format(seed=seed)
            if os.path.exists(f) and os.path.getsize(f) > 0:
                e = json.loads(open(f).read().splitlines()[-1])
                row.update({"final100_episodes": e["episodes"],
                            "final100_success": e["success_rate"],
                            "final100_return": e["mean_return"],
                            "final100_progress": e.get("progress_mean", "")})
        rows.append(row)
    os.makedirs(a.out, exist_ok=True)
    keys = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with open(os.path.join(a.out, "per_seed.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow(r)
    print("| method | rater | seeds finished | solved seeds | final success (mean +- std) | "
          "95 % CI of the success (bootstrap over seeds) | final return (mean +- std) |")
    print("|---|---|---|---|---|---|---|")
    for method in sorted({r["method"] for r in rows}):
        rs = [r for r in rows if r["method"] == method]
        s = [r["final_success"] for r in rs]
        ret = [r["final_return"] for r in rs]
        lo, hi = bootstrap(s)
        print("| %s | %s | %d | %d / %d | %.3f +- %.3f | [%.2f, %.2f] | %.4f +- %.4f |" %
              (method, a.rater, len(rs), sum(r["solved"] for r in rs), len(rs),
               statistics.mean(s), statistics.pstdev(s), lo, hi, statistics.mean(ret),
               statistics.pstdev(ret)))


if __name__ == "__main__":
    main()
